"""The 15 x 15 grid world of thesis Sec. 3.7 with its four state-independent experts.

Experimental setup of Sec. 3.7 ("Grid World"): a 15 x 15 grid, actions
``A = [right, up, left, down]``, with probability 10% the action fails and a random move is
made instead (``GridWorld(..., slip=0.1)``: the intended move with probability 0.9, one of
the four moves chosen uniformly with probability 0.1). Four state-independent experts

- ``pi_1 = [0.5, 0.5, 0, 0]`` (right / up),
- ``pi_2 = [0, 0.5, 0.5, 0]`` (up / left),
- ``pi_3 = [0, 0, 0.5, 0.5]`` (left / down),
- ``pi_4 = [0.5, 0, 0, 0.5]`` (right / down),

each give 25 trajectories of length 30 (30 actions, 31 states), added *in order* to a data
set of 100 demonstrations; ``gamma = 0.9``; the reward features are action indicators,
``phi(s, a) = e_a`` (shape ``(S, A, 4)``).

This module is plain data (numpy arrays) so that it sits below ``irl`` in the stage order:
:func:`generate_demonstrations` returns an :class:`ExpertDemonstrations` with the state and
action arrays and the true expert of each demonstration; ``ltlrl.experiments`` turns them
into ``irl.Trajectory`` objects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ltlrl.product import LabelledMDP

__all__ = [
    "EXPERT_POLICIES",
    "GRID_SIZE",
    "GAMMA",
    "SLIP",
    "N_PER_EXPERT",
    "LENGTH",
    "ExpertDemonstrations",
    "grid_mdp",
    "action_features",
    "expert_policy_table",
    "sample_trajectories",
    "generate_demonstrations",
]

#: The four experts of Sec. 3.7, probabilities over (right, up, left, down); shape (4, 4).
EXPERT_POLICIES = np.array([
    [0.5, 0.5, 0.0, 0.0],
    [0.0, 0.5, 0.5, 0.0],
    [0.0, 0.0, 0.5, 0.5],
    [0.5, 0.0, 0.0, 0.5],
])
EXPERT_POLICIES.flags.writeable = False

GRID_SIZE = 15
GAMMA = 0.9
SLIP = 0.1
N_PER_EXPERT = 25
LENGTH = 30


@dataclass(frozen=True, eq=False)
class ExpertDemonstrations:
    """Demonstrations as plain arrays.

    Attributes:
        states: int array ``(n, T + 1)``, ``states[i, t]`` the state at step ``t`` of
            demonstration ``i``.
        actions: int array ``(n, T)``.
        expert: int array ``(n,)``, the index of the expert (row of the policy table) that
            generated each demonstration (the ground truth a clustering should recover).
        policies: float array ``(n_experts, S, A)``: each expert's policy.
    """

    states: np.ndarray
    actions: np.ndarray
    expert: np.ndarray
    policies: np.ndarray

    def __len__(self) -> int:
        return int(self.states.shape[0])

    def pairs(self) -> list[tuple[list[int], list[int]]]:
        """``[(states, actions), ...]`` as Python lists (for ``irl.Trajectory(*pair)``)."""
        return [(s.tolist(), a.tolist()) for s, a in zip(self.states, self.actions)]


def grid_mdp(size: int = GRID_SIZE, *, slip: float = SLIP) -> LabelledMDP:
    """The ``size x size`` open grid of Sec. 3.7 (no regions, no obstacles) as a LabelledMDP.

    Built with ``ltlrl.envs.GridWorld`` (actions 0 right, 1 up, 2 left, 3 down; a move off the
    grid stays). The initial state is the centre cell.
    """
    from ltlrl.envs.gridworld import GridWorld

    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 2:
        raise ValueError(f"Expected an integer grid size >= 2, got {size!r}")
    centre = (int(size) // 2, int(size) // 2)
    return GridWorld(int(size), int(size), labels={}, start=centre, slip=slip).to_mdp()


def action_features(n_states: int, n_actions: int = 4) -> np.ndarray:
    """Action-indicator features ``phi(s, a) = e_a``: float array ``(S, A, A)``."""
    return np.broadcast_to(np.eye(n_actions), (n_states, n_actions, n_actions)).copy()


def expert_policy_table(n_states: int, policies: np.ndarray = EXPERT_POLICIES) -> np.ndarray:
    """State-independent policies broadcast to ``(n_experts, S, A)``."""
    pol = np.asarray(policies, dtype=float)
    if pol.ndim != 2:
        raise ValueError(f"Expected policies of shape (n_experts, A), got shape {pol.shape}")
    return np.broadcast_to(pol[:, None, :], (pol.shape[0], n_states, pol.shape[1])).copy()


def _as_generator(seed: int | np.random.Generator | None) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def sample_trajectories(mdp: LabelledMDP, policy: np.ndarray, starts: np.ndarray | int,
                        length: int, *, seed: int | np.random.Generator | None = None,
                        n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Roll out a stochastic policy on an MDP, all trajectories at once.

    Args:
        mdp: anything with ``n_states``, ``n_actions`` and CSR ``transitions`` ``(S*A, S)``.
        policy: ``(S, A)`` (or ``(A,)``, state independent); rows sum to 1.
        starts: int array ``(n,)`` of start states, or one state (then ``n`` is needed).
        length: number of actions ``T`` per trajectory.
        seed: int or Generator.

    Returns:
        ``(states, actions)`` int arrays ``(n, T + 1)`` and ``(n, T)``. Each step samples the
        actions of all ``n`` trajectories and then their successors from the CSR rows
        ``s * A + a`` by inverse-CDF search (no Python loop over trajectories).
    """
    rng = _as_generator(seed)
    S, A = int(mdp.n_states), int(mdp.n_actions)
    pol = np.asarray(policy, dtype=float)
    if pol.shape == (A,):
        pol = np.broadcast_to(pol, (S, A))
    if pol.shape != (S, A):
        raise ValueError(f"Expected a policy of shape ({S}, {A}) or ({A},), got {pol.shape}")
    if np.any(pol < 0) or not np.allclose(pol.sum(axis=1), 1.0, atol=1e-8):
        bad = int(np.flatnonzero((pol < 0).any(axis=1)
                                 | ~np.isclose(pol.sum(axis=1), 1.0, atol=1e-8))[0])
        raise ValueError(f"Expected policy rows to be probability vectors, got row {bad} = "
                         f"{pol[bad].tolist()}")
    if isinstance(length, bool) or not isinstance(length, (int, np.integer)) or length < 0:
        raise ValueError(f"Expected a non-negative integer length, got {length!r}")
    starts_arr = np.asarray(starts)
    if starts_arr.ndim == 0:
        if n is None:
            raise ValueError("Expected n= when starts is a single state")
        starts_arr = np.full(int(n), int(starts_arr))
    starts_arr = starts_arr.astype(np.int64)
    if starts_arr.size and (starts_arr.min() < 0 or starts_arr.max() >= S):
        bad = int(np.flatnonzero((starts_arr < 0) | (starts_arr >= S))[0])
        raise ValueError(f"Expected start states in [0, {S}), got {int(starts_arr[bad])} for "
                         f"trajectory {bad}")
    P = mdp.transitions
    indptr, indices = P.indptr, P.indices
    cum = np.cumsum(P.data)
    before = np.concatenate(([0.0], cum))  # before[k] = sum of data[:k]
    pol_cum = np.cumsum(pol, axis=1)
    m = starts_arr.size
    states = np.empty((m, length + 1), dtype=np.int64)
    actions = np.empty((m, length), dtype=np.int64)
    states[:, 0] = starts_arr
    for t in range(length):
        s = states[:, t]
        u = rng.random(m)
        a = (u[:, None] >= pol_cum[s]).sum(axis=1)
        a = np.minimum(a, A - 1)
        # never pick a zero-probability action because of rounding in the cumulative sums
        zero = pol[s, a] <= 0
        if zero.any():
            a[zero] = np.argmax(pol[s[zero]], axis=1)
        actions[:, t] = a
        rows = s * A + a
        lo, hi = indptr[rows], indptr[rows + 1]
        target = before[lo] + rng.random(m) * (before[hi] - before[lo])
        k = np.searchsorted(cum, target, side="right")
        k = np.clip(k, lo, hi - 1)
        states[:, t + 1] = indices[k]
    return states, actions


def generate_demonstrations(*, seed: int | np.random.Generator | None = None,
                            mdp: LabelledMDP | None = None,
                            policies: np.ndarray = EXPERT_POLICIES,
                            n_per_expert: int = N_PER_EXPERT, length: int = LENGTH,
                            start: int | str | None = None) -> ExpertDemonstrations:
    """The synthetic data set of Sec. 3.7: ``n_per_expert`` trajectories of each expert, in
    order (expert 0's first), ``length`` actions each.

    Args:
        seed: int or Generator (same seed, same data).
        mdp: the grid (default :func:`grid_mdp`, 15 x 15, slip 0.1).
        policies: ``(n_experts, A)`` state-independent policies (default the thesis's four)
            or ``(n_experts, S, A)``.
        start: start state of every demonstration: ``None`` (the MDP's initial state, the
            centre of the grid), a state index, or ``"uniform"`` (uniformly random cells).

    Returns:
        :class:`ExpertDemonstrations` with ``n_experts * n_per_expert`` demonstrations.
    """
    rng = _as_generator(seed)
    if mdp is None:
        mdp = grid_mdp()
    S = mdp.n_states
    pol = np.asarray(policies, dtype=float)
    if pol.ndim == 2:
        pol = expert_policy_table(S, pol)
    if pol.ndim != 3 or pol.shape[1:] != (S, mdp.n_actions):
        raise ValueError(f"Expected policies of shape (n_experts, {mdp.n_actions}) or "
                         f"(n_experts, {S}, {mdp.n_actions}), got {np.shape(policies)}")
    if isinstance(n_per_expert, bool) or not isinstance(n_per_expert, (int, np.integer)) \
            or n_per_expert < 1:
        raise ValueError(f"Expected a positive integer n_per_expert, got {n_per_expert!r}")
    all_s, all_a, who = [], [], []
    for j in range(pol.shape[0]):
        if start is None:
            st = np.full(n_per_expert, mdp.initial)
        elif isinstance(start, str):
            if start != "uniform":
                raise ValueError(f"Expected start=None, a state or 'uniform', got {start!r}")
            st = rng.integers(0, S, size=n_per_expert)
        else:
            st = np.full(n_per_expert, int(start))
        s, a = sample_trajectories(mdp, pol[j], st, length, seed=rng)
        all_s.append(s)
        all_a.append(a)
        who.append(np.full(n_per_expert, j))
    return ExpertDemonstrations(states=np.concatenate(all_s), actions=np.concatenate(all_a),
                                expert=np.concatenate(who), policies=pol)
