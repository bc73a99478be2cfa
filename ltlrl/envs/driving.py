"""The grid-world driving task of thesis Sec. 3.7 ("Grid-World Driving Task", Fig. 3.2).

A road of ``n_lanes = 5`` lanes; the other cars drive at a constant speed of one cell per
step, the agent is faster (two cells per step, one when it brakes). The agent chooses among
six actions (the thesis's list, in this order)::

    0 right, 1 left, 2 hard-right, 3 hard-left, 4 forward, 5 brake

``right``/``left`` change one lane, ``hard-*`` two lanes (clipped at the road edges), all of
them while driving at full speed; ``forward`` keeps the lane at full speed, ``brake`` drops
to the traffic's speed. Lane 0 is the leftmost lane, lane ``n_lanes - 1`` the rightmost.

Finite state abstraction (the MDP IRL runs on)
----------------------------------------------
In the frame of the traffic (every car moves one cell per step) the cars stand still and
the agent advances one cell per step (zero when braking). The state is the agent's lane, the
lane of the *next car* and the longitudinal gap ``dy`` to it, in cells::

    s = (agent_lane, car_lane, dy),   dy in [-behind, horizon]  (defaults -2 .. 9)

``dy > 0``: the car is ahead, ``dy = 0``: alongside, ``dy < 0``: the agent is in front of it
(overtaking). When the gap falls below ``-behind`` the car is left behind and the next one
becomes the reference: its lane is uniform over the lanes and its gap is drawn from
``new_gaps`` (default uniform over ``4 .. horizon``). With 5 lanes, behind 2, horizon 9 the
MDP has 5 * 5 * 12 = 300 states and 6 actions; the only randomness is the traffic.

The abstraction is *exact* for the traffic that :func:`simulate` generates: cars on a line
at spacings ``gap + behind + 1`` with ``gap ~ new_gaps``, lanes uniform, so that the next
car's gap at the moment the agent leaves the previous one behind has exactly the model's
distribution. The simulator keeps absolute positions (for the pictures of Fig. 3.2) and
rolls out any policy of the abstract MDP on fresh traffic.

Labels (atoms): ``far`` (``dy > near``), ``near`` (``1 <= dy <= near``, default near = 4),
``overtaking`` (``dy <= 0``), ``collision`` (same lane, ``dy = 0``), ``ahead`` (in the next
car's lane just in front of it, ``-behind <= dy <= -1``: the aggressive driver's cut-in).

Features (Sec. 3.7: "a state action indicator feature for all actions when the agent is far
away from the next car, in the vicinity and while overtaking the next car. Also, we use the
feature x, which encodes the tendency of the agent to go towards the right"): indicators of
``(situation, action)`` for seven situations -- far; near with the car to the left / in the
same lane / to the right; overtaking with the car to the left / same lane / right -- (the
side is what tells cutting in from keeping away), 7 x 6 = 42 features, plus ``x`` = the
agent's lane scaled to [0, 1]: ``(S, A, 43)``.

Experts (hand-coded, stochastic; the thesis: "we hard code a probability over the possible
actions depending on the relative pose of the agent and other cars"):

- aggressive: far from the next car it drives forward with 70% probability (the thesis's
  figure), near it passes close by, and once in front it cuts into the car's lane;
- evasive: keeps as far as possible from the cars (moves to the lanes away from the next
  car and passes it with a wide lateral distance), never cuts in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ltlrl.product import LabelledMDP

__all__ = [
    "ACTIONS",
    "LATERAL",
    "PROGRESS",
    "SITUATIONS",
    "DrivingTask",
    "DrivingRollout",
    "driving_task",
    "aggressive_policy",
    "evasive_policy",
    "simulate",
    "generate_driving_demonstrations",
    "behaviour_statistics",
    "plot_rollout",
]

#: Action names in index order (thesis: right, left, hard-right, hard-left, forward, brake).
ACTIONS = ("right", "left", "hard_right", "hard_left", "forward", "brake")
#: Lane change of each action (+ is to the right).
LATERAL = np.array([1, -1, 2, -2, 0, 0])
#: Cells gained on the traffic by each action (the agent drives 2 cells/step, 1 braking).
PROGRESS = np.array([1, 1, 1, 1, 1, 0])
#: The seven situations of the feature indicators.
SITUATIONS = ("far", "near_left", "near_same", "near_right",
              "overtaking_left", "overtaking_same", "overtaking_right")

_RIGHT, _LEFT, _HRIGHT, _HLEFT, _FWD, _BRAKE = range(6)


def _as_generator(seed: int | np.random.Generator | None) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


@dataclass(frozen=True, eq=False, repr=False)
class DrivingTask:
    """The driving task's abstract MDP with its geometry (built by :func:`driving_task`).

    ## Description
    The grid-world driving task of thesis Sec. 3.7 (Fig. 3.2): an agent overtakes a stream
    of slower cars on a road of ``n_lanes`` lanes, in the traffic's frame (module docstring,
    "Finite state abstraction"). Two hand-coded drivers (:func:`aggressive_policy`,
    :func:`evasive_policy`) demonstrate it; behaviour-clustering IRL separates them.

    ## Action Space
    ``Discrete(6)`` (:data:`ACTIONS`): ``0`` right, ``1`` left, ``2`` hard-right, ``3``
    hard-left (one or two lanes, clipped at the edges, full speed), ``4`` forward, ``5``
    brake (the traffic's speed).

    ## Observation Space
    The state index of ``(agent_lane, car_lane, gap)`` (:meth:`state`),
    ``n_lanes**2 * (horizon + behind + 1)`` states (300 by default); ``gap`` in
    ``[-behind, horizon]`` cells to the next car. Labels ``far``, ``near``, ``overtaking``,
    ``collision``, ``ahead``; features ``(S, 6, 43)`` (module docstring, "Features").

    ## Rewards
    None: the rewards are what IRL learns (``theta^T phi`` over :attr:`features`).

    ## Starting State
    The middle lane, a car in the middle lane ``horizon`` cells ahead
    (``mdp.initial``).

    ## Episode End
    No terminal states; :func:`simulate` and the demonstrations run a fixed number of steps
    (30 in the thesis).

    ## Arguments
    Of :func:`driving_task`: ``n_lanes`` (5), ``behind`` (2: cells behind the car before the
    next one is the reference), ``horizon`` (9: the largest gap), ``near`` (4: the ``near``
    situation's gap), ``new_gaps`` / ``new_gap_probs`` (where a new car appears: uniform on
    ``near .. horizon``).

    Attributes:
        mdp: the :class:`~ltlrl.product.LabelledMDP` (``S = n_lanes**2 * n_gaps``, 6 actions).
        features: ``(S, 6, 43)`` float array (see the module docstring).
        agent_lane, car_lane, gap: int arrays ``(S,)`` decoding each state.
        n_lanes, behind, horizon, near: the geometry.
        new_gaps: int array of the gaps a new car can appear at, ``new_gap_probs`` their
            probabilities.
    """

    mdp: LabelledMDP
    features: np.ndarray
    agent_lane: np.ndarray
    car_lane: np.ndarray
    gap: np.ndarray
    n_lanes: int
    behind: int
    horizon: int
    near: int
    new_gaps: np.ndarray
    new_gap_probs: np.ndarray

    def __repr__(self) -> str:
        return (f"DrivingTask(n_lanes={self.n_lanes}, behind={self.behind}, "
                f"horizon={self.horizon}, near={self.near}, n_states={self.mdp.n_states}, "
                f"n_features={self.features.shape[-1]})")

    @property
    def n_gaps(self) -> int:
        return self.horizon + self.behind + 1

    def state(self, agent_lane: int, car_lane: int, gap: int) -> int:
        """Index of the state ``(agent_lane, car_lane, gap)``; ValueError when out of range."""
        L = self.n_lanes
        if not (0 <= agent_lane < L and 0 <= car_lane < L):
            raise ValueError(f"Expected lanes in [0, {L}), got agent lane {agent_lane} and car "
                             f"lane {car_lane}")
        if not -self.behind <= gap <= self.horizon:
            raise ValueError(f"Expected a gap in [{-self.behind}, {self.horizon}], got {gap}")
        return (agent_lane * L + car_lane) * self.n_gaps + (gap + self.behind)

    def situation(self) -> np.ndarray:
        """Index into :data:`SITUATIONS` of every state, int array ``(S,)``."""
        dx = self.car_lane - self.agent_lane
        side = np.where(dx < 0, 0, np.where(dx == 0, 1, 2))
        return np.where(self.gap > self.near, 0,
                        np.where(self.gap >= 1, 1 + side, 4 + side))


def driving_task(*, n_lanes: int = 5, behind: int = 2, horizon: int = 9, near: int = 4,
                 new_gaps: np.ndarray | None = None,
                 new_gap_probs: np.ndarray | None = None) -> DrivingTask:
    """Build the abstract driving MDP, its labels and features (see the module docstring).

    ``new_gaps`` (default ``near .. horizon``) and ``new_gap_probs`` (default uniform): where
    the next car appears when the current one is left behind. The transition matrix is built
    with vectorised numpy (one COO entry per (state, action, next-car outcome)).
    """
    for name, v, lo in (("n_lanes", n_lanes, 2), ("behind", behind, 1), ("horizon", horizon, 2),
                        ("near", near, 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"Expected an integer {name} >= {lo}, got {v!r}")
    if near >= horizon:
        raise ValueError(f"Expected near < horizon, got near={near}, horizon={horizon}")
    gaps = np.arange(near, horizon + 1) if new_gaps is None else np.asarray(new_gaps, dtype=int)
    if gaps.ndim != 1 or gaps.size == 0 or gaps.min() < 1 or gaps.max() > horizon:
        raise ValueError(f"Expected new_gaps in [1, {horizon}], got {gaps.tolist()}")
    probs = (np.full(gaps.size, 1.0 / gaps.size) if new_gap_probs is None
             else np.asarray(new_gap_probs, dtype=float))
    if probs.shape != gaps.shape or np.any(probs < 0) or not np.isclose(probs.sum(), 1.0):
        raise ValueError(f"Expected new_gap_probs: {gaps.size} probabilities summing to 1, got "
                         f"{np.asarray(new_gap_probs).tolist()}")
    L = int(n_lanes)
    G = horizon + behind + 1
    S, A = L * L * G, len(ACTIONS)
    s = np.arange(S)
    al, rest = np.divmod(s, L * G)
    cl, gi = np.divmod(rest, G)
    dy = gi - behind

    # deterministic part: lane change (clipped) and progress
    al2 = np.clip(al[:, None] + LATERAL[None, :], 0, L - 1)           # (S, A)
    dy2 = dy[:, None] - PROGRESS[None, :]                              # (S, A)
    rows_sa = (s[:, None] * A + np.arange(A)[None, :])                 # (S, A)
    stay = dy2 >= -behind
    r_keep = rows_sa[stay]
    c_keep = (al2[stay] * L + np.broadcast_to(cl[:, None], (S, A))[stay]) * G \
        + (dy2[stay] + behind)
    p_keep = np.ones(r_keep.size)
    # the car is left behind: a new car, lane uniform, gap ~ new_gaps
    r_new0 = rows_sa[~stay]
    a_new0 = al2[~stay]
    lanes = np.arange(L)
    r_new = np.repeat(r_new0, L * gaps.size)
    c_new = ((np.repeat(a_new0, L * gaps.size) * L
              + np.tile(np.repeat(lanes, gaps.size), r_new0.size)) * G
             + np.tile(np.tile(gaps + behind, L), r_new0.size))
    p_new = np.tile(np.tile(probs / L, L), r_new0.size)
    P = sp.coo_matrix((np.concatenate([p_keep, p_new]),
                       (np.concatenate([r_keep, r_new]), np.concatenate([c_keep, c_new]))),
                      shape=(S * A, S)).tocsr()

    labels = []
    names = []
    for k in range(S):
        lab = set()
        if dy[k] > near:
            lab.add("far")
        elif dy[k] >= 1:
            lab.add("near")
        else:
            lab.add("overtaking")
        if al[k] == cl[k] and dy[k] == 0:
            lab.add("collision")
        if al[k] == cl[k] and dy[k] < 0:
            lab.add("ahead")
        labels.append(lab)
        names.append(f"lane{al[k]}/car{cl[k]}/gap{dy[k]:+d}")
    initial = int(((L // 2) * L + L // 2) * G + (horizon + behind))
    positions = np.column_stack([al, dy]).astype(float)
    mdp = LabelledMDP.from_sparse(P, labels, initial, state_names=names, action_names=ACTIONS,
                                  positions=positions,
                                  atoms={"far", "near", "overtaking", "collision", "ahead"})
    task = DrivingTask(mdp=mdp, features=np.empty((0,)), agent_lane=al, car_lane=cl, gap=dy,
                       n_lanes=L, behind=int(behind), horizon=int(horizon), near=int(near),
                       new_gaps=gaps, new_gap_probs=probs)
    sit = task.situation()
    n_sit = len(SITUATIONS)
    feats = np.zeros((S, A, n_sit * A + 1))
    feats[s[:, None], np.arange(A)[None, :], sit[:, None] * A + np.arange(A)[None, :]] = 1.0
    feats[:, :, -1] = (al / (L - 1))[:, None]
    object.__setattr__(task, "features", feats)
    for arr in (al, cl, dy, feats):
        arr.flags.writeable = False
    return task


# ----------------------------------------------------------------------------- experts
def _normalise(weights: np.ndarray, feasible: np.ndarray) -> np.ndarray:
    w = weights * feasible
    total = w.sum(axis=1, keepdims=True)
    # states where every weighted action is infeasible: fall back to forward
    fallback = total[:, 0] <= 0
    if fallback.any():
        w[fallback] = 0.0
        w[fallback, _FWD] = 1.0
        total = w.sum(axis=1, keepdims=True)
    return w / total


def _geometry(task: DrivingTask) -> tuple[np.ndarray, ...]:
    al, cl, dy = task.agent_lane, task.car_lane, task.gap
    dx = cl - al
    target = al[:, None] + LATERAL[None, :]
    feasible = ((target >= 0) & (target < task.n_lanes)).astype(float)
    return al, cl, dy, dx, feasible


def _situation(task: DrivingTask) -> tuple[np.ndarray, ...]:
    """What the hand-coded drivers look at, per state: agent lane, gap ``dy``, lane offset
    ``dx`` of the car and ``|dx|``, the feasible actions ``(S, 6)``, and the masks ``far``
    (``dy > near``) and ``near`` (``1 <= dy <= near``)."""
    al, _cl, dy, dx, feasible = _geometry(task)
    far = dy > task.near
    return al, dy, dx, np.abs(dx), feasible, far, (dy >= 1) & ~far


def _sideways(side: np.ndarray, one: float, hard: float) -> np.ndarray:
    """Weights ``(n, 6)``: ``one`` on the one-lane move and ``hard`` on the two-lane move to
    the right where ``side > 0`` and to the left where ``side < 0`` (none where 0)."""
    w = np.zeros((side.size, 6))
    w[side > 0, _RIGHT] = one
    w[side < 0, _LEFT] = one
    w[side > 0, _HRIGHT] = hard
    w[side < 0, _HLEFT] = hard
    return w


def _toward(dx: np.ndarray, one: float, hard: float = 0.0) -> np.ndarray:
    """Weights that move toward the car's lane (right if dx > 0)."""
    return _sideways(dx, one, hard)


def _away(task: DrivingTask, dx: np.ndarray, al: np.ndarray, one: float,
          hard: float = 0.0) -> np.ndarray:
    """Weights that move away from the car's lane; in the car's lane, to the roomier side."""
    L = task.n_lanes
    room_right = (L - 1 - al)
    side = np.where(dx > 0, -1, np.where(dx < 0, 1, np.where(room_right >= al, 1, -1)))
    return _sideways(side, one, hard)


def aggressive_policy(task: DrivingTask) -> np.ndarray:
    """The hand-coded aggressive driver, ``(S, 6)``: overtakes closely and cuts in front.

    Far: forward 0.7, drift toward the car's lane 0.2, brake 0.05, the rest spread. Near:
    in the car's lane, swerve to a neighbouring lane; one lane off, pass closely (forward
    0.8); further off, close in. Alongside: keep going. In front of it: cut into its lane
    (hard if two lanes away), and once there stay in front.
    """
    al, dy, dx, adx, feas, far, near = _situation(task)
    S = al.size
    w = np.zeros((S, 6))
    along = dy == 0
    front = dy < 0
    # far
    base = np.zeros((S, 6))
    base[:, _FWD] = 0.7
    base[:, _BRAKE] = 0.05
    base[:, [_RIGHT, _LEFT]] = 0.05
    base += _toward(dx, 0.15)
    base[(dx == 0), _RIGHT] += 0.075
    base[(dx == 0), _LEFT] += 0.075
    w[far] = base[far]
    # near
    m = near & (adx == 0)
    sw = np.zeros((S, 6))
    sw[:, [_RIGHT, _LEFT]] = 0.4
    sw[:, _FWD] = np.where(dy >= 2, 0.15, 0.0)
    sw[:, _BRAKE] = 0.05
    w[m] = sw[m]
    m = near & (adx == 1)
    w[m, _FWD] = 0.8
    w[m, _BRAKE] = 0.05
    w[m] += _away(task, dx, al, 0.15)[m]
    m = near & (adx >= 2)
    w[m, _FWD] = 0.4
    w[m] += _toward(dx, 0.6)[m]
    # alongside
    m = along & (adx >= 1)
    w[m, _FWD] = 0.85
    w[m] += _away(task, dx, al, 0.15)[m]
    m = along & (adx == 0)
    w[m, _FWD] = 0.5
    w[m, _RIGHT] = 0.25
    w[m, _LEFT] = 0.25
    # in front: cut in
    m = front & (adx == 0)
    w[m, _FWD] = 0.6
    w[m, _BRAKE] = 0.4
    m = front & (adx == 1)
    w[m, _FWD] = 0.2
    w[m] += _toward(dx, 0.8)[m]
    m = front & (adx >= 2)
    w[m, _FWD] = 0.1
    w[m] += _toward(dx, 0.3, 0.6)[m]
    return _normalise(w, feas)


def evasive_policy(task: DrivingTask) -> np.ndarray:
    """The hand-coded evasive driver, ``(S, 6)``: keeps as far from the cars as it can.

    Far: forward 0.6, move away from the car's lane 0.3 (while within two lanes of it), brake
    0.1. Near and within one lane: swerve away (hard 0.5, one lane 0.3), brake 0.2. Near and
    two or more lanes off: forward 0.8. Alongside and in front: forward 0.85, away 0.15; it
    never moves toward the car.
    """
    al, dy, dx, adx, feas, far, near = _situation(task)
    S = al.size
    w = np.zeros((S, 6))
    over = dy <= 0
    m = far & (adx <= 2)
    w[m, _FWD] = 0.6
    w[m, _BRAKE] = 0.1
    w[m] += _away(task, dx, al, 0.3)[m]
    m = far & (adx > 2)
    w[m, _FWD] = 0.9
    w[m, _BRAKE] = 0.1
    m = near & (adx <= 1)
    w[m, _BRAKE] = 0.2
    w[m] += _away(task, dx, al, 0.3, 0.5)[m]
    m = near & (adx >= 2)
    w[m, _FWD] = 0.8
    w[m, _BRAKE] = 0.1
    w[m] += _away(task, dx, al, 0.1)[m]
    w[over, _FWD] = 0.85
    w[over] += _away(task, dx, al, 0.15)[over]
    return _normalise(w, feas)


# ----------------------------------------------------------------------------- simulator
@dataclass(frozen=True, eq=False)
class DrivingRollout:
    """One rollout on concrete traffic.

    Attributes:
        states, actions: the abstract trajectory, ``(T + 1,)`` and ``(T,)``.
        agent_x: ``(T + 1,)`` absolute longitudinal position of the agent (cells).
        agent_lane: ``(T + 1,)``.
        car_x0: ``(n_cars,)`` initial longitudinal positions of the cars, ``car_lane``
            ``(n_cars,)`` their lanes; car ``k`` is at ``car_x0[k] + t`` at step ``t``.
        reference: ``(T + 1,)`` the index of the next car at each step.
    """

    states: np.ndarray
    actions: np.ndarray
    agent_x: np.ndarray
    agent_lane: np.ndarray
    car_x0: np.ndarray
    car_lane: np.ndarray
    reference: np.ndarray


def simulate(task: DrivingTask, policy: np.ndarray, *, steps: int = 30,
             seed: int | np.random.Generator | None = None,
             start_lane: int | None = None) -> DrivingRollout:
    """Roll out a policy of the abstract MDP on freshly generated traffic.

    The traffic: cars on a line, lanes uniform, spacing ``gap + behind + 1`` with
    ``gap ~ new_gaps`` (so the abstraction is exact, see the module docstring), the first
    car at a gap drawn from ``new_gaps``. The agent starts at ``x = 0`` in ``start_lane``
    (default: the middle lane). Cars move 1 cell per step, the agent ``1 + PROGRESS[a]``.

    ``policy``: ``(S, 6)`` stochastic policy.
    """
    rng = _as_generator(seed)
    S, A = task.mdp.n_states, task.mdp.n_actions
    pol = np.asarray(policy, dtype=float)
    if pol.shape != (S, A):
        raise ValueError(f"Expected a policy of shape ({S}, {A}), got {pol.shape}")
    L, b = task.n_lanes, task.behind
    lane = L // 2 if start_lane is None else int(start_lane)
    if not 0 <= lane < L:
        raise ValueError(f"Expected start_lane in [0, {L}), got {start_lane}")
    n_cars = steps // (int(task.new_gaps.min()) + b + 1) + 2
    gaps = rng.choice(task.new_gaps, size=n_cars, p=task.new_gap_probs)
    car_rel = np.cumsum(np.concatenate(([gaps[0]], gaps[1:] + b + 1)))  # traffic frame
    car_lane = rng.integers(0, L, size=n_cars)
    pos = 0  # the agent's position in the traffic frame
    k = 0
    states = np.empty(steps + 1, dtype=np.int64)
    actions = np.empty(steps, dtype=np.int64)
    agent_x = np.empty(steps + 1, dtype=np.int64)
    lanes = np.empty(steps + 1, dtype=np.int64)
    ref = np.empty(steps + 1, dtype=np.int64)
    cum = np.cumsum(pol, axis=1)
    for t in range(steps + 1):
        while car_rel[k] - pos < -b:
            k += 1
        states[t] = task.state(lane, int(car_lane[k]), int(car_rel[k] - pos))
        agent_x[t] = pos + t
        lanes[t] = lane
        ref[t] = k
        if t == steps:
            break
        a = int(min(np.searchsorted(cum[states[t]], rng.random(), side="right"), A - 1))
        if pol[states[t], a] <= 0:
            a = int(np.argmax(pol[states[t]]))
        actions[t] = a
        lane = int(np.clip(lane + LATERAL[a], 0, L - 1))
        pos += int(PROGRESS[a])
    return DrivingRollout(states=states, actions=actions, agent_x=agent_x, agent_lane=lanes,
                          car_x0=car_rel.astype(np.int64), car_lane=car_lane.astype(np.int64),
                          reference=ref)


def generate_driving_demonstrations(task: DrivingTask, *, n_per_style: int = 25,
                                    length: int = 30,
                                    seed: int | np.random.Generator | None = None,
                                    styles: tuple[str, ...] = ("aggressive", "evasive"),
                                    ) -> tuple[list[DrivingRollout], np.ndarray]:
    """Demonstrations of the hand-coded experts on random traffic, in order of ``styles``.

    Returns ``(rollouts, style)`` with ``style`` an int array (index into ``styles``). Use
    ``rollout.states`` / ``rollout.actions`` as the abstract trajectory.
    """
    rng = _as_generator(seed)
    table = {"aggressive": aggressive_policy, "evasive": evasive_policy}
    out, who = [], []
    for j, name in enumerate(styles):
        if name not in table:
            raise ValueError(f"Expected styles among {sorted(table)}, got {name!r}")
        pol = table[name](task)
        for _ in range(n_per_style):
            out.append(simulate(task, pol, steps=length, seed=rng))
            who.append(j)
    return out, np.asarray(who, dtype=np.int64)


def behaviour_statistics(task: DrivingTask, rollouts: list[DrivingRollout]) -> dict[str, float]:
    """What a driving behaviour does, measured over rollouts (fractions of steps).

    ``cut_in``: in the next car's lane just in front of it (label ``ahead``); ``collision``;
    ``mean_lateral_distance_near``: mean ``|lane - car lane|`` while near or overtaking;
    ``right_lane_fraction``: mean agent lane / (n_lanes - 1); ``mean_speed``: cells/step.
    """
    if not rollouts:
        raise ValueError("Expected at least one rollout, got none")
    st = np.concatenate([r.states[:-1] for r in rollouts])
    acts = np.concatenate([r.actions for r in rollouts])
    al, cl, dy = task.agent_lane[st], task.car_lane[st], task.gap[st]
    close = dy <= task.near
    return {
        "cut_in": float(np.mean((al == cl) & (dy < 0))),
        "collision": float(np.mean((al == cl) & (dy == 0))),
        "mean_lateral_distance_near": float(np.mean(np.abs(al - cl)[close])) if close.any()
        else float("nan"),
        "right_lane_fraction": float(np.mean(al / (task.n_lanes - 1))),
        "mean_speed": float(np.mean(1 + PROGRESS[acts])),
    }


def plot_rollout(task: DrivingTask, rollout: DrivingRollout, ax=None, *, title: str = ""):
    """Draw a rollout as in Fig. 3.2, in the frame of the traffic (the cars, which all drive
    one cell per step, stand still there; the agent advances one cell per step, none when it
    brakes): left is the start, right the end; the cars are grey boxes, the agent's path is
    maroon (a dot per step) and its final position light pink. Returns the matplotlib Axes."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    if ax is None:
        _, ax = plt.subplots(figsize=(10, 2.4))
    L = task.n_lanes
    T = rollout.actions.size
    rel = rollout.agent_x - np.arange(T + 1)
    end = int(rel[-1]) + 3
    ax.add_patch(Rectangle((-1, -0.5), end + 1, L, color="0.9", zorder=0))
    for lane in range(1, L):
        ax.axhline(lane - 0.5, color="white", lw=1, ls="--", zorder=1)
    for x0, lane in zip(rollout.car_x0, rollout.car_lane):
        if x0 - 0.5 > end:
            continue
        ax.add_patch(Rectangle((x0 - 0.4, lane - 0.3), 0.8, 0.6, color="0.4", zorder=3))
    ax.plot(rel, rollout.agent_lane, color="maroon", lw=2, marker=".", zorder=4)
    ax.add_patch(Rectangle((rel[-1] - 0.4, rollout.agent_lane[-1] - 0.3), 0.8, 0.6,
                           color="pink", zorder=5))
    ax.set_xlim(-1, end)
    ax.set_ylim(L - 0.5, -0.5)
    ax.set_yticks(range(L))
    ax.set_ylabel("lane")
    ax.set_xlabel(f"position relative to the traffic (cells; {T} steps)")
    if title:
        ax.set_title(title)
    return ax
