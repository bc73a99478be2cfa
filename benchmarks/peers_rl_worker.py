"""Peer side of ``benchmarks/bench_peers_rl.py`` -- runs INSIDE the peers' virtualenv.

Not part of ltlrl and never imports it: it only needs numpy, gymnasium and the peer packages
(``lcrl``, ``pyrewardmachines`` = module ``pycrm``), installed in a separate venv::

    python -m venv /tmp/peers-rl && /tmp/peers-rl/bin/pip install lcrl pyrewardmachines

It reads the world JSON written by ``bench_peers_rl.py`` (grid size, start cell, slip and the
atoms of every cell, exported from ``ltlrl.envs.chapter4_world()``), rebuilds the same grid in
each peer's own environment format, writes the chapter-4 task for each peer in the peer's own
automaton format, trains the peer's tabular Q-learning and measures

- training speed: environment steps per second of the peer's own training loop (``env.step``
  calls / wall-clock seconds, and / CPU seconds of the process, which is less sensitive to a
  shared machine), and the raw step rate of the peer's environment alone;
- the fraction of greedy rollouts (the learned policy, ties broken uniformly at random) on the
  peer's own environment whose trace satisfies the task read over the episode (finite
  semantics, judged by :func:`satisfies` below, a monitor independent of both the peer and
  ltlrl), each rollout ending when the task is decided or after ``horizon`` steps;
- the learned greedy policy over (cell, automaton state) and the peer automaton's transition
  table, so that the ltlrl side can compute the exact success probability of the policy.

Usage (normally called by bench_peers_rl.py through subprocess)::

    /tmp/peers-rl/bin/python benchmarks/peers_rl_worker.py WORLD.json OUT.json \
        --peer lcrl --config defaults --seeds 0 1 2 3 4 --episodes 2000

Only the peer's public classes are used (``lcrl.core.lcrl_core.LCRL``,
``lcrl.environments.SlipperyGrid.SlipperyGrid``, ``lcrl.automata.ldba.LDBA``;
``pycrm.crossproduct.CrossProduct``, ``pycrm.automaton.RewardMachine``,
``pycrm.label.LabellingFunction``, ``pycrm.agents.tabular.CounterfactualQLearningAgent``);
no code is copied from them.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import random
import sys
import time
from enum import Enum

import numpy as np

MOVES = {0: (1, 0), 1: (0, 1), 2: (-1, 0), 3: (0, -1)}  # right, up, left, down (x, y)
ACTION_NAMES = ("right", "up", "left", "down")

#: Hyperparameter sets. "defaults": each peer's own defaults (LCRL: lcrl.train.train's
#: gamma 0.95, learning rate 0.9, epsilon 0.1, constant learning rate; pyrewardmachines:
#: QLearningAgent's gamma 0.99, learning rate 0.01, epsilon 0.01). "common": the setting of
#: ltlrl's q_learning in bench_peers_rl.py (gamma 0.95, alpha 0.5, epsilon 0.1).
CONFIGS = {
    "lcrl": {"defaults": {"gamma": 0.95, "alpha": 0.9, "epsilon": 0.1},
             "common": {"gamma": 0.95, "alpha": 0.5, "epsilon": 0.1}},
    "pyrewardmachines": {"defaults": {"gamma": 0.99, "alpha": 0.01, "epsilon": 0.01},
                         "common": {"gamma": 0.95, "alpha": 0.5, "epsilon": 0.1}},
}


# ---------------------------------------------------------------------------- the world
class World:
    """The grid read from the JSON: cells ``(x, y)``, ``y`` from the bottom, ``s = y*W + x``."""

    def __init__(self, spec: dict) -> None:
        self.width, self.height = int(spec["width"]), int(spec["height"])
        self.start = tuple(spec["start"])
        self.slip = float(spec["slip"])
        self.labels = [frozenset(a) for a in spec["labels"]]  # per state s
        self.horizon = int(spec["horizon"])

    def label(self, x: int, y: int) -> frozenset:
        return self.labels[y * self.width + x]


def satisfies_prefix(trace: list) -> bool | None:
    """Finite-trace monitor of ``(F(r1 & F r3) | F(r2 & F r3)) & G !o``: ``True`` once decided
    satisfied (an ``r1``/``r2`` cell, later or at the same time an ``r3`` cell, never ``o``),
    ``False`` once violated (an ``o`` cell), ``None`` while undecided."""
    seen_region = False
    for lab in trace:
        if "o" in lab:
            return False
        if "r1" in lab or "r2" in lab:
            seen_region = True
        if seen_region and "r3" in lab:
            return True
    return None


def satisfies(trace: list) -> bool:
    """The finite trace (labels of the visited cells, start included) satisfies the task."""
    return satisfies_prefix(trace) is True


DISTINCT_LABELS = [frozenset(), frozenset({"r1"}), frozenset({"r2"}), frozenset({"r3"}),
                   frozenset({"o"})]


# ---------------------------------------------------------------------------- LCRL
def run_lcrl(world: World, seed: int, episodes: int, hyper: dict, n_eval: int) -> dict:
    from lcrl.automata.ldba import LDBA
    from lcrl.core.lcrl_core import LCRL
    from lcrl.environments.SlipperyGrid import SlipperyGrid

    class Chapter4LDBA(LDBA):
        """The chapter-4 task as an LCRL automaton: 0 = need r1 or r2, 1 = need r3,
        2 = accepting (accepting set ``[[2]]``), -1 = LCRL's non-accepting sink (``o``).
        LCRL labels are strings; this grid uses 'r1', 'r2', 'r3', 'unsafe', 'safe'."""

        accepted = 0  # episodes that reached the accepting state (LCRL paid reward 1)

        def step(self, label):
            q = self.automaton_state
            if q == -1 or label == "unsafe":
                q = -1
            elif q == 0 and label in ("r1", "r2"):
                q = 1
            elif q == 1 and label == "r3":
                q = 2
                Chapter4LDBA.accepted += 1
            self.automaton_state = q
            return q

    def lcrl_label(atoms: frozenset) -> str:
        if "o" in atoms:
            return "unsafe"
        for r in ("r1", "r2", "r3"):
            if r in atoms:
                return r
        return "safe"

    # LCRL cells are [row, column] with row 0 at the top; 'up' is row - 1.
    H, W = world.height, world.width
    labels = np.empty((H, W), dtype=object)
    for y in range(H):
        for x in range(W):
            labels[H - 1 - y, x] = lcrl_label(world.label(x, y))
    sx, sy = world.start

    class CountingGrid(SlipperyGrid):
        steps = 0

        def step(self, action):
            CountingGrid.steps += 1
            return super().step(action)

    def make_grid():
        g = CountingGrid(shape=[H, W], initial_state=[H - 1 - sy, sx],
                         slip_probability=world.slip)
        g.labels = labels
        # the thesis grid has four moves (no 'stay'); a slip picks one of the four uniformly
        g.action_space = list(ACTION_NAMES)
        return g

    random.seed(seed)
    np.random.seed(seed)
    grid = make_grid()
    ldba = Chapter4LDBA(accepting_sets=[[2]])
    learner = LCRL(grid, ldba, discount_factor=hyper["gamma"], learning_rate=hyper["alpha"],
                   decaying_learning_rate=False, epsilon=hyper["epsilon"])
    CountingGrid.steps = 0
    t0, c0 = time.perf_counter(), time.process_time()
    with contextlib.redirect_stdout(io.StringIO()):  # LCRL prints one line per episode
        learner.train_ql(episodes, world.horizon)
    train_time, train_cpu = time.perf_counter() - t0, time.process_time() - c0
    train_steps = CountingGrid.steps
    train_successes = Chapter4LDBA.accepted

    rng = np.random.default_rng(seed + 10_000)

    def greedy(row: int, col: int, q: int) -> int:
        key = str([row, col, q])
        if key in learner.Q:
            vals = np.array([learner.Q[key][a] for a in ACTION_NAMES])
        else:
            vals = np.zeros(4)
        best = np.flatnonzero(vals == vals.max())
        return int(best[rng.integers(best.size)])

    # greedy rollouts on LCRL's own grid and automaton
    successes = 0
    eval_steps = 0
    t0 = time.perf_counter()
    for _ in range(n_eval):
        grid.reset()
        ldba.reset()
        row, col = grid.current_state
        trace = [world.label(col, H - 1 - row)]
        for _t in range(world.horizon):
            a = greedy(row, col, ldba.automaton_state)
            row, col = grid.step(ACTION_NAMES[a])
            ldba.step(grid.state_label([row, col]))
            eval_steps += 1
            trace.append(world.label(col, H - 1 - row))
            if satisfies_prefix(trace) is not None:
                break
        successes += satisfies(trace)
    eval_time = time.perf_counter() - t0

    # greedy policy over (state s, automaton state) with ties spread uniformly
    policy = {}
    for q in (0, 1):
        probs = np.zeros((H * W, 4))
        for s in range(H * W):
            x, y = s % W, s // W
            key = str([H - 1 - y, x, q])
            vals = (np.array([learner.Q[key][a] for a in ACTION_NAMES]) if key in learner.Q
                    else np.zeros(4))
            best = vals == vals.max()
            probs[s] = best / best.sum()
        policy[str(q)] = probs.tolist()
    table = []
    for q in (0, 1):
        row_ = []
        for lab in DISTINCT_LABELS:
            ldba.automaton_state = q
            row_.append(ldba.step(lcrl_label(lab)))
        table.append(row_)
    return {"train_steps": train_steps, "train_seconds": train_time,
            "train_cpu_seconds": train_cpu, "train_successes": train_successes,
            "eval_steps": eval_steps, "eval_seconds": eval_time,
            "greedy_success_rate": successes / n_eval, "n_eval": n_eval,
            "q_states_visited": len(learner.Q),
            "policy": policy,
            "automaton": {"initial": 0, "labels": [sorted(lab) for lab in DISTINCT_LABELS],
                          "next": table, "accepting": [2], "rejecting": [-1]}}


# ---------------------------------------------------------------------------- pyrewardmachines
class Props(Enum):
    R1 = "r1"
    R2 = "r2"
    R3 = "r3"
    O = "o"


def build_pycrm_env(world: World):
    """The grid as a pycrm cross product (ground gymnasium grid x reward machine)."""
    import gymnasium as gym
    from pycrm.automaton import RewardMachine
    from pycrm.crossproduct import CrossProduct
    from pycrm.label import LabellingFunction

    W, H = world.width, world.height

    class GroundGrid(gym.Env):
        """The slippery grid as a gymnasium env; observation ``[x, y]``."""
        steps = 0

        def __init__(self) -> None:
            self.action_space = gym.spaces.Discrete(4)
            self.observation_space = gym.spaces.Box(0, max(W, H), shape=(2,), dtype=np.int64)
            self.pos = np.array(world.start)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.pos = np.array(world.start)
            return self.pos.copy(), {}

        def step(self, action):
            GroundGrid.steps += 1
            a = int(action)
            if world.slip > 0 and self.np_random.random() < world.slip:
                a = int(self.np_random.integers(4))
            dx, dy = MOVES[a]
            x, y = int(self.pos[0]) + dx, int(self.pos[1]) + dy
            if 0 <= x < W and 0 <= y < H:
                self.pos = np.array([x, y])
            return self.pos.copy(), 0.0, False, False, {}

    class GridLabels(LabellingFunction):
        """Events of the cell entered by the transition."""

        def _has(self, next_obs, atom):
            return atom in world.label(int(next_obs[0]), int(next_obs[1]))

        @LabellingFunction.event
        def r1(self, obs, action, next_obs):
            return Props.R1 if self._has(next_obs, "r1") else None

        @LabellingFunction.event
        def r2(self, obs, action, next_obs):
            return Props.R2 if self._has(next_obs, "r2") else None

        @LabellingFunction.event
        def r3(self, obs, action, next_obs):
            return Props.R3 if self._has(next_obs, "r3") else None

        @LabellingFunction.event
        def o(self, obs, action, next_obs):
            return Props.O if self._has(next_obs, "o") else None

    class Chapter4RM(RewardMachine):
        """The chapter-4 task as a reward machine: u0 = need r1 or r2, u1 = need r3; ``o`` ends
        the episode with reward 0, reaching r3 from u1 ends it with reward 1 (pycrm has one
        terminal state, -1)."""

        @property
        def u_0(self) -> int:
            return 0

        def _get_state_transition_function(self) -> dict:
            return {0: {"O": -1, "(R1 or R2) and not O": 1, "not O and not R1 and not R2": 0},
                    1: {"O": -1, "R3 and not O": -1, "not R3 and not O": 1}}

        def _get_reward_transition_function(self) -> dict:
            return {0: {"O": 0, "(R1 or R2) and not O": 0, "not O and not R1 and not R2": 0},
                    1: {"O": 0, "R3 and not O": 1, "not R3 and not O": 0}}

    class GridCrossProduct(CrossProduct):
        def __init__(self) -> None:
            super().__init__(ground_env=GroundGrid(), machine=Chapter4RM(env_prop_enum=Props),
                             lf=GridLabels(), max_steps=world.horizon)
            n = len(self.crm.U) + len(self.crm.F) + len(self.crm.c_0)
            self.observation_space = gym.spaces.Box(0, max(W, H), shape=(2 + n,),
                                                    dtype=np.float32)
            self.action_space = gym.spaces.Discrete(4)

    return GridCrossProduct()


def run_pyrewardmachines(world: World, seed: int, episodes: int, hyper: dict,
                         n_eval: int) -> dict:
    from pycrm.agents.tabular import CounterfactualQLearningAgent

    W, H = world.width, world.height
    np.random.seed(seed)  # the agent's exploration uses numpy's global generator
    env = build_pycrm_env(world)
    GroundGrid = type(env.ground_env)
    env.ground_env.reset(seed=seed)
    agent = CounterfactualQLearningAgent(env, epsilon=hyper["epsilon"],
                                         learning_rate=hyper["alpha"],
                                         discount_factor=hyper["gamma"])
    GroundGrid.steps = 0
    t0, c0 = time.perf_counter(), time.process_time()
    with contextlib.redirect_stderr(io.StringIO()):  # its tqdm bar
        returns = agent.learn(episodes)
    train_successes = int(np.sum(returns > 0))
    train_time, train_cpu = time.perf_counter() - t0, time.process_time() - c0
    train_steps = GroundGrid.steps

    rng = np.random.default_rng(seed + 10_000)

    def greedy(obs) -> int:
        key = tuple(obs)
        vals = agent.q_table[key] if key in agent.q_table else np.zeros(4)
        best = np.flatnonzero(vals == vals.max())
        return int(best[rng.integers(best.size)])

    successes = 0
    eval_steps = 0
    t0 = time.perf_counter()
    for _ in range(n_eval):
        obs, _ = env.reset()
        trace = [world.label(*world.start)]
        for _t in range(world.horizon):
            obs, _r, term, trunc, _ = env.step(greedy(obs))
            eval_steps += 1
            g = env.to_ground_obs(obs)
            trace.append(world.label(int(g[0]), int(g[1])))
            if satisfies_prefix(trace) is not None or term or trunc:
                break
        successes += satisfies(trace)
    eval_time = time.perf_counter() - t0

    policy = {}
    for u in (0, 1):
        probs = np.zeros((H * W, 4))
        for s in range(H * W):
            x, y = s % W, s // W
            key = tuple(env._get_obs(np.array([x, y]), u, env.crm.c_0))
            vals = agent.q_table[key] if key in agent.q_table else np.zeros(4)
            best = vals == vals.max()
            probs[s] = best / best.sum()
        policy[str(u)] = probs.tolist()
    props_of = {"r1": Props.R1, "r2": Props.R2, "r3": Props.R3, "o": Props.O}
    table = []
    for u in (0, 1):
        row_ = []
        for lab in DISTINCT_LABELS:
            u1, _c, rf = env.crm.transition(u, env.crm.c_0, {props_of[a] for a in lab})
            r = rf(None, None, None)
            # the single terminal state: success if it paid the reward, else failure
            row_.append((2 if r > 0 else -1) if u1 in env.crm.F else int(u1))
        table.append(row_)
    return {"train_steps": train_steps, "train_seconds": train_time,
            "train_cpu_seconds": train_cpu, "train_successes": train_successes,
            "eval_steps": eval_steps, "eval_seconds": eval_time,
            "greedy_success_rate": successes / n_eval, "n_eval": n_eval,
            "q_states_visited": len(agent.q_table),
            "policy": policy,
            "automaton": {"initial": 0, "labels": [sorted(lab) for lab in DISTINCT_LABELS],
                          "next": table, "accepting": [2], "rejecting": [-1]}}


def raw_env_speed(peer: str, world: World, n: int = 20_000) -> float:
    """Steps per second of the peer's environment alone (uniform random actions)."""
    rng = np.random.default_rng(0)
    acts = rng.integers(0, 4, size=n)
    if peer == "lcrl":
        from lcrl.environments.SlipperyGrid import SlipperyGrid
        H, W = world.height, world.width
        g = SlipperyGrid(shape=[H, W], initial_state=[0, 0], slip_probability=world.slip)
        g.labels = np.full((H, W), "safe", dtype=object)
        g.action_space = list(ACTION_NAMES)
        t0 = time.perf_counter()
        for a in acts:
            g.step(ACTION_NAMES[a])
        return n / (time.perf_counter() - t0)
    # pyrewardmachines: the cross product (ground grid + labelling + machine), reset when done
    env = build_pycrm_env(world)
    env.ground_env.reset(seed=0)
    env.reset()
    t0 = time.perf_counter()
    for a in acts:
        _obs, _r, term, trunc, _ = env.step(int(a))
        if term or trunc:
            env.reset()
    return n / (time.perf_counter() - t0)


PEERS = {"lcrl": ("lcrl", run_lcrl), "pyrewardmachines": ("pycrm", run_pyrewardmachines)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("world")
    ap.add_argument("out")
    ap.add_argument("--peer", choices=sorted(PEERS), required=True)
    ap.add_argument("--config", choices=("defaults", "common"), default="defaults")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--episodes", type=int, default=2000)
    ap.add_argument("--eval", type=int, default=1000, dest="n_eval")
    args = ap.parse_args(argv)
    module, fn = PEERS[args.peer]
    try:
        __import__(module)
    except ImportError as e:
        print(f"peer {args.peer} not installed in {sys.prefix}: {e}", file=sys.stderr)
        return 3
    with open(args.world) as f:
        world = World(json.load(f))
    hyper = CONFIGS[args.peer][args.config]
    runs = []
    for seed in args.seeds:
        res = fn(world, seed, args.episodes, hyper, args.n_eval)
        res["seed"] = seed
        runs.append(res)
        print(f"{args.peer}/{args.config} seed {seed}: greedy success "
              f"{res['greedy_success_rate']:.3f}, {res['train_steps']} training steps in "
              f"{res['train_seconds']:.1f} s ({res['train_steps'] / res['train_seconds']:,.0f}"
              f" steps/s)", file=sys.stderr, flush=True)
    from importlib.metadata import version
    dist = {"lcrl": "lcrl", "pyrewardmachines": "pyrewardmachines"}[args.peer]
    out = {"peer": args.peer, "version": version(dist), "config": args.config,
           "hyperparameters": hyper, "episodes": args.episodes, "horizon": world.horizon,
           "python": sys.version.split()[0], "runs": runs,
           "raw_env_steps_per_second": raw_env_speed(args.peer, world)}
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(out, f)
    os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
