"""Shaping without a map: a potential from the automaton and a user distance (Eq. 4.33, any
metric space).

Thesis Eq. 4.33 initialises the critic of the product state ``(s, q)`` with
``max_i gamma ** dist(s, g_i(q))``: the discounted distance from the grid cell ``s`` to the
goal cells of the reach-avoid subtasks of ``q``. A grid is not needed for that, only a
distance. :class:`DistancePotential` takes the automaton and a user function
``distance(obs, atom) -> float`` -- how far the observation ``obs`` is from the region where
``atom`` holds (0 inside it) -- and builds ``Phi(obs, q)`` on any observation space:

- the subtasks of ``q`` are read off the automaton by :func:`~ltlrl.shaping.decompose`; the
  goal of a subtask is a cube of literals such as ``r1 & !o``; its distance is the largest
  ``distance(obs, a)`` over its *positive* atoms ``a`` (a lower bound on the distance to the
  intersection of their regions; 0 when the goal has no positive atom). The negative literals
  (the avoided regions) are not part of the distance, as in Eq. 4.33;
- distances are divided by ``unit`` (the length of one step: ``gamma ** (d / unit)`` then
  discounts per step, as ``gamma ** d`` does on a grid with unit moves).

Two forms (``method=``):

``"thesis"`` (Eq. 4.33)
    ``Phi(obs, q) = max_i gamma ** (dist(obs, goal_i(q)) / unit)``. It *drops* when the
    automaton makes progress (the Task-2 goal is far from the Task-1 goal), like the thesis's
    heuristic critic.
``"staged"`` (ours)
    ``Phi(obs, q) = (D - d(q) + max_i gamma ** (dist_i / unit)) / D`` with ``d(q)`` the
    event-counting distance of ``q`` to acceptance (:func:`~ltlrl.shaping.distance_to_acceptance`)
    and ``D`` its largest finite value: a completed stage is worth a whole unit, so the
    potential never drops when the automaton makes progress (the metric analogue of
    ``critic_init(method="product")``'s risk-free ``gamma ** d``).

Boundary values (both forms): accepting automaton states 1, rejecting sinks and states with no
subtask 0. Any potential leaves the optimal policy unchanged (Ng et al. 1999, Eq. 4.7);
:class:`DistanceShapingWrapper` adds ``gamma * Phi(s') - Phi(s)`` to the reward of a
:class:`~ltlrl.product.ProductEnv` so that any RL library can use it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from itertools import combinations
from typing import Any

import gymnasium as gym
import numpy as np

from ltlrl.shaping.decompose import decompose, distance_to_acceptance
from ltlrl.shaping.potential import PotentialShapingWrapper

__all__ = ["DistancePotential", "DistanceShapingWrapper", "METHODS"]

#: The forms of :class:`DistancePotential` (see the module docstring).
METHODS = ("thesis", "staged")


def _positive_atoms(goal) -> tuple[str, ...]:
    """The positive literals of a cube ``goal``: its smallest satisfying label."""
    atoms = sorted(goal.atoms)
    for k in range(len(atoms) + 1):
        for combo in combinations(atoms, k):
            if goal.evaluate(set(combo)):
                return tuple(combo)
    return tuple(atoms)  # unsatisfiable cube (decompose never gives one)


def _accepting_mask(automaton) -> np.ndarray:
    n = int(automaton.n_states)
    acc = np.zeros(n, dtype=bool)
    if automaton.acceptance == "finite":
        for q in range(n):
            acc[q] = bool(automaton.graph.nodes[q].get("accepting", False))
    else:
        acc[list(automaton.accepting_sinks())] = True
    return acc


class DistancePotential:
    """``Phi(obs, q)`` from the task automaton and ``distance(obs, atom)`` (see module doc).

    Args:
        automaton: an ``ltlrl.ltl.Automaton`` (e.g. ``ProductEnv(...).automaton``), or an LTL
            string / ``Formula`` translated with ``semantics``.
        distance: ``distance(obs, atom) -> float >= 0``, 0 where ``atom`` holds. With
            ``batched=True`` it is called with a batch of observations (first axis ``N``) and
            must return ``(N,)`` floats.
        gamma: discount in ``(0, 1]``.
        method: ``"thesis"`` (Eq. 4.33) or ``"staged"``.
        unit: the length of one step in the distance's units (> 0).
        scale: multiplies the potential (e.g. the accept reward).
        batched: see ``distance``.
        semantics: used only when ``automaton`` is a formula.

    Calling ``phi(obs, q)`` gives a float; ``phi.values(obs_batch, q_batch)`` gives ``(N,)``.
    A distance that is NaN, negative or not a number raises a ``ValueError`` naming the atom
    and the observation.
    """

    def __init__(self, automaton: Any, distance: Callable[[Any, str], float], *,
                 gamma: float, method: str = "thesis", unit: float = 1.0, scale: float = 1.0,
                 batched: bool = False, semantics: str = "finite") -> None:
        if not (hasattr(automaton, "transition_table") and hasattr(automaton, "acceptance")):
            from ltlrl.ltl import translate

            automaton = translate(automaton, semantics=semantics)
        if not callable(distance):
            raise ValueError(f"Expected a callable distance(obs, atom), got "
                             f"{type(distance).__name__}")
        try:
            g = float(gamma)
        except (TypeError, ValueError):
            raise ValueError(f"Expected gamma a number in (0, 1], got {gamma!r}") from None
        if not 0.0 < g <= 1.0:
            raise ValueError(f"Expected gamma in (0, 1], got {gamma!r}")
        if method not in METHODS:
            raise ValueError(f"Expected method in {METHODS}, got {method!r}")
        for name, v in (("unit", unit), ("scale", scale)):
            if not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v):
                raise ValueError(f"Expected a finite number for {name}, got {v!r}")
        if unit <= 0:
            raise ValueError(f"Expected unit > 0, got {unit!r}")
        self.automaton = automaton
        self.distance = distance
        self.gamma = g
        self.method = method
        self.unit = float(unit)
        self.scale = float(scale)
        self.batched = bool(batched)
        n_q = int(automaton.n_states)
        self.accepting = _accepting_mask(automaton)
        self.rejecting = np.zeros(n_q, dtype=bool)
        self.rejecting[list(automaton.rejecting_sinks())] = True
        subtasks = decompose(automaton)
        #: per automaton state: tuple of goals, each a tuple of positive atoms
        self.goals: list[tuple[tuple[str, ...], ...]] = [
            tuple(_positive_atoms(t.goal) for t in subtasks.get(q, ())) for q in range(n_q)]
        self.atoms = sorted({a for gs in self.goals for goal in gs for a in goal})
        d_aut = distance_to_acceptance(automaton)
        finite = d_aut[np.isfinite(d_aut)]
        self.stages = float(max(finite.max(), 1.0)) if finite.size else 1.0
        self.automaton_distance = d_aut
        self._cache: dict[tuple[int, Any], float] = {}

    # ------------------------------------------------------------------ distances
    def _check(self, d: np.ndarray, atom: str, obs: Any) -> np.ndarray:
        bad = ~np.isfinite(d) | (d < 0)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            o = obs[i] if self.batched or d.ndim else obs
            raise ValueError(f"Expected distance(obs, {atom!r}) a finite number >= 0, got "
                             f"{d.ravel()[i]!r} for observation {o!r}")
        return d

    def _atom_distance(self, obs: Any, atom: str) -> float:
        raw = self.distance(obs, atom)
        try:
            d = float(raw)
        except (TypeError, ValueError):
            raise ValueError(f"Expected distance(obs, {atom!r}) to return a number, got "
                             f"{type(raw).__name__} for observation {obs!r}") from None
        if not np.isfinite(d) or d < 0:
            raise ValueError(f"Expected distance(obs, {atom!r}) a finite number >= 0, got "
                             f"{d!r} for observation {obs!r}")
        return d

    def _goal_value(self, dist: dict[str, Any], q: int):
        best = None
        for goal in self.goals[q]:
            d = 0.0
            for a in goal:
                d = np.maximum(d, dist[a])
            v = self.gamma ** (np.asarray(d, dtype=np.float64) / self.unit)
            best = v if best is None else np.maximum(best, v)
        return best

    def _finish(self, goal_value, q):
        if self.method == "thesis":
            return goal_value
        return (self.stages - self.automaton_distance[q] + goal_value) / self.stages

    def __call__(self, obs: Any, q: int | None = None) -> float:
        """``Phi(obs, q)``; ``obs`` may also be the pair ``(obs, q)`` of a ProductEnv.

        Integer observations (``Discrete`` spaces) are cached per ``(obs, q)``: ``distance``
        must be a pure function of its arguments."""
        if q is None:
            try:
                obs, q = obs
            except (TypeError, ValueError):
                raise ValueError("Expected an observation (obs, q) of a ProductEnv, or "
                                 f"phi(obs, q), got {obs!r}") from None
        key = None
        if isinstance(obs, (int, np.integer)) and not isinstance(obs, (bool, np.bool_)):
            key = (int(obs), q)
            hit = self._cache.get(key)
            if hit is not None:
                return hit
        q = self._check_q(q)
        if self.accepting[q]:
            return self.scale
        if self.rejecting[q] or not self.goals[q]:
            return 0.0
        dist: dict[str, float] = {}
        best = 0.0
        for goal in self.goals[q]:
            d = 0.0
            for a in goal:
                da = dist.get(a)
                if da is None:
                    if self.batched:
                        arr = np.asarray(self.distance(np.asarray(obs)[None], a),
                                         dtype=np.float64).reshape(-1)
                        da = float(self._check(arr, a, np.asarray(obs)[None])[0])
                    else:
                        da = self._atom_distance(obs, a)
                    dist[a] = da
                d = max(d, da)
            best = max(best, self.gamma ** (d / self.unit))
        if self.method == "staged":
            best = (self.stages - float(self.automaton_distance[q]) + best) / self.stages
        out = self.scale * best
        if key is not None:
            self._cache[key] = out
        return out

    def _check_q(self, q: Any) -> int:
        if type(q) is int and 0 <= q < len(self.goals):
            return q
        if isinstance(q, (bool, np.bool_)) or not isinstance(q, (int, np.integer)):
            raise ValueError(f"Expected an automaton state (int), got {q!r}")
        if not 0 <= int(q) < len(self.goals):
            raise ValueError(f"Expected an automaton state in [0, {len(self.goals)}), got {q}")
        return int(q)

    def values(self, obs: Any, q: Any) -> np.ndarray:
        """``Phi`` of a batch: ``obs`` with first axis ``N`` (a sequence or an array), ``q``
        ``(N,)`` ints. Returns ``(N,)`` floats."""
        qs = np.asarray(q)
        if qs.ndim != 1 or qs.dtype.kind not in "iu":
            raise ValueError(f"Expected q a 1-D int array, got dtype {qs.dtype} shape "
                             f"{qs.shape}")
        n = qs.shape[0]
        if n and (qs.min() < 0 or qs.max() >= len(self.goals)):
            raise ValueError(f"Expected automaton states in [0, {len(self.goals)}), got values "
                             f"in [{qs.min()}, {qs.max()}]")
        if len(obs) != n:
            raise ValueError(f"Expected {n} observations (one per q), got {len(obs)}")
        out = np.zeros(n, dtype=np.float64)
        out[self.accepting[qs]] = 1.0
        live = np.flatnonzero(~self.accepting[qs] & ~self.rejecting[qs])
        if live.size:
            atoms = sorted({a for qq in np.unique(qs[live]) for goal in self.goals[qq]
                            for a in goal})
            if self.batched:
                sub = np.asarray(obs)[live]
                dist = {}
                for a in atoms:
                    d = np.asarray(self.distance(sub, a), dtype=np.float64).reshape(-1)
                    if d.shape != (live.size,):
                        raise ValueError(f"Expected the batched distance(obs, {a!r}) to return "
                                         f"shape ({live.size},), got {d.shape}")
                    dist[a] = self._check(d, a, sub)
            else:
                dist = {a: np.array([self._atom_distance(obs[i], a) for i in live])
                        for a in atoms}
            for qq in np.unique(qs[live]):
                sel = qs[live] == qq
                if not self.goals[qq]:
                    continue
                gv = self._goal_value({a: v[sel] for a, v in dist.items()}, int(qq))
                out[live[sel]] = self._finish(gv, int(qq))
        return self.scale * out

    def table(self, observations: Sequence[Any]) -> np.ndarray:
        """``Phi`` over every (observation, automaton state): ``(len(observations), n_q)``
        (for a ``Discrete`` observation space pass ``range(n)``)."""
        obs = list(observations)
        n_q = len(self.goals)
        qs = np.repeat(np.arange(n_q), len(obs))
        if self.batched:
            batch = np.concatenate([np.asarray(obs)] * n_q)
        else:
            batch = obs * n_q
        return self.values(batch, qs).reshape(n_q, len(obs)).T.copy()


def _find_product(env: gym.Env):
    e = env
    while True:
        if hasattr(e, "automaton") and hasattr(e, "accepting_states"):
            return e
        if not hasattr(e, "env"):
            return None
        e = e.env


class DistanceShapingWrapper(PotentialShapingWrapper, gym.utils.RecordConstructorArgs):
    """Adds ``gamma * Phi(s') - Phi(s)`` (Eq. 4.1) with a :class:`DistancePotential` to a
    :class:`~ltlrl.product.ProductEnv` (or a wrapper around one): any RL library can then
    learn the shaped task. The automaton is the ProductEnv's own, so the automaton states
    agree. ``Phi`` after a terminating step is 0; the task reward is in
    ``info["unshaped_reward"]``.

    Args:
        env: a ProductEnv or a wrapper of one (observations ``(obs, q)``).
        distance, gamma, method, unit, scale, batched: as for :class:`DistancePotential`.
    """

    def __init__(self, env: gym.Env, distance: Callable[[Any, str], float], *, gamma: float,
                 method: str = "thesis", unit: float = 1.0, scale: float = 1.0,
                 batched: bool = False) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, distance=distance, gamma=gamma,
                                                 method=method, unit=unit, scale=scale,
                                                 batched=batched)
        product = _find_product(env)
        if product is None:
            raise ValueError(f"Expected a ProductEnv (or a wrapper of one), got "
                             f"{type(env).__name__}: the potential needs its automaton")
        self.phi = DistancePotential(product.automaton, distance, gamma=gamma, method=method,
                                     unit=unit, scale=scale, batched=batched)
        super().__init__(env, self.phi, gamma=gamma)
