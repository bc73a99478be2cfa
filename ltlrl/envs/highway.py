"""A small continuous 2-D highway simulator with potential-field drivers (in place of the
Gazebo set-up of thesis Sec. 3.7, "Simulator Driving Task", Figs. 3.3-3.5).

The road runs along ``x`` (metres); ``y`` is the lateral position, ``0 <= y <= n_lanes *
lane_width`` (5 lanes of 4 m). Other cars keep their lane and a random constant speed
(default uniform in 19.5-20.5 m/s). The agent controls its speed and steering by following
the negative gradient of a potential (Khatib's potential fields, the thesis's [13]):

- a *linear* attractive potential toward the far end of the road, ``U = -k_goal * x``;
- a *Gaussian* repulsive potential around each car,
  ``U = A exp(-dx^2 / (2 sx^2) - dy^2 / (2 sy^2))`` with ``(dx, dy)`` the offset from it;
- *log barriers* at both road edges, ``U = -mu (log y + log(W - y))``;
- aggressive drivers: a weak, narrow repulsion plus an attractive Gaussian a little in front
  of every car, ``U = -B exp(...)`` centred ``ahead`` metres in front of it in its lane (so
  the agent cuts in after overtaking);
- evasive drivers: one strong, wide repulsion.

The force ``F = -grad U`` sets the speed ``v = clip(v_nom + c_x F_x, v_min, v_max)`` and the
lateral velocity ``clip(c_y F_y, -vy_max, vy_max)``; every demonstration draws its gains
around the nominal values (+-20%) and adds small lateral noise, so the demonstrations are
heuristic and not always consistent (the point of the thesis's experiment).

Discretisation (thesis: "cells of size l x b where l is the length of the car and b is the
width of each lane ... 4.6 m x 4 m"): the trajectories are sampled every
``4.6 m / (v_nom - v_traffic)`` seconds (one cell of relative progress at the nominal speed)
and mapped to the abstract state of :mod:`ltlrl.envs.driving` -- agent lane
``floor(y / 4)``, next car's lane, gap ``round((x_car - x) / 4.6)`` cells. Each step's
action is the one of the six whose model outcome is closest to the observed next cell
(:func:`discretise`); the abstract trajectory follows the model (an observed cell the model
cannot reach from the previous one is replaced by the closest reachable one, and counted in
``corrections``), so every discretised transition has positive probability in
:func:`highway_task`'s MDP and IRL can run on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ltlrl.envs.driving import LATERAL, PROGRESS, DrivingTask, driving_task

__all__ = [
    "CELL_LENGTH",
    "LANE_WIDTH",
    "DriverParameters",
    "AGGRESSIVE",
    "EVASIVE",
    "HighwayRollout",
    "Discretised",
    "highway_task",
    "simulate_highway",
    "discretise",
    "generate_highway_demonstrations",
    "plot_highway",
]

CELL_LENGTH = 4.6
LANE_WIDTH = 4.0


def _as_generator(seed: int | np.random.Generator | None) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


@dataclass(frozen=True)
class DriverParameters:
    """Potential-field gains of a driving style (see the module docstring)."""

    k_goal: float = 1.0          # linear attraction to the end of the road
    repulsion: float = 10.0      # A
    sigma_x: float = 8.0         # m
    sigma_y: float = 2.0         # m
    attraction: float = 0.0      # B (aggressive only)
    ahead: float = 9.0           # m in front of each car (aggressive attractor)
    attract_sigma_x: float = 6.0
    attract_sigma_y: float = 3.0
    barrier: float = 1.0         # mu
    v_nom: float = 26.0          # m/s
    v_min: float = 20.5
    v_max: float = 29.0
    c_x: float = 2.0
    c_y: float = 1.5
    vy_max: float = 3.0          # m/s
    lateral_noise: float = 0.3   # m/s


#: Weak, narrow repulsion and an attractive point in front of every car.
AGGRESSIVE = DriverParameters(repulsion=6.0, sigma_x=6.0, sigma_y=1.6, attraction=25.0,
                              ahead=10.0, attract_sigma_x=7.0, attract_sigma_y=4.0)
#: One strong, wide repulsion.
EVASIVE = DriverParameters(repulsion=40.0, sigma_x=18.0, sigma_y=5.0, attraction=0.0)


@dataclass(frozen=True, eq=False)
class HighwayRollout:
    """A continuous rollout: ``t (N,)``, agent ``x, y, v (N,)``; cars ``car_x0, car_y,
    car_v (n_cars,)`` (car ``k`` is at ``car_x0[k] + car_v[k] * t``)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    v: np.ndarray
    car_x0: np.ndarray
    car_y: np.ndarray
    car_v: np.ndarray
    n_lanes: int
    lane_width: float

    def car_x(self, t: np.ndarray | float) -> np.ndarray:
        """Car positions at time(s) ``t``: ``(len(t), n_cars)``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return self.car_x0[None, :] + self.car_v[None, :] * t[:, None]


def _jitter(params: DriverParameters, rng: np.random.Generator, spread: float) -> DriverParameters:
    f = lambda v: float(v * rng.uniform(1 - spread, 1 + spread))  # noqa: E731
    return DriverParameters(
        k_goal=params.k_goal, repulsion=f(params.repulsion), sigma_x=f(params.sigma_x),
        sigma_y=f(params.sigma_y), attraction=f(params.attraction), ahead=f(params.ahead),
        attract_sigma_x=params.attract_sigma_x, attract_sigma_y=params.attract_sigma_y,
        barrier=params.barrier, v_nom=params.v_nom, v_min=params.v_min, v_max=params.v_max,
        c_x=f(params.c_x), c_y=f(params.c_y), vy_max=params.vy_max,
        lateral_noise=params.lateral_noise)


def simulate_highway(params: DriverParameters, *, duration: float = 24.0, dt: float = 0.05,
                     n_lanes: int = 5, lane_width: float = LANE_WIDTH, n_cars: int = 6,
                     spacing: tuple[float, float] = (32.0, 44.0),
                     car_speed: tuple[float, float] = (19.5, 20.5),
                     jitter: float = 0.2,
                     seed: int | np.random.Generator | None = None) -> HighwayRollout:
    """Drive one episode with the potential-field driver ``params`` on random traffic.

    Cars: ``n_cars`` in uniformly random lanes, the first ``spacing`` metres ahead of the
    agent and then one every ``spacing`` (uniform) metres, speeds uniform in ``car_speed``.
    The agent starts at ``x = 0`` in the middle lane at the nominal speed. Integration:
    explicit Euler with step ``dt``. ``jitter``: relative spread of the per-episode gains.
    """
    rng = _as_generator(seed)
    if dt <= 0 or duration <= 0:
        raise ValueError(f"Expected positive dt and duration, got dt={dt}, duration={duration}")
    p = _jitter(params, rng, jitter) if jitter else params
    W = n_lanes * lane_width
    car_lane = rng.integers(0, n_lanes, size=n_cars)
    car_y = (car_lane + 0.5) * lane_width
    car_x0 = np.cumsum(rng.uniform(*spacing, size=n_cars))
    car_v = rng.uniform(*car_speed, size=n_cars)
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    x = np.empty(n)
    y = np.empty(n)
    v = np.empty(n)
    x[0], y[0], v[0] = 0.0, (n_lanes // 2 + 0.5) * lane_width, p.v_nom
    noise = 0.0
    for k in range(n - 1):
        cx = car_x0 + car_v * t[k]
        dx = x[k] - cx
        dy = y[k] - car_y
        g = p.repulsion * np.exp(-dx ** 2 / (2 * p.sigma_x ** 2) - dy ** 2 / (2 * p.sigma_y ** 2))
        fx = p.k_goal + np.sum(g * dx / p.sigma_x ** 2)
        fy = np.sum(g * dy / p.sigma_y ** 2)
        if p.attraction:
            ax_ = x[k] - (cx + p.ahead)
            h = p.attraction * np.exp(-ax_ ** 2 / (2 * p.attract_sigma_x ** 2)
                                      - dy ** 2 / (2 * p.attract_sigma_y ** 2))
            # attract laterally into the car's lane; longitudinally only pull forward (the
            # driver never slows down to wait for a car it could cut in front of)
            fx += np.sum(np.maximum(-h * ax_ / p.attract_sigma_x ** 2, 0.0))
            fy += np.sum(-h * dy / p.attract_sigma_y ** 2)
        yy = np.clip(y[k], 1e-3, W - 1e-3)
        fy += p.barrier * (1.0 / yy - 1.0 / (W - yy))
        noise = 0.9 * noise + p.lateral_noise * np.sqrt(1 - 0.81) * rng.standard_normal()
        v[k + 1] = np.clip(p.v_nom + p.c_x * (fx - p.k_goal), p.v_min, p.v_max)
        vy = np.clip(p.c_y * fy, -p.vy_max, p.vy_max) + noise
        x[k + 1] = x[k] + v[k + 1] * dt
        y[k + 1] = np.clip(y[k] + vy * dt, 0.05, W - 0.05)
    return HighwayRollout(t=t, x=x, y=y, v=v, car_x0=car_x0, car_y=car_y, car_v=car_v,
                          n_lanes=n_lanes, lane_width=lane_width)


def highway_task(*, n_lanes: int = 5, behind: int = 2, horizon: int = 10,
                 near: int = 4) -> DrivingTask:
    """The abstract driving MDP for discretised highway trajectories: as
    :func:`~ltlrl.envs.driving.driving_task` with a horizon of 10 cells (46 m) and a next
    car that may appear at any gap ``1 .. horizon`` (real traffic is not spaced as evenly as
    the grid task's).

    ## Description
    The simulator driving task of thesis Sec. 3.7 (Figs. 3.3-3.5): continuous drives of
    potential-field drivers (:func:`simulate_highway`) are discretised into 4.6 m x 4 m
    cells (:func:`discretise`) and clustered on this MDP.

    ## Action Space
    ``Discrete(6)``, as the grid driving task: right, left, hard-right, hard-left, forward,
    brake (:func:`discretise` picks, per step, the action whose model outcome is closest to
    the observed next cell). The simulator itself is driven by the potential field
    (:class:`DriverParameters`), not by actions.

    ## Observation Space
    The abstract state ``(agent_lane, car_lane, gap)`` (5 * 5 * 13 = 325 states by
    default); the simulator's :class:`HighwayRollout` holds the continuous positions
    ``x, y`` and speeds of the agent and the cars.

    ## Rewards
    None: IRL learns them over the task's features.

    ## Starting State
    Simulator: the agent at ``x = 0`` in the middle lane, the cars ahead at random spacings
    (``spacing``) and speeds (``car_speed``). MDP: ``mdp.initial`` as in the grid task.

    ## Episode End
    A simulated drive lasts ``duration`` seconds (24 s); the MDP has no terminal states.

    ## Arguments
    ``n_lanes`` (5), ``behind`` (2), ``horizon`` (10 cells), ``near`` (4), as in
    :func:`~ltlrl.envs.driving.driving_task`.
    """
    return driving_task(n_lanes=n_lanes, behind=behind, horizon=horizon, near=near,
                        new_gaps=np.arange(1, horizon + 1))


@dataclass(frozen=True, eq=False)
class Discretised:
    """An abstract trajectory (``states (T + 1,)``, ``actions (T,)``) and how many observed
    cells had to be replaced by the closest model-reachable one (``corrections``)."""

    states: np.ndarray
    actions: np.ndarray
    corrections: int


def _observe(task: DrivingTask, roll: HighwayRollout, times: np.ndarray):
    """Abstract cells (agent lane, car index, car lane, gap) at the given times; car index -1
    when every car is left behind."""
    idx = np.clip(np.searchsorted(roll.t, times), 0, roll.t.size - 1)
    x, y = roll.x[idx], roll.y[idx]
    lane = np.clip(np.floor(y / roll.lane_width).astype(int), 0, task.n_lanes - 1)
    cx = roll.car_x(roll.t[idx])                                   # (N, n_cars)
    gap = np.rint((cx - x[:, None]) / CELL_LENGTH).astype(int)
    valid = gap >= -task.behind
    big = np.where(valid, gap, np.iinfo(np.int64).max)
    ref = np.argmin(big, axis=1)
    ok = valid.any(axis=1)
    ref = np.where(ok, ref, -1)
    car_lane = np.clip(np.floor(roll.car_y / roll.lane_width).astype(int), 0, task.n_lanes - 1)
    g = np.where(ok, gap[np.arange(gap.shape[0]), np.maximum(ref, 0)], 0)
    g = np.minimum(g, task.horizon)
    cl = np.where(ok, car_lane[np.maximum(ref, 0)], 0)
    return lane, ref, cl, g


def discretise(task: DrivingTask, roll: HighwayRollout, *, step: float | None = None,
               traffic_speed: float = 20.0, v_nom: float = 26.0) -> Discretised:
    """Map a continuous rollout onto the abstract MDP of ``task`` (see the module docstring).

    ``step``: sampling period in seconds (default ``CELL_LENGTH / (v_nom - traffic_speed)``).
    The trajectory ends when every car is left behind or the rollout ends.
    """
    if step is None:
        step = CELL_LENGTH / (v_nom - traffic_speed)
    if step <= 0:
        raise ValueError(f"Expected a positive sampling step, got {step}")
    times = np.arange(0.0, roll.t[-1] + 1e-9, step)
    lane, ref, cl, gap = _observe(task, roll, times)
    end = int(np.argmax(ref < 0)) if np.any(ref < 0) else times.size
    if end < 2:
        raise ValueError("Expected the rollout to last at least two sampling steps")
    L, b = task.n_lanes, task.behind
    cur = (int(lane[0]), int(cl[0]), int(np.clip(gap[0], 1, task.horizon)) if gap[0] > 0
           else int(gap[0]))
    states = [task.state(*cur)]
    actions = []
    corrections = int(cur[2] != gap[0])
    for k in range(1, end):
        al, c, g = cur
        new_car = ref[k] != ref[k - 1]
        obs_lane, obs_cl, obs_gap = int(lane[k]), int(cl[k]), int(gap[k])
        best, best_cost, best_next = None, None, None
        for a in range(len(LATERAL)):
            al2 = int(np.clip(al + LATERAL[a], 0, L - 1))
            g2 = g - int(PROGRESS[a])
            if g2 < -b:   # the model moves on to a new car
                nxt = (al2, obs_cl, int(np.clip(obs_gap, int(task.new_gaps.min()),
                                                task.horizon)))
                cost = abs(al2 - obs_lane) + (0 if new_car else 2)
            else:
                nxt = (al2, c, g2)
                cost = abs(al2 - obs_lane) + (abs(g2 - obs_gap) if not new_car else 2)
            # prefer the plain actions (forward, one-lane moves) on ties
            cost = cost + 1e-3 * a if a < 4 else cost - 1e-3 * (a == 4)
            if best_cost is None or cost < best_cost:
                best, best_cost, best_next = a, cost, nxt
        observed = (obs_lane, obs_cl, obs_gap)
        if best_next != observed:
            corrections += 1
        actions.append(best)
        cur = best_next
        states.append(task.state(*cur))
    return Discretised(states=np.asarray(states, dtype=np.int64),
                       actions=np.asarray(actions, dtype=np.int64), corrections=corrections)


def generate_highway_demonstrations(task: DrivingTask | None = None, *, n_per_style: int = 25,
                                    seed: int | np.random.Generator | None = None,
                                    duration: float = 24.0,
                                    ) -> tuple[list[HighwayRollout], list[Discretised], np.ndarray]:
    """``n_per_style`` aggressive then ``n_per_style`` evasive potential-field demonstrations.

    Returns ``(rollouts, discretised, style)`` with ``style`` 0 aggressive, 1 evasive.
    """
    rng = _as_generator(seed)
    task = highway_task() if task is None else task
    rolls, discs, who = [], [], []
    for j, params in enumerate((AGGRESSIVE, EVASIVE)):
        for _ in range(n_per_style):
            r = simulate_highway(params, duration=duration, n_lanes=task.n_lanes, seed=rng)
            rolls.append(r)
            discs.append(discretise(task, r, v_nom=params.v_nom))
            who.append(j)
    return rolls, discs, np.asarray(who, dtype=np.int64)


def plot_highway(roll: HighwayRollout, ax=None, *, title: str = "", frame_speed: float = 20.0,
                 every: float = 2.0):
    """Draw a continuous rollout (Figs. 3.4/3.5) in the frame moving with the traffic
    (``x - frame_speed * t``, so the cars almost stand still and the overtaking manoeuvres
    are visible): the cars at the start (outlines) and end (grey boxes) and the agent's path
    (red, a dot every ``every`` seconds, the final position in pink). Returns the Axes."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    if ax is None:
        _, ax = plt.subplots(figsize=(10, 2.4))
    W = roll.n_lanes * roll.lane_width
    xr = roll.x - frame_speed * roll.t
    xmax = float(max(xr.max(), 0.0)) + 15
    ax.add_patch(Rectangle((-10, 0), xmax + 10, W, color="0.9", zorder=0))
    for lane in range(1, roll.n_lanes):
        ax.axhline(lane * roll.lane_width, color="white", lw=1, ls="--", zorder=1)
    c0 = roll.car_x(0.0)[0]
    c1 = roll.car_x(roll.t[-1])[0] - frame_speed * roll.t[-1]
    for k in range(roll.car_y.size):
        if c0[k] > xmax:
            continue
        ax.add_patch(Rectangle((c0[k] - CELL_LENGTH / 2, roll.car_y[k] - 0.9), CELL_LENGTH, 1.8,
                               fill=False, ec="0.45", lw=0.8, zorder=3))
        ax.add_patch(Rectangle((c1[k] - CELL_LENGTH / 2, roll.car_y[k] - 0.9), CELL_LENGTH, 1.8,
                               color="0.45", zorder=3))
    ax.plot(xr, roll.y, color="red", lw=1.5, zorder=4)
    marks = np.arange(0.0, roll.t[-1] + 1e-9, every)
    idx = np.clip(np.searchsorted(roll.t, marks), 0, roll.t.size - 1)
    ax.plot(xr[idx], roll.y[idx], "o", color="red", ms=3, zorder=5)
    ax.add_patch(Rectangle((xr[-1] - CELL_LENGTH / 2, roll.y[-1] - 0.9), CELL_LENGTH, 1.8,
                           color="pink", zorder=6))
    ax.set_xlim(-10, xmax)
    ax.set_ylim(W, 0)
    ax.set_xlabel(f"x - {frame_speed:g} t (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title)
    return ax
