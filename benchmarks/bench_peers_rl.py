"""ltlrl's learners side by side with the peers' tabular Q-learning on the chapter-4 task.

What it measures
----------------
The world is ``ltlrl.envs.chapter4_world(slip=0.1)`` (15 x 10, thesis Fig. 4.2; map in
``ltlrl.envs.CHAPTER4_MAP``), the task ``(F(r1 & F r3) | F(r2 & F r3)) & G !o`` (thesis
Eq. 4.30) read over the episode (finite semantics, LTLf): an episode succeeds when its trace
visits ``r1`` or ``r2``, then ``r3``, and never ``o``; it ends on success, on entering ``o``, or
after ``--horizon`` (100) steps.  Every learner gets ``--episodes`` (2,000) training episodes.

Peers (each in its own environment and automaton format, rebuilt from a JSON export of the
ltlrl grid -- cell atoms, start, slip -- by ``benchmarks/peers_rl_worker.py``, which runs in a
separate virtualenv and never imports ltlrl):

- ``lcrl`` (LCRL): ``LCRL.train_ql`` on its ``SlipperyGrid`` (four moves, a slip picks one of
  the four uniformly, like ltlrl) with an ``LDBA`` subclass written for the task (accepting
  set ``[[2]]``, sink ``-1`` on ``o``); its reward is 1 when the accepting frontier empties;
- ``pyrewardmachines`` (module ``pycrm``): ``CounterfactualQLearningAgent`` on a
  ``CrossProduct`` of a gymnasium grid with a ``RewardMachine`` written for the task (reward 1
  on reaching ``r3`` after ``r1``/``r2``, the episode ends with reward 0 on ``o``);
- ``csrl``: not on PyPI (``pip download --no-deps csrl`` finds no distribution), reported as
  skipped unless importable in the peer venv.

Each peer runs with its own default hyperparameters (``--peer-configs defaults``) and with
the setting used for ltlrl's Q-learning (``common``: gamma 0.95, alpha 0.5, epsilon 0.1).
(LCRL 0.0.9.2's ``train_ql`` updates ``Q[s][greedy action]`` even on the steps where epsilon
exploration executed a random action, so once an action's value is positive it stays the
argmax and its learning rate never changes which actions are taken: its two settings give
identical runs for the same seed.)

``--no-obstacles`` is the adapter check: the same map with the ``o`` label removed from every
cell (``G !o`` then holds trivially; exact probabilities are then 1 for every policy with full
support, so look at the greedy rollouts, which have a horizon). There the peers do learn the
task within 2,000 episodes, which shows that their grids, automata and reward machines are
set up right and that on the chapter-4 map they fail for the reason the issue gives: their
exploration is a random walk that meets an obstacle before it ever sees a reward.

ltlrl: the shaped actor-critic of thesis Sec. 4.4 (``ltlrl.learners.ActorCritic`` with
``critic_init=ltlrl.shaping.critic_init(product, gamma=0.95, method="thesis")``, Eq. 4.33; 10
rollouts per iteration, 200 iterations = 2,000 episodes), the same with a zero critic, and
``ltlrl.learners.QLearning`` (batched, 10 episodes in lockstep), on
``compose(mdp, translate(task, semantics="finite"))`` with ``TaskReward()`` (+10 on
acceptance, a violation ends the episode).

Numbers reported per learner (mean and range over seeds):

- ``greedy success``: fraction of ``--eval`` (1,000) rollouts of the learned greedy policy
  (argmax, ties broken uniformly at random) whose trace satisfies the task, judged by the
  finite-trace monitor ``peers_rl_worker.satisfies`` (independent of ltlrl and of the peers),
  each simulated on the learner's own environment (peers: their env; ltlrl: batched rollouts on
  the product);
- ``exact P(success)``: the exact probability that the final policy satisfies the task, by a
  sparse linear solve on the product (``ltlrl.learners.reachability_probability``; no
  horizon); for the peers the product of the grid with the peer's own automaton (its
  transition table is read off the peer's automaton object), for the actor-critic both the
  learned stochastic softmax policy and its greedy policy; compared with ``Pmax`` from
  ``ltlrl.product.max_satisfaction(..., semantics="finite")``, checked with Storm
  (``Pmax=? [ !o U ((r1 | r2) & (!o U r3)) ]`` on the grid) when stormpy is installed;
- ``successful training episodes``: how many of the training episodes satisfied the task;
- ``steps/s``: environment steps taken during training / wall-clock seconds of training (one
  process, one core), and / CPU seconds of the process (``time.process_time``; on a shared
  machine the wall rate mostly measures the load); ltlrl's batched rollout sampling alone
  (``ltlrl.learners.rollout`` of 10,000 episodes of a fixed policy on the chapter-4 product,
  best of 5; goal >= 100,000 steps/s); the raw step rate of each peer's environment.

Run by hand (ltlrl's side in the project environment, the peers through their venv)::

    python -m venv /tmp/peers-rl && /tmp/peers-rl/bin/pip install lcrl pyrewardmachines
    taskset -c 0 python benchmarks/bench_peers_rl.py
        [--peer-python /tmp/peers-rl/bin/python] [--seeds 5] [--ltlrl-runs 20]
        [--episodes 2000] [--eval 1000] [--no-obstacles] [--out DIR]

(about 4-5 minutes on one shared core; ``--no-obstacles`` about 12 with ``--ltlrl-runs 5``).

``--peer-python`` defaults to ``$LTLRL_PEERS_PYTHON`` or ``/tmp/peers-rl/bin/python``; peers
that are not installed there are skipped with the reason printed. Results go to
``DIR/peers_rl.json`` (default ``benchmarks/results/peers_rl``, or ``peers_rl_no_obstacles``;
the world JSON for the worker is ``DIR/world.json``) and a markdown table is
printed for ``benchmarks/RESULTS.md`` (with the machine and ``uptime`` load).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core: no BLAS threads
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from types import SimpleNamespace  # noqa: E402

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402

from ltlrl.envs import CHAPTER4_TASK, chapter4_world  # noqa: E402
from ltlrl.learners import (ActorCritic, QLearning, TaskReward,  # noqa: E402
                            reachability_probability, rollout)
from ltlrl.ltl import translate  # noqa: E402
from ltlrl.product import LabelledMDP, compose, max_satisfaction  # noqa: E402
from ltlrl.shaping import critic_init  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from peers_rl_worker import satisfies  # noqa: E402  (the shared, independent monitor)

GAMMA = 0.95
PEERS = ("lcrl", "pyrewardmachines")
PEER_MODULES = {"lcrl": "lcrl", "pyrewardmachines": "pycrm", "csrl": "csrl"}
STORM_TASK = 'Pmax=? [ !"o" U (("r1" | "r2") & (!"o" U "r3")) ]'


# ------------------------------------------------------------------------------- the world
def world_json(world, mdp, horizon: int) -> dict:
    """The grid for the peer worker: ``world``'s geometry with ``mdp``'s cell labels."""
    return {"width": world.width, "height": world.height,
            "start": list(world.position(world.start)), "slip": world.slip,
            "labels": [sorted(lab) for lab in mdp.labels], "horizon": horizon,
            "task": CHAPTER4_TASK, "semantics": "finite",
            "coordinates": "cell (x, y), x from the left, y from the bottom, s = y*width + x; "
                           "actions 0 right, 1 up, 2 left, 3 down; a slip (probability slip) "
                           "replaces the action by one of the four uniformly"}


def storm_policy_probability(product, policy: np.ndarray) -> float | None:
    """Storm's probability of ``!fail U acc`` in the chain of ``policy`` on the product."""
    try:
        import stormpy
        from stormpy import environments as en

        from ltlrl.product.storm import to_stormpy_dtmc
    except ImportError:
        return None
    S, A = product.n_states, product.n_actions
    pi_op = sp.csr_matrix((policy.reshape(-1), (np.repeat(np.arange(S), A), np.arange(S * A))),
                          shape=(S, S * A))
    P_pi = (pi_op @ product.transitions).tocsr()
    P_pi.eliminate_zeros()
    model = to_stormpy_dtmc(P_pi, {"acc": product.accepting,
                                   "fail": product.rejecting | product.violating},
                            product.initial)
    env = en.Environment()  # state elimination: a direct solver, no iteration tolerance
    env.solver().set_linear_equation_solver_type(en.EquationSolverType.ELIMINATION)
    prop = stormpy.parse_properties('P=? [ !"fail" U "acc" ]')[0]
    result = stormpy.model_checking(model, prop, only_initial_states=True, environment=env)
    return float(result.get_value(int(product.initial)))


def storm_pmax_grid(mdp) -> float | None:
    """Storm's Pmax of the finite-trace task as a reachability property on the grid."""
    try:
        from ltlrl.product.storm import storm_pmax
        return float(storm_pmax(mdp, STORM_TASK))
    except ImportError:
        return None


# ------------------------------------------------------------------------------- evaluation
def exact_on_product(product, policy: np.ndarray) -> float:
    fail = product.rejecting | product.violating
    return float(reachability_probability(product, policy, product.accepting,
                                          avoid=fail)[product.initial])


def greedy_uniform(pi: np.ndarray) -> np.ndarray:
    """Greedy policy with ties spread uniformly (the rollout tie-breaking, in expectation)."""
    best = pi >= pi.max(axis=1, keepdims=True) - 1e-12
    return best / best.sum(axis=1, keepdims=True)


def monitor_success(product, ro) -> float:
    """Fraction of rollouts whose trace of grid labels satisfies the task (shared monitor)."""
    labels = product.mdp.labels
    cells = product.mdp_state[ro.states]  # (n, T+1)
    ok = 0
    for i in range(cells.shape[0]):
        trace = [labels[s] for s in cells[i, :ro.lengths[i] + 1]]
        ok += satisfies(trace)
    return ok / cells.shape[0]


def peer_exact(mdp, run: dict) -> float:
    """Exact success probability of a peer's greedy policy over (cell, peer automaton state)
    on the product of the grid with the peer's own automaton table."""
    aut = run["automaton"]
    labels = [frozenset(x) for x in aut["labels"]]
    index = {lab: j for j, lab in enumerate(labels)}
    lab_of = np.array([index[lab] for lab in mdp.labels])
    nxt = np.array(aut["next"])  # (n_u, n_labels): next u, 2 accept, -1 reject
    n_u = nxt.shape[0]
    S, A = mdp.n_states, mdp.n_actions
    acc, rej = S * n_u, S * n_u + 1
    n = S * n_u + 2
    P = mdp.transitions.tocoo()  # rows s*A + a, cols s'
    rows, cols, vals = [], [], []
    for u in range(n_u):
        u1 = nxt[u, lab_of[P.col]]
        col = np.where(u1 == 2, acc, np.where(u1 == -1, rej, u1 * S + P.col))
        s, a = P.row // A, P.row % A
        rows.append((u * S + s) * A + a)
        cols.append(col)
        vals.append(P.data)
    for z in (acc, rej):
        rows.append(np.arange(A) + z * A)
        cols.append(np.full(A, z))
        vals.append(np.ones(A))
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n * A, n))
    pol = np.full((n, A), 1.0 / A)
    for u in range(n_u):
        pol[u * S:(u + 1) * S] = np.array(run["policy"][str(u)])
    # both peers start in their initial automaton state without reading the start cell's
    # label (empty on the chapter-4 map, so this agrees with ltlrl's convention)
    u0 = int(aut["initial"])
    model = SimpleNamespace(n_states=n, n_actions=A, transitions=T, initial=u0 * S + mdp.initial)
    target = np.zeros(n, dtype=bool)
    target[acc] = True
    avoid = np.zeros(n, dtype=bool)
    avoid[rej] = True
    return float(reachability_probability(model, pol, target, avoid=avoid)[model.initial])


# ------------------------------------------------------------------------------- ltlrl side
def run_ltlrl(product, *, runs: int, episodes: int, horizon: int, n_eval: int,
              seed: int) -> dict:
    rollouts = 10
    iterations = -(-episodes // rollouts)
    init = critic_init(product, gamma=GAMMA, method="thesis")
    learners = {
        "ltlrl shaped actor-critic (thesis init)":
            lambda rng: ActorCritic(product, TaskReward(), gamma=GAMMA, rollouts=rollouts,
                                    horizon=horizon, critic_init=init, seed=rng),
        "ltlrl actor-critic (zero init)":
            lambda rng: ActorCritic(product, TaskReward(), gamma=GAMMA, rollouts=rollouts,
                                    horizon=horizon, seed=rng),
        "ltlrl q_learning":
            lambda rng: QLearning(product, TaskReward(), gamma=GAMMA, alpha=0.5, epsilon=0.1,
                                  rollouts=rollouts, horizon=horizon, seed=rng),
    }
    terminal = product.accepting | product.rejecting | product.violating
    seeds = np.random.SeedSequence(seed).spawn(runs)
    out = {}
    for name, make in learners.items():
        rs = []
        for j, ss in enumerate(seeds):
            rng = np.random.default_rng(ss)
            agent = make(rng)
            t0, c0 = time.perf_counter(), time.process_time()
            hist = agent.train(iterations, progress=False)
            secs, cpu = time.perf_counter() - t0, time.process_time() - c0
            pi = hist.policy
            greedy = greedy_uniform(pi)
            ro = rollout(product, greedy, n=n_eval, horizon=horizon, terminal=terminal,
                         seed=rng)
            r = {"seed": j, "train_steps": int(hist.steps), "train_seconds": secs,
                 "train_cpu_seconds": cpu,
                 "train_successes": int(round(float(np.nansum(hist.success_rate)) * rollouts)),
                 "greedy_success_rate": monitor_success(product, ro),
                 "exact_greedy": exact_on_product(product, greedy)}
            if isinstance(agent, ActorCritic):
                r["exact_policy"] = exact_on_product(product, pi)
                r["storm_policy"] = storm_policy_probability(product, pi)
                ro_s = rollout(product, pi, n=n_eval, horizon=horizon, terminal=terminal,
                               seed=rng)
                r["policy_success_rate"] = monitor_success(product, ro_s)
            rs.append(r)
        out[name] = {"episodes": iterations * rollouts, "runs": rs}
        summary = summarise(rs)
        print(f"{name}: greedy success {summary['greedy_success_rate']}, exact "
              f"{summary['exact_greedy']}, {summary['steps_per_second']} steps/s",
              file=sys.stderr, flush=True)
    return out


def sampling_speed(product, policy: np.ndarray, *, n: int, horizon: int,
                   repeats: int = 5) -> dict:
    """Batched rollout sampling: best of ``repeats`` runs of ``n`` episodes."""
    terminal = product.accepting | product.rejecting | product.violating
    best, best_cpu, steps = 0.0, 0.0, 0
    for k in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        ro = rollout(product, policy, n=n, horizon=horizon, terminal=terminal, seed=k)
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
        best, best_cpu, steps = max(best, ro.steps / dt), max(best_cpu, ro.steps / dc), ro.steps
    return {"episodes": n, "horizon": horizon, "steps": steps, "steps_per_second": best,
            "steps_per_cpu_second": best_cpu, "mean_length": steps / n}


# ------------------------------------------------------------------------------- peers
def peer_available(python: str, peer: str) -> tuple[bool, str]:
    if not Path(python).exists():
        return False, f"peer python {python} not found (create the venv, see the docstring)"
    mod = PEER_MODULES[peer]
    p = subprocess.run([python, "-c", f"import {mod}"], capture_output=True, text=True)
    if p.returncode != 0:
        last = (p.stderr.strip().splitlines() or ["?"])[-1]
        extra = (" (csrl is not on PyPI: `pip download --no-deps csrl` finds no distribution)"
                 if peer == "csrl" else "")
        return False, f"{peer} not importable by {python}: {last}{extra}"
    return True, ""


def run_peer(python: str, peer: str, config: str, world_path: Path, out_dir: Path, *,
             seeds: int, episodes: int, n_eval: int) -> dict | None:
    out = out_dir / f"{peer}_{config}.json"
    cmd = [python, str(HERE / "peers_rl_worker.py"), str(world_path), str(out), "--peer", peer,
           "--config", config, "--episodes", str(episodes), "--eval", str(n_eval),
           "--seeds", *map(str, range(seeds))]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "CUDA_VISIBLE_DEVICES": "",
           "TF_CPP_MIN_LOG_LEVEL": "3"}
    p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=None, text=True)
    if p.returncode != 0:
        print(f"SKIP {peer}/{config}: worker exited with {p.returncode}", file=sys.stderr)
        return None
    with open(out) as f:
        return json.load(f)


# ------------------------------------------------------------------------------- report
def _stat(xs: list[float], fmt: str) -> str:
    xs = np.asarray(xs, dtype=float)
    if xs.size == 1:
        return format(xs[0], fmt)
    return f"{format(xs.mean(), fmt)} ({format(xs.min(), fmt)}-{format(xs.max(), fmt)})"


def summarise(runs: list[dict]) -> dict:
    s = {"greedy_success_rate": _stat([r["greedy_success_rate"] for r in runs], ".3f"),
         "exact_greedy": _stat([r["exact_greedy"] for r in runs], ".3f"),
         "steps_per_second": _stat([r["train_steps"] / r["train_seconds"] for r in runs],
                                   ",.0f"),
         "steps_per_cpu_second": _stat([r["train_steps"] / r["train_cpu_seconds"]
                                        for r in runs], ",.0f")}
    if "exact_policy" in runs[0]:
        s["exact_policy"] = _stat([r["exact_policy"] for r in runs], ".3f")
    return s


def machine() -> str:
    model = platform.processor() or "?"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except OSError:
        pass
    try:
        load = open("/proc/loadavg").read().split()[:3]
    except OSError:
        load = ["?"] * 3
    return f"{model}, {os.cpu_count()} cores, load average {' '.join(load)}"


def table(results: dict) -> str:
    pmax = results["pmax"]
    lines = [f"| learner | runs | successful training episodes (of {results['episodes']:,}) "
             "| greedy rollouts "
             "satisfying the task | exact P, greedy policy | exact P, final policy | final / "
             "Pmax | runs >= 0.9 Pmax | training steps/s (wall) | training steps/s (CPU) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, res in results["learners"].items():
        rs = res["runs"]
        key = "exact_policy" if "exact_policy" in rs[0] else "exact_greedy"
        ex = [r[key] for r in rs]
        good = sum(e >= 0.9 * pmax for e in ex)
        final = _stat(ex, ".3f") + (" (softmax)" if key == "exact_policy" else " (greedy)")
        lines.append(
            f"| {name} | {len(rs)} | {_stat([r['train_successes'] for r in rs], '.0f')} | "
            f"{_stat([r['greedy_success_rate'] for r in rs], '.3f')} | "
            f"{_stat([r['exact_greedy'] for r in rs], '.3f')} | {final} | "
            f"{np.mean(ex) / pmax:.2f} | {good}/{len(rs)} | "
            f"{_stat([r['train_steps'] / r['train_seconds'] for r in rs], ',.0f')} | "
            f"{_stat([r['train_steps'] / r['train_cpu_seconds'] for r in rs], ',.0f')} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--peer-python",
                    default=os.environ.get("LTLRL_PEERS_PYTHON", "/tmp/peers-rl/bin/python"))
    ap.add_argument("--peers", nargs="*", default=list(PEERS) + ["csrl"])
    ap.add_argument("--peer-configs", nargs="+", default=["defaults", "common"],
                    choices=["defaults", "common"])
    ap.add_argument("--seeds", type=int, default=5, help="runs per peer")
    ap.add_argument("--ltlrl-runs", type=int, default=20, help="runs per ltlrl learner")
    ap.add_argument("--episodes", type=int, default=2000)
    ap.add_argument("--horizon", type=int, default=100)
    ap.add_argument("--eval", type=int, default=1000, dest="n_eval")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--slip", type=float, default=0.1)
    ap.add_argument("--no-obstacles", action="store_true",
                    help="adapter check: the same map with every obstacle cell made free "
                         "(the peers then learn, showing their set-ups are right)")
    ap.add_argument("--out", type=Path, default=None,
                    help="default benchmarks/results/peers_rl (or peers_rl_no_obstacles)")
    args = ap.parse_args(argv)
    if args.out is None:
        args.out = HERE / "results" / ("peers_rl_no_obstacles" if args.no_obstacles
                                       else "peers_rl")
    args.out.mkdir(parents=True, exist_ok=True)

    world = chapter4_world(slip=args.slip)
    mdp = world.to_mdp()
    if args.no_obstacles:  # obstacles are ordinary cells labelled o: drop the label, keep o
        mdp = LabelledMDP(mdp.transitions, [lab - {"o"} for lab in mdp.labels], mdp.initial,
                          action_names=mdp.action_names, positions=mdp.positions,
                          atoms=mdp.atoms)
    world_path = args.out / "world.json"
    world_path.write_text(json.dumps(world_json(world, mdp, args.horizon)))
    product = compose(mdp, translate(CHAPTER4_TASK, semantics="finite"))
    pmax = float(max_satisfaction(mdp, CHAPTER4_TASK, semantics="finite").probability)
    pmax_storm = storm_pmax_grid(mdp)
    print(f"Pmax (finite semantics) = {pmax:.6f}; Storm: {pmax_storm}", file=sys.stderr)
    results = {"date": time.strftime("%Y-%m-%d", time.gmtime()), "machine": machine(),
               "task": CHAPTER4_TASK, "semantics": "finite", "slip": args.slip,
               "obstacles": not args.no_obstacles,
               "horizon": args.horizon, "episodes": args.episodes, "pmax": pmax,
               "pmax_storm": pmax_storm, "learners": {}, "skipped": {}}

    for peer in args.peers:
        ok, why = peer_available(args.peer_python, peer)
        if not ok:
            print(f"SKIP {why}", file=sys.stderr)
            results["skipped"][peer] = why
            continue
        if peer == "csrl":
            results["skipped"][peer] = "csrl is importable but has no adapter in this script"
            continue
        for config in args.peer_configs:
            res = run_peer(args.peer_python, peer, config, world_path, args.out,
                           seeds=args.seeds, episodes=args.episodes, n_eval=args.n_eval)
            if res is None:
                results["skipped"][f"{peer}/{config}"] = "worker failed"
                continue
            for r in res["runs"]:
                r["exact_greedy"] = peer_exact(mdp, r)
                del r["policy"]
            hp = res["hyperparameters"]
            name = (f"{peer} {res['version']} Q-learning ({config}: gamma {hp['gamma']}, "
                    f"alpha {hp['alpha']}, eps {hp['epsilon']})")
            if peer == "pyrewardmachines":
                name = name.replace("Q-learning", "counterfactual Q-learning")
            results["learners"][name] = {"episodes": res["episodes"], "runs": res["runs"],
                                         "raw_env_steps_per_second":
                                             res["raw_env_steps_per_second"]}
            print(f"{name}: {summarise(res['runs'])}", file=sys.stderr, flush=True)

    results["learners"].update(run_ltlrl(product, runs=args.ltlrl_runs,
                                         episodes=args.episodes, horizon=args.horizon,
                                         n_eval=args.n_eval, seed=args.seed))
    # batched rollout sampling speed: a learned (shaped AC) policy and the uniform policy
    ac = ActorCritic(product, TaskReward(), gamma=GAMMA, horizon=args.horizon,
                     critic_init=critic_init(product, gamma=GAMMA, method="thesis"), seed=0)
    ac.train(-(-args.episodes // 10), progress=False)
    uniform = np.full((product.n_states, product.n_actions), 1.0 / product.n_actions)
    results["sampling"] = {
        "learned policy": sampling_speed(product, ac.policy, n=10_000, horizon=args.horizon),
        "uniform policy": sampling_speed(product, uniform, n=10_000, horizon=args.horizon)}
    results["machine_after"] = machine()

    (args.out / "peers_rl.json").write_text(json.dumps(results, indent=1))
    print(f"\nMachine: {results['machine']} (after: {results['machine_after']}); "
          f"{results['date']}")
    print(f"Pmax = {pmax:.4f} (Storm: {pmax_storm})\n")
    print(table(results))
    print()
    for name, s in results["sampling"].items():
        print(f"batched rollout sampling ({name}, {s['episodes']} episodes, mean length "
              f"{s['mean_length']:.1f}): {s['steps_per_second']:,.0f} steps/s wall, "
              f"{s['steps_per_cpu_second']:,.0f} steps per CPU second")
    for name, res in results["learners"].items():
        if "raw_env_steps_per_second" in res:
            print(f"{name}: raw env {res['raw_env_steps_per_second']:,.0f} steps/s")
    diffs = [abs(r["storm_policy"] - r["exact_policy"])
             for res in results["learners"].values() for r in res["runs"]
             if r.get("storm_policy") is not None]
    if diffs:
        print(f"Storm check of the actor-critic policies' exact P: {len(diffs)} policies, max "
              f"|ltlrl - Storm| = {max(diffs):.2e}")
    for k, v in results["skipped"].items():
        print(f"skipped {k}: {v}")
    print(f"\nJSON: {args.out / 'peers_rl.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
