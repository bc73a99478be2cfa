"""``ltlrl reproduce clustering``: plain against task-constrained behaviour clustering.

The question: demonstrators satisfy the same task in different ways; does
non-parametric BCIRL (Algorithm 4, :func:`ltlrl.irl.nonparametric_bcirl`) separate the ways
when it runs on the product of the MDP with the task automaton, with features replicated per
automaton state, and not when it runs on the plain MDP with the same features? And what does
it cost, which features are needed, how do the baselines fare?

Settings (:data:`SETTINGS`, built by :func:`build_setting`), each with two demonstrators
whose behaviour depends on the stage of the task:

- ``grid5``: the 5 x 5 grid of ``tests/irl/test_clustering.py`` (start bottom left, ``r1``
  top left, ``r2`` bottom right, ``r3`` top right), task ``F(r1 & F r3) | F(r2 & F r3)``.
  Expert "via r1" prefers *up* before a region and *right* after it, expert "via r2" *right*
  then *up*; over a whole demonstration both take about as many up as right moves.
  Base features: action indicators (4).
- ``chapter4``: the 15 x 10 world of thesis Fig. 4.2 (:mod:`ltlrl.envs.chapter4`), task
  Eq. 4.30. Expert "r1, right gap" goes to ``r1`` and then through the right gap of the lower
  wall, expert "r2, left gap" to ``r2`` and then through the left gap (each avoids the other
  region and the other gap). Base features: action indicators.
- ``driving``: the grid driving task of thesis Sec. 3.7 (:mod:`ltlrl.envs.driving`, five
  lanes) with two more atoms, ``pass_left`` (overtaking a car that is in a lane to the
  right) and ``pass_right``, and the rule ``G(pass_left -> F pass_right)``: every overtake on
  the left is eventually followed by one on the right. Its automaton remembers whether the
  last overtake was on the left, which is what separates the styles: one driver eases off
  (brakes when the next car is still far) after overtaking on the left, the other after
  overtaking on the right. Both brake equally often overall, in the same situations and
  lanes, so nothing on the MDP's state tells them apart. Demonstrations start just after an
  overtake (either side) and last 45 steps. Base features: indicators of
  (far / near / overtaking) x action (18). The thesis's 43 features (7 situations x 6
  actions + lane) give the product 86 weights per cluster, which the study's demonstrations
  pay for, but 15 demonstrations of 30 steps per style did not.

Experts and data. Every expert ``e`` has a true reward ``r_e`` on the product MDP (step costs,
a bonus for completing the task, its preferences); its demonstrator follows the optimal
policy of ``r_e`` (``gamma`` :data:`GAMMA_TRUE`; for ``driving`` the soft-optimal policy at
temperature 0.3) and takes a uniformly random action with probability ``noise``; the grid
moves slip with probability ``slip`` (for ``driving`` a random action is executed instead of
the chosen one with probability ``slip``). Each data set draws ``noise ~ U[0.05, 0.25]`` and
``slip ~ U[0.05, 0.2]`` from its own seed. On the grids only demonstrations that satisfy the
task are kept (one that hits an obstacle, or has not finished after ``max_length`` steps, is
discarded), as a user records successful demonstrations. Demonstrations are recorded on the MDP (the product state
projected away) and lifted again by the automaton, as :func:`ltlrl.irl.lift` does.

Methods, each on the plain MDP (base features) and on the product (the base features
replicated per automaton state, :func:`product_features`; terminal states where the
demonstrations end):

- ``np``: non-parametric BCIRL with the options :data:`NP_OPTIONS` (split-merge moves, the
  exact likelihood gradient in the M-step);
- ``em``: parametric BCIRL (EM, Algorithm 3; Babes-Vroman et al. 2011) with the true number
  of behaviours ``K`` (an advantage the non-parametric method does not have);
- ``single``: one reward for all demonstrations, fitted as the clusters' rewards are
  (:func:`ltlrl.irl.bcirl` with ``K = 1``);
- ``maxent``: one MaxEnt IRL over all demonstrations (:func:`ltlrl.irl.maxent_irl`, feature
  matching);
- ``kmeans``: k-means (``K`` true, numpy, :func:`kmeans`) on each demonstration's mean
  feature vector along its steps, then one reward per k-means cluster fitted as the
  clusters' rewards are (for the EVD and likelihoods).

Metrics: ARI and NMI against the true experts; the expected value difference
(:func:`ltlrl.irl.expected_value_difference`, Choi and Kim 2012: the greedy optimal policy of
each cluster's learned reward is evaluated under its members' true rewards on the product;
``evd_soft`` evaluates the cluster's own MaxEnt policy instead; ``*_relative`` divides by the
value gap between the expert's optimal policy and the uniform policy); the per-step
log-likelihood of as many held-out demonstrations (new data from the same experts) under the
learned mixture (actions only, the dynamics are common). The feature study (on
``feature_runs`` data sets) runs ``np`` with other feature sets: the product MDP with the
*unreplicated* base features (is it the product's dynamics or the features?), and richer
plain and product features.

Seeds. The settings and :data:`NP_OPTIONS` were chosen on data sets ``job_seeds(1000, n)``;
the report (``docs/task_clustering.md``) uses ``job_seeds(0, 20)``, which the choices never
saw. Every data set is a pure function of its seed (:func:`data_set_job`), so results do not
depend on where the jobs run.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from ltlrl import irl
from ltlrl.experiments.plots import pyplot

if TYPE_CHECKING:  # the MDP contract (ltlrl.product.contract)
    from ltlrl.product import LabelledMDP, ProductMDP

__all__ = ["GAMMA", "GAMMA_TRUE", "SETTINGS", "METHODS", "NP_OPTIONS", "FEATURE_VARIANTS",
           "Setting", "build_setting", "product_features", "describe_product_features",
           "expert_policies", "generate_demonstrations", "kmeans", "data_set_job",
           "task_clustering_study",
           "reproduce_task_clustering", "summary_lines", "markdown_tables", "plot_study"]

#: Discount of the IRL models (thesis Sec. 3.7).
GAMMA = 0.9
#: Discount of the experts' true rewards (their planning) and of the EVD.
GAMMA_TRUE = 0.98
#: The settings of the study.
SETTINGS = ("grid5", "chapter4", "driving")
#: The methods, each run on the plain MDP and on the product.
METHODS = ("np", "em", "single", "maxent", "kmeans")
#: Ascent steps of the one-reward fit of each k-means cluster.
KMEANS_STEPS = 20
#: Options of non-parametric BCIRL in the study (chosen on the tuning seeds): split-merge
#: moves (with Algorithm 4's prior draws the product reached ARI >= 0.9 in 3-8 of 10 tuning
#: data sets per setting, split-merge in 10 of 10), the exact likelihood gradient in the
#: M-step (the MaxEnt gradient with the demonstrations' horizons does not learn the step
#: cost that makes the task's terminal states attractive: a one-cluster fit on the first
#: ``grid5`` tuning product stops at log-likelihood -836, against -250), one split proposal
#: of 5 restricted-EM rounds per move and at most 12 sweeps (time: on 10 driving tuning data
#: sets the defaults gave the same mean ARI, 0.83 against 0.84, at about 3 times the cost).
NP_OPTIONS: dict[str, Any] = {"alpha": 3.0, "proposal": "split-merge", "m_step": "likelihood",
                              "split_proposals": 1, "split_iterations": 5, "max_iter": 12,
                              "min_iter": 5, "patience": 3, "vi_tol": 1e-3}
#: Options of parametric BCIRL (EM) in the study.
EM_OPTIONS: dict[str, Any] = {"m_step": "likelihood", "max_iter": 20, "vi_tol": 1e-3}
#: Options of MaxEnt IRL in the study.
MAXENT_OPTIONS: dict[str, Any] = {"max_iter": 100, "vi_tol": 1e-3}
#: Ranges of the per-data-set noise (random-action probability) and slip.
NOISE_RANGE = (0.05, 0.25)
SLIP_RANGE = (0.05, 0.2)
#: Feature variants of the feature study: (model, feature set), with ``"product"`` the base
#: features replicated per automaton state and ``"product-mdp"`` the product MDP with the
#: unreplicated base features.
FEATURE_VARIANTS = ("plain:base", "product-mdp:base", "product:base", "plain:rich",
                    "product:rich")


# ----------------------------------------------------------------------------- settings
@dataclass(frozen=True, eq=False)
class Setting:
    """One setting of the study: the MDP, the task's product and the experts.

    Attributes:
        name, description: identification.
        spec: the LTL task (finite-trace reading).
        mdp: the plain labelled MDP (with the data set's slip).
        product: ``compose(mdp, translate(spec))``.
        terminal: ``(S_p,)`` bool, where demonstrations end (accepting or violating states;
            all False for a task without an end, ``driving``).
        keep_accepting: keep only demonstrations that end in an accepting state.
        rewards: ``(E, S_p, A)`` the experts' true rewards on the product.
        expert_names: ``E`` names.
        expert_temperature: 0 for greedy optimal demonstrators, else the soft-VI temperature.
        features: named feature sets on the plain MDP, ``(S, A, d)`` each; ``"base"`` and
            ``"rich"`` name two of them (:attr:`base`, :attr:`rich`).
        base, rich: the keys of the base and the richer feature set.
        n_per_expert: demonstrations per expert in a data set.
        max_length: steps per demonstration (at most; the grids stop at the task's end).
        starts: product states the demonstrations start from (uniformly).
    """

    name: str
    description: str
    spec: str
    mdp: LabelledMDP
    product: ProductMDP
    terminal: np.ndarray
    keep_accepting: bool
    rewards: np.ndarray
    expert_names: tuple[str, ...]
    expert_temperature: float
    features: dict[str, np.ndarray] = field(repr=False)
    base: str
    rich: str
    n_per_expert: int
    max_length: int
    starts: np.ndarray

    @property
    def n_experts(self) -> int:
        return int(self.rewards.shape[0])

    @property
    def model_terminal(self) -> np.ndarray | None:
        """The terminal mask for the product models (``None`` when the task has no end)."""
        return self.terminal if self.terminal.any() else None


GRID5_MAP = "1...3\n.....\n.....\n.....\nS...2\n"
GRID5_TASK = "F(r1 & F r3) | F(r2 & F r3)"
DRIVING_RULE = "G(pass_left -> F pass_right)"
#: Lanes of the driving task.
DRIVING_LANES = 5
#: Steps of a driving demonstration.
DRIVING_LENGTH = 45
#: Reward of braking while the next car is far, after the overtake side that the style eases off after.
DRIVING_EASE_OFF = 1.3


def _enter(product: Any, value: np.ndarray) -> np.ndarray:
    """``(S_p, A)``: the expected ``value[s']`` of the state an action enters."""
    S, A = product.n_states, product.n_actions
    return np.asarray(product.transitions @ np.asarray(value, dtype=np.float64)).reshape(S, A)


def _live_first_state(product: Any) -> np.ndarray:
    q = np.asarray(product.automaton_state)
    return q == q[product.initial]


def _grid_feature_sets(mdp: Any) -> dict[str, np.ndarray]:
    """The ``ltlrl cluster`` feature sets ``actions`` and ``labels`` of a grid MDP."""
    from ltlrl.experiments.clustering import grid_features

    return {name: grid_features(mdp, name) for name in ("actions", "labels")}


def _grid5(slip: float) -> Setting:
    from ltlrl.envs import GridWorld
    from ltlrl.ltl import translate
    from ltlrl.product import compose

    grid = GridWorld.from_ascii(GRID5_MAP, slip=slip)
    mdp = grid.to_mdp()
    prod = compose(mdp, translate(GRID5_TASK, semantics="finite"))
    S, A = prod.n_states, prod.n_actions
    first = _live_first_state(prod)            # before reaching a region
    done = _enter(prod, prod.accepting)
    rewards = []
    for before, after in ((1, 0), (0, 1)):     # up then right (via r1), right then up (via r2)
        r = np.full((S, A), -1.0)
        r[first, before] = -0.2
        r[~first, after] = -0.2
        rewards.append(r + 10.0 * done)
    return Setting(name="grid5", description="5 x 5 grid, two ways of satisfying the task "
                   "(tests/irl/test_clustering.py)", spec=GRID5_TASK, mdp=mdp, product=prod,
                   terminal=prod.accepting | prod.rejecting, keep_accepting=True,
                   rewards=np.stack(rewards), expert_names=("via r1", "via r2"),
                   expert_temperature=0.0, features=_grid_feature_sets(mdp), base="actions",
                   rich="labels", n_per_expert=15, max_length=30,
                   starts=np.array([prod.initial]))


def _chapter4(slip: float) -> Setting:
    from ltlrl.envs import CHAPTER4_MAP, CHAPTER4_TASK, GridWorld
    from ltlrl.ltl import translate
    from ltlrl.product import compose

    grid = GridWorld.from_ascii(CHAPTER4_MAP, slip=slip)
    mdp = grid.to_mdp()
    prod = compose(mdp, translate(CHAPTER4_TASK, semantics="finite"))
    S, A = prod.n_states, prod.n_actions
    pos = grid.positions()[np.asarray(prod.mdp_state)]
    x, y = pos[:, 0], pos[:, 1]
    labs = prod.labels
    r1 = np.array(["r1" in lab for lab in labs])
    r2 = np.array(["r2" in lab for lab in labs])
    left_gap = (y == 2) & (x <= 1)             # the gaps of the lower wall (row y = 2)
    right_gap = (y == 2) & (x >= 11) & (x <= 12)
    rewards = []
    for avoid in (r2 | left_gap, r1 | right_gap):
        value = np.where(avoid, -100.0, 0.0) - 50.0 * prod.rejecting + 50.0 * prod.accepting
        rewards.append(-1.0 + _enter(prod, value))
    return Setting(name="chapter4", description="chapter-4 world (Fig. 4.2), Eq. 4.30: "
                   "r1 and the right gap against r2 and the left gap", spec=CHAPTER4_TASK,
                   mdp=mdp, product=prod, terminal=prod.accepting | prod.rejecting,
                   keep_accepting=True, rewards=np.stack(rewards),
                   expert_names=("r1, right gap", "r2, left gap"), expert_temperature=0.0,
                   features=_grid_feature_sets(mdp), base="actions", rich="labels",
                   n_per_expert=15,
                   max_length=80, starts=np.array([prod.initial]))


def slippery(mdp: LabelledMDP, slip: float) -> LabelledMDP:
    """The MDP where, with probability ``slip``, a uniformly random action is executed instead
    of the chosen one: ``P'(.|s,a) = (1 - slip) P(.|s,a) + slip * mean_b P(.|s,b)``."""
    from ltlrl.product import LabelledMDP

    if not 0.0 <= float(slip) <= 1.0:
        raise ValueError(f"Expected slip in [0, 1], got {slip!r}")
    S, A = mdp.n_states, mdp.n_actions
    P = mdp.transitions.tocsr()
    mean = sp.kron(sp.identity(S, format="csr"), np.full((A, A), 1.0 / A), format="csr") @ P
    Q = ((1.0 - slip) * P + slip * mean).tocsr()
    return LabelledMDP.from_sparse(Q, mdp.labels, mdp.initial, atoms=mdp.atoms,
                                   state_names=mdp.state_names, action_names=mdp.action_names,
                                   positions=mdp.positions)


def _driving(slip: float) -> Setting:
    from ltlrl.envs import driving
    from ltlrl.ltl import translate
    from ltlrl.product import compose

    task = driving.driving_task(n_lanes=DRIVING_LANES)
    al, cl, dy = task.agent_lane, task.car_lane, task.gap
    labels = [set(task.mdp.labels[s]) | ({"pass_left"} if dy[s] <= 0 and cl[s] > al[s] else
                                           set())
              | ({"pass_right"} if dy[s] <= 0 and cl[s] < al[s] else set())
              for s in range(task.mdp.n_states)]
    mdp = slippery(task.mdp.relabel(labels), slip)
    aut = translate(DRIVING_RULE, semantics="finite")
    prod = compose(mdp, aut)
    S, A = prod.n_states, prod.n_actions
    ms = np.asarray(prod.mdp_state)
    q_left = aut.step(aut.initial, frozenset({"pass_left"}))
    last_left = np.asarray(prod.automaton_state) == q_left
    far = task.situation()[ms] == 0
    collision = np.array(["collision" in lab for lab in prod.labels], dtype=np.float64)
    base = (driving.PROGRESS[None, :] * 1.0 - 1.0 * np.abs(driving.LATERAL)[None, :]
            - 10.0 * _enter(prod, collision))
    rewards = []
    for after_left in (True, False):
        r = np.array(base)
        r[:, 5] += np.where(far & (last_left if after_left else ~last_left), DRIVING_EASE_OFF, 0.0)
        rewards.append(r)
    # base features: (far / near / overtaking) x action indicators
    stage = np.where(task.gap > task.near, 0, np.where(task.gap >= 1, 1, 2))
    n = task.mdp.n_states
    coarse = np.zeros((n, A, 3 * A))
    coarse[np.arange(n)[:, None], np.arange(A)[None, :], stage[:, None] * A + np.arange(A)] = 1.0
    starts = [task.state(task.n_lanes // 2, c, -task.behind)
              for c in (task.n_lanes // 2 - 1, task.n_lanes // 2 + 1)]
    start_states = np.array([prod.index(s, aut.step(aut.initial, mdp.labels[s]))
                             for s in starts])
    return Setting(name="driving", description="grid driving (5 lanes), rule "
                   f"{DRIVING_RULE}: eases off after overtaking on the left / on the right",
                   spec=DRIVING_RULE, mdp=mdp, product=prod, terminal=np.zeros(S, dtype=bool),
                   keep_accepting=False, rewards=np.stack(rewards),
                   expert_names=("eases off after left", "eases off after right"),
                   expert_temperature=0.3,
                   features={"stage-actions": coarse, "thesis": np.array(task.features)},
                   base="stage-actions", rich="thesis", n_per_expert=20, max_length=DRIVING_LENGTH,
                   starts=start_states)


_BUILDERS = {"grid5": _grid5, "chapter4": _chapter4, "driving": _driving}


def build_setting(name: str, *, slip: float = 0.1) -> Setting:
    """The setting ``name`` (one of :data:`SETTINGS`) with slip probability ``slip``."""
    if name not in _BUILDERS:
        raise ValueError(f"Expected a setting among {', '.join(SETTINGS)}, got {name!r}")
    return _BUILDERS[name](float(slip))


# ----------------------------------------------------------------------------- features
def _feature_blocks(product: Any, states: np.ndarray | None) -> np.ndarray:
    q = np.asarray(product.automaton_state)
    return np.unique(q if states is None else q[np.asarray(states, dtype=bool)])


def product_features(phi: np.ndarray, product: ProductMDP, *, states: np.ndarray | None = None
                     ) -> np.ndarray:
    """MDP features replicated per automaton state: ``(S_p, A, d * m)``.

    Column ``k * d + i`` is feature ``i`` of the MDP state in product states whose automaton
    state is the ``k``-th of the automaton states occurring among ``states`` (a ``(S_p,)``
    bool mask; default all product states), and 0 elsewhere. Passing the non-terminal
    states drops the blocks of automaton states where no action is taken (accepting and
    rejecting sinks), which would only add weights that never move. This is what
    ``ltlrl cluster --spec`` builds (over all automaton states)."""
    phi = np.asarray(phi, dtype=np.float64)
    if phi.ndim != 3:
        raise ValueError(f"Expected MDP features of shape (S, A, d), got {phi.shape}")
    q = np.asarray(product.automaton_state)
    blocks = _feature_blocks(product, states)
    base = phi[np.asarray(product.mdp_state)]
    d = base.shape[2]
    out = np.zeros(base.shape[:2] + (d * blocks.size,))
    for k, qq in enumerate(blocks):
        sel = q == qq
        out[sel, :, k * d:(k + 1) * d] = base[sel]
    return out


def describe_product_features(product: ProductMDP, d: int, *, states: np.ndarray | None = None
                              ) -> list[dict[str, Any]]:
    """The column blocks of :func:`product_features`: ``[{"automaton_state": q, "columns":
    [k*d, (k+1)*d), "accepting": ..., "rejecting": ...}, ...]``."""
    aut = product.automaton
    out = []
    for k, qq in enumerate(_feature_blocks(product, states)):
        out.append({"automaton_state": int(qq), "columns": [k * d, (k + 1) * d],
                    "accepting": bool(aut.is_accepting(int(qq))),
                    "rejecting": bool(int(qq) in aut.rejecting_sinks())})
    return out


# ----------------------------------------------------------------------------- data
def _optimal_values(setting: Setting) -> list[Any]:
    """Value iteration of every expert's true reward on the product (``gamma`` GAMMA_TRUE)."""
    from ltlrl.learners import value_iteration

    return [value_iteration(setting.product, r, gamma=GAMMA_TRUE, terminal=setting.model_terminal,
                            tol=1e-8) for r in setting.rewards]


def expert_policies(setting: Setting, optimal: list[Any] | None = None) -> np.ndarray:
    """``(E, S_p, A)`` the demonstrators' noise-free policies: the optimal policies of the true
    rewards (one-hot), or the soft-optimal ones at ``setting.expert_temperature``.
    ``optimal``: value-iteration results of the true rewards, when already computed."""
    from ltlrl.learners import soft_value_iteration

    S, A = setting.product.n_states, setting.product.n_actions
    term = setting.model_terminal
    if setting.expert_temperature > 0:
        pols = [soft_value_iteration(setting.product, r, gamma=GAMMA_TRUE, terminal=term,
                                     tol=1e-8, temperature=setting.expert_temperature).policy
                for r in setting.rewards]
    else:
        pols = [np.eye(A)[res.policy] for res in (optimal or _optimal_values(setting))]
    return np.stack(pols).reshape(-1, S, A)


def generate_demonstrations(setting: Setting, *, noise: float, n_per_expert: int | None = None,
                            seed: Any = None, max_rounds: int = 200,
                            policies: np.ndarray | None = None
                            ) -> tuple[list, np.ndarray, int]:
    """Demonstrations of every expert on the product MDP, in expert order.

    Each demonstrator takes a uniformly random action with probability ``noise`` and its
    expert's action otherwise (``policies`` ``(E, S_p, A)``, default
    :func:`expert_policies`); a demonstration stops on entering a terminal state. With
    ``setting.keep_accepting`` only demonstrations that end in an accepting state are kept.

    Returns ``(demos, experts, discarded)``: product trajectories, ``(n,)`` true experts, and
    how many demonstrations were discarded.
    """
    from ltlrl.envs.experts import sample_trajectories

    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    n = int(setting.n_per_expert if n_per_expert is None else n_per_expert)
    prod = setting.product
    A = prod.n_actions
    base = expert_policies(setting) if policies is None else np.asarray(policies)
    pols = (1.0 - noise) * base + noise / A
    demos, who, discarded = [], [], 0
    for e, pol in enumerate(pols):
        got: list = []
        for _ in range(max_rounds):
            starts = rng.choice(setting.starts, size=n)
            st, ac = sample_trajectories(prod, pol, starts, setting.max_length, seed=rng)
            for s, a in zip(st, ac):
                hit = np.flatnonzero(setting.terminal[s])
                T = setting.max_length if hit.size == 0 else int(hit[0])
                if setting.keep_accepting and not prod.accepting[s[T]]:
                    discarded += 1
                    continue
                got.append(irl.Trajectory(s[:T + 1], a[:T]))
            if len(got) >= n:
                break
        else:
            raise RuntimeError(f"{setting.name}: expert {e} satisfied the task in only "
                               f"{len(got)} of {max_rounds * n} demonstrations")
        demos += got[:n]
        who += [e] * n
    return demos, np.asarray(who, dtype=np.int64), discarded


def _to_mdp(demos: list, product: Any) -> list:
    ms = np.asarray(product.mdp_state)
    return [irl.Trajectory(ms[d.states], d.actions) for d in demos]


# ----------------------------------------------------------------------------- k-means
def kmeans(X: Any, k: int, *, seed: Any = None, n_init: int = 10, max_iter: int = 100
           ) -> np.ndarray:
    """k-means (Lloyd's algorithm, k-means++ starts, the best of ``n_init`` by inertia) on
    ``X`` ``(n, d)``; returns ``(n,)`` labels in ``0..k-1``. numpy only."""
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] < 1:
        raise ValueError(f"Expected data of shape (n, d), got {X.shape}")
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= X.shape[0]:
        raise ValueError(f"Expected 1 <= k <= {X.shape[0]}, got {k!r}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    best, best_inertia = None, np.inf
    for _ in range(int(n_init)):
        centres = [X[rng.integers(X.shape[0])]]
        for _j in range(1, k):
            d2 = np.min([((X - c) ** 2).sum(axis=1) for c in centres], axis=0)
            p = d2 / d2.sum() if d2.sum() > 0 else np.full(X.shape[0], 1.0 / X.shape[0])
            centres.append(X[rng.choice(X.shape[0], p=p)])
        C = np.array(centres)
        labels = np.zeros(X.shape[0], dtype=np.int64)
        for it in range(int(max_iter)):
            d2 = ((X[:, None, :] - C[None]) ** 2).sum(axis=2)
            new = d2.argmin(axis=1)
            if it and np.array_equal(new, labels):
                break
            labels = new
            for j in range(k):
                if np.any(labels == j):
                    C[j] = X[labels == j].mean(axis=0)
        inertia = float(((X - C[labels]) ** 2).sum())
        if inertia < best_inertia:
            best, best_inertia = labels.copy(), inertia
    return np.unique(best, return_inverse=True)[1]


# ----------------------------------------------------------------------------- one data set
def _model(setting: Setting, variant: str) -> tuple[Any, np.ndarray, Any, str]:
    """``(model, features, terminal, horizon)`` of a feature variant ``"model:set"``."""
    where, which = variant.split(":")
    phi = setting.features[setting.base if which == "base" else setting.rich]
    prod = setting.product
    if where == "plain":
        return setting.mdp, phi, None, "demonstrations"
    term = setting.model_terminal
    if where == "product-mdp":
        feats = phi[np.asarray(prod.mdp_state)]
    else:
        feats = product_features(phi, prod, states=~setting.terminal)
    # demonstrations that end in terminal states are complete: no truncation of the policy's
    # visitation (MaxEnt IRL); without terminal states the demonstrations' horizons
    return prod, feats, term, ("demonstrations" if term is None else None)


def _rewards(phi: np.ndarray, thetas: np.ndarray) -> np.ndarray:
    return np.einsum("sad,kd->ksa", phi, np.atleast_2d(thetas))


def _run_method(method: str, setting: Setting, variant: str, demos_p: list, demos_m: list,
                seed: int, options: dict[str, Any] | None = None) -> dict[str, Any]:
    """One method on one model: labels, soft policies, weights, rewards, seconds.

    ``options``: ``{"np": ..., "em": ..., "maxent": ..., "kmeans_steps": ...}`` overriding
    :data:`NP_OPTIONS`, :data:`EM_OPTIONS`, :data:`MAXENT_OPTIONS`, :data:`KMEANS_STEPS`."""
    options = options or {}
    np_opts = {**NP_OPTIONS, **options.get("np", {})}
    em_opts = {**EM_OPTIONS, **options.get("em", {})}
    me_opts = {**MAXENT_OPTIONS, **options.get("maxent", {})}
    km_steps = int(options.get("kmeans_steps", KMEANS_STEPS))
    model, phi, term, horizon = _model(setting, variant)
    demos = demos_m if variant.startswith("plain") else demos_p
    K = setting.n_experts
    t0 = time.perf_counter()
    if method == "np":
        res = irl.nonparametric_bcirl(model, phi, demos, gamma=GAMMA, terminal=term, seed=seed,
                                      progress=False, **np_opts)
        out = {"labels": res.labels, "policies": res.policies, "weights": res.weights,
               "rewards": _rewards(phi, res.thetas), "converged": bool(res.converged)}
    elif method == "em":
        res = irl.bcirl(model, phi, demos, gamma=GAMMA, n_clusters=K, terminal=term, seed=seed,
                        progress=False, **em_opts)
        out = {"labels": res.labels, "policies": res.policies, "weights": res.weights,
               "rewards": _rewards(phi, res.thetas), "converged": bool(res.converged)}
    elif method == "single":
        res = irl.bcirl(model, phi, demos, gamma=GAMMA, n_clusters=1, terminal=term, seed=seed,
                        progress=False, **em_opts)
        out = {"labels": res.labels, "policies": res.policies, "weights": res.weights,
               "rewards": _rewards(phi, res.thetas), "converged": bool(res.converged)}
    elif method == "maxent":
        res = irl.maxent_irl(model, phi, demos, gamma=GAMMA, terminal=term, horizon=horizon,
                             seed=seed, progress=False, **me_opts)
        out = {"labels": np.zeros(len(demos), dtype=np.int64), "policies": res.policy[None],
               "weights": np.ones(1), "rewards": _rewards(phi, res.theta),
               "converged": bool(res.converged)}
    elif method == "kmeans":
        from ltlrl.irl.maxent import IRLProblem

        X = np.stack([phi[d.states[:-1], d.actions].mean(axis=0) if len(d) else
                      np.zeros(phi.shape[2]) for d in demos])
        labels = kmeans(X, K, seed=seed)
        # one reward per k-means cluster, fitted as the clusterings fit theirs (the same
        # line-searched M-step, to convergence or KMEANS_STEPS steps)
        prob = IRLProblem(model, phi, demos, gamma=GAMMA, terminal=term,
                          vi_tol=em_opts["vi_tol"])
        thetas, pols = [], []
        for j in range(int(labels.max()) + 1):
            th = np.zeros(prob.dim)
            th, pol = prob.m_step(th, prob.policy(th), (labels == j).astype(np.float64),
                                  n_steps=km_steps, step_size=0.5,
                                  direction=em_opts["m_step"])[:2]
            thetas.append(th)
            pols.append(pol)
        out = {"labels": labels, "policies": np.stack(pols),
               "weights": np.bincount(labels) / labels.size,
               "rewards": _rewards(phi, np.stack(thetas)), "converged": True}
    else:
        raise ValueError(f"Expected a method among {', '.join(METHODS)}, got {method!r}")
    out["seconds"] = time.perf_counter() - t0
    out["n_features"] = int(phi.shape[2])
    return out


def _metrics(setting: Setting, variant: str, fit: dict, experts: np.ndarray,
             demos_p: list, held_out_p: list, v_star: dict, v_uniform: dict) -> dict:
    """ARI, NMI, EVD, held-out log-likelihood of a fitted method."""
    prod = setting.product
    model, _phi, term, _h = _model(setting, variant)
    plain = variant.startswith("plain")
    labels = np.asarray(fit["labels"])
    greedy = irl.optimal_policies(model, fit["rewards"], gamma=GAMMA, terminal=term, tol=1e-6)
    if plain:
        greedy = greedy[:, np.asarray(prod.mdp_state)]      # lift to the product
    starts = np.array([d.states[0] for d in demos_p])
    vs = np.stack([v_star[e] for e in range(setting.n_experts)])
    evd = irl.expected_value_difference(prod, setting.rewards, experts, greedy, labels, starts,
                                        gamma=GAMMA_TRUE, terminal=setting.model_terminal,
                                        optimal_values=vs)
    soft = np.asarray(fit["policies"])
    if plain:
        soft = soft[:, np.asarray(prod.mdp_state)]
    evd_soft = irl.expected_value_difference(prod, setting.rewards, experts, soft, labels,
                                             starts, gamma=GAMMA_TRUE,
                                             terminal=setting.model_terminal,
                                             optimal_values=vs)
    gap = np.array([v_star[e][s] - v_uniform[e][s] for e, s in zip(experts, starts)])
    held = _to_mdp(held_out_p, prod) if plain else held_out_p
    ll = irl.mixture_log_likelihood(model, fit["policies"], fit["weights"], held)
    steps = sum(len(d) for d in held)
    sizes = np.bincount(labels)
    return {"n_clusters": int(np.count_nonzero(sizes)),
            "sizes": sorted((int(x) for x in sizes if x), reverse=True),
            "ari": float(irl.adjusted_rand_index(experts, labels)),
            "nmi": float(irl.normalized_mutual_information(experts, labels)),
            "evd": float(evd.mean()), "evd_max": float(evd.max()),
            "evd_relative": float(np.mean(evd / np.maximum(gap, 1e-12))),
            "evd_soft": float(evd_soft.mean()),
            "evd_soft_relative": float(np.mean(evd_soft / np.maximum(gap, 1e-12))),
            "held_out_ll_per_step": float(ll.sum() / max(steps, 1)),
            "seconds": float(fit["seconds"]), "n_features": fit["n_features"],
            "converged": fit["converged"]}


def data_set_job(config: dict) -> dict:
    """One data set of one setting, all methods (a sweep job; pure in ``config``).

    ``config``: ``setting`` (one of :data:`SETTINGS`), ``seed``; optional ``methods`` (default
    :data:`METHODS`), ``models`` (``["plain", "product"]``), ``features`` (feature variants of
    :data:`FEATURE_VARIANTS` for ``np`` alone, default none), ``n_per_expert``,
    ``max_length`` (default the setting's), ``noise``,
    ``slip`` (default drawn from the seed), ``options`` (overrides of the methods' options,
    see :func:`_run_method`).

    Returns the data set's noise, slip, sizes and, per ``"method, model"`` (and per
    ``"np, variant"`` of the feature study), the metrics of :func:`_metrics`.
    """
    seed = int(config["seed"])
    draw = np.random.default_rng([seed, 16])
    noise = float(config.get("noise", draw.uniform(*NOISE_RANGE)))
    slip = float(config.get("slip", draw.uniform(*SLIP_RANGE)))
    setting = build_setting(str(config["setting"]), slip=slip)
    if config.get("max_length") is not None:
        from dataclasses import replace

        setting = replace(setting, max_length=int(config["max_length"]))
    n_per = config.get("n_per_expert")
    optimal = _optimal_values(setting)
    pols = expert_policies(setting, optimal)
    rng = np.random.default_rng([seed, 0])
    demos_p, experts, discarded = generate_demonstrations(setting, noise=noise, seed=rng,
                                                          n_per_expert=n_per, policies=pols)
    held_out_p, _e, _d = generate_demonstrations(setting, noise=noise, n_per_expert=n_per,
                                                 seed=np.random.default_rng([seed, 1]),
                                                 policies=pols)
    demos_m = _to_mdp(demos_p, setting.product)
    # lifting the recorded MDP trajectories gives the product trajectories back
    lifted = irl.lift(demos_m[:1], setting.product)
    if not np.array_equal(lifted[0].states, demos_p[0].states):
        raise RuntimeError(f"{setting.name}: irl.lift does not reproduce the product run")
    from ltlrl.learners import policy_evaluation

    prod, term = setting.product, setting.model_terminal
    uniform = np.full((prod.n_states, prod.n_actions), 1.0 / prod.n_actions)
    v_star = {e: res.v for e, res in enumerate(optimal)}
    v_uniform = {e: policy_evaluation(prod, uniform, r, gamma=GAMMA_TRUE, terminal=term).v
                 for e, r in enumerate(setting.rewards)}
    options = dict(config.get("options") or {})
    results: dict[str, dict] = {}
    for method in config.get("methods", METHODS):
        for where in config.get("models", ("plain", "product")):
            variant = f"{where}:base"
            fit = _run_method(method, setting, variant, demos_p, demos_m, seed, options)
            results[f"{method}, {where}"] = _metrics(setting, variant, fit, experts, demos_p,
                                                     held_out_p, v_star, v_uniform)
    for variant in config.get("features", ()):
        if variant not in FEATURE_VARIANTS:
            raise ValueError(f"Expected feature variants among {', '.join(FEATURE_VARIANTS)}, "
                             f"got {variant!r}")
        same = f"np, {variant.split(':')[0]}"
        if variant in ("plain:base", "product:base") and same in results:
            results[f"np, {variant}"] = results[same]
            continue
        fit = _run_method("np", setting, variant, demos_p, demos_m, seed, options)
        results[f"np, {variant}"] = _metrics(setting, variant, fit, experts, demos_p,
                                             held_out_p, v_star, v_uniform)
    return {"setting": setting.name, "seed": seed, "noise": noise, "slip": slip,
            "n_demonstrations": len(demos_p), "discarded": int(discarded),
            "mean_length": float(np.mean([len(d) for d in demos_p])),
            "product_states": int(prod.n_states), "mdp_states": int(setting.mdp.n_states),
            "results": results}


# ----------------------------------------------------------------------------- the study
#: The tiny budget of :func:`task_clustering_study` with ``small=True`` (smoke tests).
SMALL_OPTIONS: dict[str, Any] = {
    "np": {"max_iter": 2, "min_iter": 1, "patience": 1, "final_m_steps": 1,
           "proposal": "prior", "m_step": "likelihood", "vi_tol": 1e-2},
    "em": {"max_iter": 2, "m_steps": 1, "vi_tol": 1e-2},
    "maxent": {"max_iter": 3, "vi_tol": 1e-2}, "kmeans_steps": 2}

_SUMMARY_KEYS = ("ari", "nmi", "evd", "evd_relative", "evd_soft", "evd_soft_relative",
                 "held_out_ll_per_step", "seconds")


def _summarise(rows: list[dict]) -> dict:
    """Per-key statistics over the data sets of one setting and method."""
    out: dict[str, Any] = {"runs": len(rows)}
    for k in _SUMMARY_KEYS:
        x = np.array([r[k] for r in rows], dtype=np.float64)
        out[f"{k}_mean"] = float(x.mean())
        out[f"{k}_min"] = float(x.min())
        out[f"{k}_max"] = float(x.max())
    ari = np.array([r["ari"] for r in rows])
    out["ari_at_least_0.9"] = int(np.sum(ari >= 0.9 - 1e-9))
    out["n_features"] = int(rows[0]["n_features"])
    nc = np.array([r["n_clusters"] for r in rows])
    out["n_clusters_histogram"] = {str(k): int(np.sum(nc == k)) for k in np.unique(nc)}
    return out


def _goal(summary: dict) -> dict:
    """The study's goal for one setting: plain NP-BCIRL below 0.5 ARI on every data set, and
    then task-constrained NP-BCIRL at ARI >= 0.9 on at least 90% of them."""
    plain, prod = summary["np, plain"], summary["np, product"]
    plain_fails = plain["ari_max"] < 0.5
    share = prod["ari_at_least_0.9"] / max(prod["runs"], 1)
    return {"plain_ari_max": plain["ari_max"], "plain_ari_mean": plain["ari_mean"],
            "plain_below_0.5_everywhere": bool(plain_fails),
            "product_share_ari_at_least_0.9": float(share),
            "product_ari_min": prod["ari_min"],
            "met": bool(plain_fails and share >= 0.9)}


_LABELS = {"np": "NP-BCIRL", "em": "EM (K true)", "single": "one reward (ML)",
           "maxent": "MaxEnt IRL", "kmeans": "k-means + IRL"}


def _plot_metric(runs: dict[str, list[dict]], key: str, path: Path, *, ylabel: str,
                 title: str, ylim: tuple[float, float] | None = None,
                 methods: tuple[str, ...] = METHODS, clip: float | None = None) -> Path:
    """One panel per setting: ``key`` per data set for every method, plain and product
    (values above ``clip`` are drawn at the top edge, with their maximum written there)."""
    plt = pyplot()
    names = list(runs)
    fig, axes = plt.subplots(1, len(names), figsize=(4.6 * len(names), 3.6), squeeze=False)
    colours = {"plain": "#9e9e9e", "product": "#1e63c8"}
    for ax, name in zip(axes[0], names):
        rows = runs[name]
        for i, m in enumerate(methods):
            for off, where in ((-0.18, "plain"), (0.18, "product")):
                k = f"{m}, {where}"
                vals = np.array([r["results"][k][key] for r in rows if k in r["results"]])
                if not vals.size:
                    continue
                jitter = np.linspace(-0.07, 0.07, vals.size) if vals.size > 1 else np.zeros(1)
                mean = float(vals.mean())
                if clip is not None and vals.max() > clip:
                    ax.annotate(f"max {vals.max():.3g}\nmean {mean:.3g}", (i + off, clip),
                                xytext=(0, -22), textcoords="offset points", ha="center",
                                fontsize=6)
                    vals, mean = np.minimum(vals, clip), min(mean, clip)
                ax.plot(i + off + jitter, vals, ".", color=colours[where], alpha=0.6, ms=5,
                        label=where if i == 0 else None)
                ax.plot([i + off - 0.12, i + off + 0.12], [mean] * 2, "-",
                        color="black", lw=1.5)
        ax.set_xticks(range(len(methods)), [_LABELS[m] for m in methods], rotation=25,
                      ha="right", fontsize=8)
        ax.set_title(name)
        if ylim is not None:
            ax.set_ylim(*ylim)
        ax.grid(axis="y", alpha=0.3)
    axes[0, 0].set_ylabel(ylabel)
    axes[0, 0].legend(fontsize=8, loc="best")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_noise(runs: dict[str, list[dict]], path: Path) -> Path:
    """NP-BCIRL's ARI against the data set's noise and slip, plain and product."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9.5, 3.4), sharey=True)
    markers = {"grid5": "o", "chapter4": "s", "driving": "^"}
    for name, rows in runs.items():
        for where, colour in (("plain", "#9e9e9e"), ("product", "#1e63c8")):
            ari = [r["results"][f"np, {where}"]["ari"] for r in rows]
            for ax, knob in zip(axes, ("noise", "slip")):
                ax.plot([r[knob] for r in rows], ari, markers.get(name, "o"), color=colour,
                        alpha=0.65, ms=5, label=f"{name}, {where}")
    axes[0].set_xlabel("noise (random-action probability)")
    axes[1].set_xlabel("slip")
    axes[0].set_ylabel("ARI, non-parametric BCIRL")
    axes[0].set_ylim(-0.1, 1.08)
    axes[1].legend(fontsize=7, ncol=2, loc="center right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_features(runs: dict[str, list[dict]], path: Path,
                   rich_names: dict[str, str]) -> Path | None:
    plt = pyplot()
    names = [n for n, rows in runs.items()
             if any(f"np, {v}" in r["results"] for r in rows for v in FEATURE_VARIANTS)]
    if not names:
        return None
    fig, axes = plt.subplots(1, len(names), figsize=(4.6 * len(names), 3.6), squeeze=False)
    for ax, name in zip(axes[0], names):
        rows = [r for r in runs[name] if any(f"np, {v}" in r["results"]
                                             for v in FEATURE_VARIANTS[1:])]
        labels = []
        for i, v in enumerate(FEATURE_VARIANTS):
            vals = np.array([r["results"][f"np, {v}"]["ari"] for r in rows
                             if f"np, {v}" in r["results"]])
            where, which = v.split(":")
            labels.append(f"{where}\n{rich_names[name] if which == 'rich' else 'base'}")
            if vals.size:
                ax.bar(i, vals.mean(), color="#1e63c8" if where == "product" else "#9e9e9e",
                       alpha=0.8)
                ax.plot(i + np.linspace(-0.2, 0.2, vals.size), vals, "k.", ms=4)
        ax.set_xticks(range(len(FEATURE_VARIANTS)), labels, fontsize=7)
        ax.set_ylim(-0.1, 1.08)
        ax.set_title(f"{name} ({len(rows)} data sets)")
    axes[0, 0].set_ylabel("ARI, non-parametric BCIRL")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_demonstrations(settings: tuple[str, ...], path: Path, *, seed: int) -> Path:
    """What the experts do: each grid expert's visits (one data set at noise and slip 0.1),
    and the driving styles' braking when the next car is far, overall and per automaton
    state."""
    from ltlrl.envs import CHAPTER4_MAP, GridWorld, driving, plot_gridworld

    plt = pyplot()
    panels = [n for n in settings if n in ("grid5", "chapter4")]
    n_axes = 2 * len(panels) + ("driving" in settings)
    fig, axes = plt.subplots(1, n_axes, figsize=(3.6 * n_axes, 3.3), squeeze=False)
    k = 0
    maps = {"grid5": GRID5_MAP, "chapter4": CHAPTER4_MAP}
    for name in panels:
        st = build_setting(name, slip=0.1)
        demos, experts, _ = generate_demonstrations(st, noise=0.1, seed=seed)
        grid = GridWorld.from_ascii(maps[name], slip=0.1)
        ms = np.asarray(st.product.mdp_state)
        for e, ename in enumerate(st.expert_names):
            visits = np.zeros(grid.n_states)
            for d, who in zip(demos, experts):
                if who == e:
                    np.add.at(visits, ms[d.states], 1.0)
            visits /= max(1, int(np.sum(experts == e)))
            visits[visits == 0] = np.nan
            plot_gridworld(grid, values=visits, ax=axes[0, k], value_label="visits",
                           cmap="Blues", title=f"{name}: {ename}")
            k += 1
    if "driving" in settings:
        st = build_setting("driving", slip=0.1)
        demos, experts, _ = generate_demonstrations(st, noise=0.1, n_per_expert=100, seed=seed)
        task = driving.driving_task(n_lanes=DRIVING_LANES)
        prod = st.product
        far_state = task.situation()[np.asarray(prod.mdp_state)] == 0
        q = np.asarray(prod.automaton_state)
        q_left = prod.automaton.step(prod.automaton.initial, frozenset({"pass_left"}))
        ax = axes[0, k]
        for e, ename in enumerate(st.expert_names):
            s_ = np.concatenate([d.states[:-1] for d, w in zip(demos, experts) if w == e])
            a_ = np.concatenate([d.actions for d, w in zip(demos, experts) if w == e])
            far = far_state[s_]
            rates = [np.mean(a_[far] == 5), np.mean(a_[far & (q[s_] == q_left)] == 5),
                     np.mean(a_[far & (q[s_] != q_left)] == 5)]
            ax.bar(np.arange(3) + (e - 0.5) * 0.38, rates, 0.38, label=ename)
        ax.set_xticks(range(3), ["overall\n(the MDP)", "last overtake\non the left",
                                 "last overtake\non the right"], fontsize=8)
        ax.set_ylabel("P(brake | next car far)")
        ax.set_title("driving: the two styles")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_study(runs: dict[str, list[dict]], out: str | Path, *, seed: int = 0) -> list[str]:
    """Write the study's figures into ``out`` from its per-data-set results (``runs`` as in
    ``task_clustering.json``; ``seed`` of the data set drawn for the demonstrations figure).
    Returns the file names."""
    from ltlrl.experiments.files import atomic_path

    out = Path(out)
    figures: list[str] = []
    done = {n: rows for n, rows in runs.items() if rows}
    if done:
        specs = [("ari", "task_clustering_ari.png", "adjusted Rand index vs. true experts",
                  "Clustering: plain MDP (grey) against the task's product (blue)", (-0.1, 1.08)),
                 ("evd_relative", "task_clustering_evd.png",
                  "EVD / (V* - V_uniform)",
                  "Expected value difference (Choi and Kim 2012), greedy policy of each "
                  "cluster's reward", None),
                 ("held_out_ll_per_step", "task_clustering_heldout.png",
                  "held-out log-likelihood per step",
                  "New demonstrations of the same experts under the learned mixture", None)]
        for key, fname, ylabel, title, ylim in specs:
            with atomic_path(out / fname) as tmp:
                _plot_metric(done, key, Path(tmp), ylabel=ylabel, title=title, ylim=ylim,
                             clip=2.0 if key == "evd_relative" else None)
            figures.append(fname)
        with atomic_path(out / "task_clustering_noise.png") as tmp:
            _plot_noise(done, Path(tmp))
        figures.append("task_clustering_noise.png")
        with atomic_path(out / "task_clustering_demonstrations.png") as tmp:
            _plot_demonstrations(tuple(done), Path(tmp), seed=seed)
        figures.append("task_clustering_demonstrations.png")
        if any(f"np, {v}" in r["results"] for rows in done.values() for r in rows
               for v in FEATURE_VARIANTS[3:]):
            rich = {n: _BUILDERS[n](0.1).rich for n in done}
            with atomic_path(out / "task_clustering_features.png") as tmp:
                _plot_features(done, Path(tmp), rich)
            figures.append("task_clustering_features.png")
    return figures


def task_clustering_study(out: str | Path, *, runs: int = 20, seed: int = 0,
                          settings: tuple[str, ...] = SETTINGS, executor: Any = None,
                          progress: bool = True, feature_runs: int = 5,
                          small: bool = False) -> dict:
    """Run the study and write ``out/task_clustering.json`` and the figures.

    Args:
        out: output folder (checked before any work, created).
        runs: fresh data sets per setting (the published study: 20).
        seed: root seed; data set ``k`` of every setting uses ``job_seeds(seed, runs)[k]``
            (the settings were chosen on ``seed=1000``; the report uses 0).
        settings: any of :data:`SETTINGS`.
        executor: where the data sets run (:func:`ltlrl.experiments.sweep.resolve_executor`;
            default a local process pool).
        progress: a progress bar over the data sets.
        feature_runs: how many of each setting's data sets also run the feature study
            (non-parametric BCIRL with every variant of :data:`FEATURE_VARIANTS`).
        small: smoke-test size: 2 demonstrations per expert (of 15 steps when driving) and
            the tiny budgets of
            :data:`SMALL_OPTIONS` (every code path, a few seconds; numbers meaningless).

    Returns:
        The dictionary written to ``task_clustering.json``: ``setup``, ``summary`` (per
        setting, per ``"method, model"``), ``goal`` (per setting, see :func:`_goal`),
        ``runs`` (every data set's numbers), ``figures``, ``seconds``.
    """
    from ltlrl.experiments.files import check_output_folder, jsonable, write_text_atomic
    from ltlrl.experiments.sweep import group_results, job_seeds, sweep

    for name, v, lo in (("runs", runs, 1), ("feature_runs", feature_runs, 0)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"Expected an integer {name} >= {lo}, got {v!r}")
    unknown = [s for s in settings if s not in SETTINGS]
    if unknown or not settings:
        raise ValueError(f"Expected settings among {', '.join(SETTINGS)}, got "
                         f"{list(settings)}")
    out = check_output_folder(out)
    t0 = time.perf_counter()
    extra: dict[str, Any] = {"options": SMALL_OPTIONS, "n_per_expert": 2} if small else {}
    configs = []
    for name in settings:
        for k, s in enumerate(job_seeds(seed, int(runs))):
            configs.append({"setting": name, "seed": int(s),
                            "features": list(FEATURE_VARIANTS) if k < feature_runs else [],
                            **extra, **({"max_length": 15}
                                        if small and name == "driving" else {})})
    results = sweep(data_set_job, configs, executor=executor, progress=progress,
                    desc="task clustering")
    by, failed = group_results(configs, results, lambda c: c["setting"], groups=settings,
                               describe=lambda c: {k: v for k, v in c.items() if k != "options"})
    summary: dict[str, dict] = {}
    goal: dict[str, dict] = {}
    for name, rows in by.items():
        if not rows:
            continue
        keys = sorted({k for r in rows for k in r["results"]})
        summary[name] = {k: _summarise([r["results"][k] for r in rows if k in r["results"]])
                         for k in keys}
        if "np, plain" in summary[name] and "np, product" in summary[name]:
            goal[name] = _goal(summary[name])
    out.mkdir(parents=True, exist_ok=True)
    figures = plot_study(by, out, seed=int(seed))
    built = {n: build_setting(n) for n in settings}
    setup = {
        "settings": {n: {"description": b.description, "spec": b.spec,
                         "experts": list(b.expert_names), "base_features": b.base,
                         "rich_features": b.rich,
                         "n_per_expert": 2 if small else b.n_per_expert,
                         "max_length": 15 if small and n == "driving" else b.max_length, "mdp_states": int(b.mdp.n_states),
                         "product_states": int(b.product.n_states),
                         "product_feature_blocks": describe_product_features(
                             b.product, b.features[b.base].shape[2], states=~b.terminal)}
                     for n, b in built.items()},
        "gamma_irl": GAMMA, "gamma_true": GAMMA_TRUE, "noise_range": list(NOISE_RANGE),
        "slip_range": list(SLIP_RANGE), "runs": int(runs), "feature_runs": int(feature_runs),
        "seed": int(seed), "np_options": NP_OPTIONS, "em_options": EM_OPTIONS,
        "maxent_options": MAXENT_OPTIONS, "kmeans_steps": KMEANS_STEPS, "small": bool(small),
        "tuning_seed": 1000}
    result = {"setup": setup, "summary": summary, "goal": goal, "runs": by,
              "failed_jobs": failed, "figures": figures,
              "seconds": time.perf_counter() - t0}
    result = jsonable(result)
    write_text_atomic(out / "task_clustering.json", json.dumps(result, indent=1))
    return result


def reproduce_task_clustering(out: str | Path = "results/clustering", **kwargs: Any) -> dict:
    """``ltlrl reproduce clustering``: :func:`task_clustering_study` (same arguments)."""
    return task_clustering_study(out, **kwargs)


def summary_lines(result: dict) -> list[str]:
    """A few human-readable lines about a :func:`task_clustering_study` result."""
    lines = []
    for name, g in result.get("goal", {}).items():
        s = result["summary"][name]
        lines.append(
            f"{name}: NP-BCIRL on the product ARI >= 0.9 in "
            f"{s['np, product']['ari_at_least_0.9']}/{s['np, product']['runs']} data sets "
            f"(mean {s['np, product']['ari_mean']:.2f}, min {s['np, product']['ari_min']:.2f}); "
            f"on the plain MDP mean {s['np, plain']['ari_mean']:.2f}, max "
            f"{s['np, plain']['ari_max']:.2f}; relative EVD "
            f"{s['np, product']['evd_relative_mean']:.3f} vs "
            f"{s['np, plain']['evd_relative_mean']:.3f}; goal "
            f"{'met' if g['met'] else 'not met'}")
    lines.append(f"{result.get('seconds', 0.0):.0f} s in all")
    return lines


def markdown_tables(result: dict) -> str:
    """The per-setting tables of ``docs/task_clustering.md`` from a study result: every
    method on both models (ARI, NMI, EVD, held-out log-likelihood, clusters, time)."""
    lines = []
    for name, s in result.get("summary", {}).items():
        lines += [f"### {name}", "",
                  "| method | model | ARI mean (min) | ARI >= 0.9 | NMI | EVD (max) | "
                  "EVD / gap: greedy, soft | held-out LL/step | clusters | s |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for m in METHODS:
            for where in ("plain", "product"):
                v = s.get(f"{m}, {where}")
                if v is None:
                    continue
                hist = ", ".join(f"{k}: {c}" for k, c in v["n_clusters_histogram"].items())
                lines.append(
                    f"| {_LABELS[m]} | {where} | {v['ari_mean']:.2f} ({v['ari_min']:.2f}) | "
                    f"{v['ari_at_least_0.9']}/{v['runs']} | {v['nmi_mean']:.2f} | "
                    f"{v['evd_mean']:.2f} ({v['evd_max']:.2f}) | "
                    f"{v['evd_relative_mean']:.3f}, {v['evd_soft_relative_mean']:.3f} | "
                    f"{v['held_out_ll_per_step_mean']:.3f} | {hist} | "
                    f"{v['seconds_mean']:.1f} |")
        rows = [(v, s[f"np, {v}"]) for v in FEATURE_VARIANTS if f"np, {v}" in s]
        if rows:
            lines += ["", f"Feature study, non-parametric BCIRL ({rows[0][1]['runs']} data "
                          f"sets):", "",
                      "| model : features | weights | ARI mean (min) | ARI >= 0.9 | "
                      "EVD / gap: greedy, soft | held-out LL/step | clusters | s |",
                      "|---|---|---|---|---|---|---|---|"]
            for variant, v in rows:
                hist = ", ".join(f"{k}: {c}" for k, c in v["n_clusters_histogram"].items())
                lines.append(
                    f"| {variant} | {v.get('n_features', '')} | {v['ari_mean']:.2f} "
                    f"({v['ari_min']:.2f}) | {v['ari_at_least_0.9']}/{v['runs']} | "
                    f"{v['evd_relative_mean']:.3f}, {v['evd_soft_relative_mean']:.3f} | "
                    f"{v['held_out_ll_per_step_mean']:.3f} | {hist} | "
                    f"{v['seconds_mean']:.1f} |")
        lines.append("")
    return "\n".join(lines)
