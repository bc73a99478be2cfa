"""LCRL's continuous learner (DDPG, PyPI ``lcrl``) on the chapter-4 point robot (issue 11).

Runs in a separate venv that has ``lcrl`` (it pulls TensorFlow); ltlrl is *not* imported, so
the robot and the task automaton are restated here in LCRL's own API:

    /work/venv-sb3/bin/python benchmarks/peers_lcrl_robot.py --budget 100000 --seed 0

* MDP: the 15 x 10 chapter-4 world as ``ltlrl/PointRobot-v0`` (start (0.5, 9.5), step length
  1, Gaussian noise 0.1, clipped to the box), except that the action is LCRL-DDPG's one
  continuous action ``a in [-1, 1]``, the heading angle ``a * pi`` (the four headings of the
  ltlrl robot are ``a = 0, 0.5, +-1, -0.5``: the continuous robot can do what the grid robot
  can, so the discretised Pmax 1.0 stays the reference).
* LDBA (LCRL's convention: a class with ``step(label)``, rejecting sink -1,
  ``accepting_sets``): ``(F(r1 & F r3) | F(r2 & F r3)) & G !o`` -- 0 --r1|r2--> 1 --r3--> 2
  (accepting), ``o`` -> -1. LCRL's DDPG loop has no step limit of its own (an episode ends
  only in the rejecting sink), so the 200-step limit of ``PointRobot-v0`` is a label
  ``timeout`` that leads to -1.
* Compatibility shims (LCRL 0.0.9.2 was written for TensorFlow 2 / Keras 2; run it with
  ``pip install lcrl "tensorflow<2.16"``): ``layers.Input(shape=n)`` with an int, and the
  legacy Adam (see ``main``).
* Budget: ``--budget`` env steps; the run is stopped there and the per-automaton-state actors
  are taken from LCRL's training loop; the greedy actor (no exploration noise) is evaluated
  on 100 episodes of 200 steps with the finite-semantics success criterion of ltlrl (reach
  state 2 before ``o`` or the limit).

Prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import time

import numpy as np

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")

MAP = """S..............
...............
######....#####
...............
.11...#....22..
.11...#....22..
......#........
..#########..##
.............33
.............33"""
H, W = 10, 15
GRID = [line for line in MAP.splitlines()]
LIMIT = 200


def cell_label(x: float, y: float) -> str:
    c = min(int(x), W - 1)
    r = H - 1 - min(int(y), H - 1)
    ch = GRID[r][c]
    return "o" if ch == "#" else (f"r{ch}" if ch.isdigit() else "")


class Budget(Exception):
    pass


class Robot:
    """LCRL MDP API: current_state, reset(), step(action), state_label(state), action_space."""

    def __init__(self, budget: int, rng: np.random.Generator) -> None:
        self.initial_state = np.array([0.5, 9.5])
        self.current_state = self.initial_state.copy()
        self.action_space = [1, -1]
        self.t = 0
        self.steps = 0
        self.budget = budget
        self.rng = rng

    def reset(self) -> None:
        self.current_state = self.initial_state.copy()
        self.t = 0

    def move(self, a: float) -> np.ndarray:
        ang = float(np.clip(a, -1, 1)) * np.pi
        nxt = self.current_state + np.array([np.cos(ang), np.sin(ang)]) \
            + 0.1 * self.rng.standard_normal(2)
        self.current_state = np.clip(nxt, [0, 0], [W, H])
        self.t += 1
        return self.current_state

    def step(self, action) -> np.ndarray:
        if self.steps >= self.budget:
            raise Budget
        self.steps += 1
        return self.move(float(np.squeeze(action[0])))

    def state_label(self, state) -> str:
        if self.t >= LIMIT:
            return "timeout"
        return cell_label(float(state[0]), float(state[1]))


def make_ldba():
    from lcrl.automata.ldba import LDBA

    ldba = LDBA(accepting_sets=[[2]])

    def step(self, label):
        q = self.automaton_state
        if q == -1 or label in ("o", "timeout"):
            self.automaton_state = -1
        elif q == 0 and label in ("r1", "r2"):
            self.automaton_state = 1
        elif q == 1 and label == "r3":
            self.automaton_state = 2
        return self.automaton_state

    ldba.step = step.__get__(ldba, LDBA)
    return ldba


def evaluate(actors: dict, episodes: int, seed: int) -> float:
    import tensorflow as tf

    rng = np.random.default_rng(seed)
    robot = Robot(10**12, rng)
    wins = 0
    for _ in range(episodes):
        robot.reset()
        q = 0
        for _ in range(LIMIT):
            actor = actors.get(q, actors[0])
            a = float(np.clip(tf.squeeze(actor(tf.expand_dims(
                tf.convert_to_tensor(robot.current_state), 0))).numpy(), -1, 1))
            x, y = robot.move(a)
            lab = cell_label(x, y)
            if lab == "o":
                break
            if q == 0 and lab in ("r1", "r2"):
                q = 1
            elif q == 1 and lab == "r3":
                wins += 1
                break
    return wins / episodes


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-episodes", type=int, default=100)
    a = ap.parse_args()
    import keras
    import tensorflow as tf
    from lcrl.core.lcrl_core import LCRL

    # LCRL 0.0.9.2 calls layers.Input(shape=(n)) -- an int, which Keras 3 rejects ("Cannot
    # convert '2' to a shape"); a one-line shim turns it into the tuple it means.
    _input = keras.layers.Input

    def _input_tuple(shape=None, **kw):
        return _input(shape=(shape,) if isinstance(shape, int) else shape, **kw)

    keras.layers.Input = _input_tuple
    # LCRL shares one Adam between the DDPG modules of the automaton states and creates a
    # module when a new state is first reached; Keras' new optimizers refuse variables they
    # were not built with ("The optimizer cannot recognize variable dense_39/kernel:0"), the
    # legacy one (what LCRL was written against) accepts them.
    tf.keras.optimizers.Adam = tf.keras.optimizers.legacy.Adam

    random.seed(a.seed)
    np.random.seed(a.seed)
    tf.random.set_seed(a.seed)
    robot = Robot(a.budget, np.random.default_rng(a.seed))
    task = LCRL(robot, make_ldba(), discount_factor=0.99, learning_rate=0.05,
                decaying_learning_rate=False, epsilon=0.1)
    t0 = time.perf_counter()
    actors = None
    devnull = open(os.devnull, "w")
    stdout, sys.stdout = sys.stdout, devnull  # LCRL prints a line per episode
    try:
        task.train_ddpg(number_of_episodes=10**9, iteration_threshold=LIMIT,
                        ddpg_replay_buffer_size=100_000)
    except Budget as exc:
        tb = exc.__traceback__
        while tb is not None:
            if "actor_dict" in tb.tb_frame.f_locals:
                actors = tb.tb_frame.f_locals["actor_dict"]
            tb = tb.tb_next
    finally:
        sys.stdout = stdout
    secs = time.perf_counter() - t0
    rate = evaluate(actors, a.eval_episodes, 10_000 + a.seed) if actors else 0.0
    print(json.dumps({"learner": "LCRL ddpg", "seed": a.seed, "budget": a.budget,
                      "steps": robot.steps, "seconds": round(secs, 1),
                      "steps_per_second": round(robot.steps / secs, 1),
                      "episodes": len(task.q_at_initial_state),
                      "greedy_success": rate, "pmax_discretised": 1.0}))


if __name__ == "__main__":
    main()
