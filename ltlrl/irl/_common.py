"""Shared input checks and packed data for the IRL algorithms (not public).

Every algorithm of :mod:`ltlrl.irl` takes an MDP-like object (``n_states``, ``n_actions``,
``transitions`` CSR ``(S*A, S)`` with row ``s*A + a``, ``initial``: a ``LabelledMDP`` or a
``ProductMDP``), features ``(S, A, d)`` or ``(S, d)`` (dense numpy, or scipy.sparse
``(S*A, d)`` / ``(S, d)`` for large one-hot features) and a list of :class:`Trajectory`.
This module validates them once and packs the demonstrations into flat arrays and sparse
count matrices so that the algorithms are sparse matrix products.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from ltlrl.irl.trajectories import (Trajectory, as_trajectories, check_enabled_actions,
                                    check_in_range)
from ltlrl.product.contract import (MDPLike, Model, SeedLike, as_float_array, as_generator,
                                    check_count, check_mdp, check_positive, first_invalid_row)
from ltlrl.product.contract import check_gamma as _check_gamma

__all__ = ["LOG_FLOOR", "FEATURE_SCALE_LIMIT", "FeatureScaleWarning", "MDPLike", "Model",
           "SeedLike",
           "as_generator", "check_count", "check_gamma", "check_mdp", "check_positive",
           "Features", "Demos", "pack_demos", "discounted_counts", "check_responsibilities",
           "log_policy"]

#: Probabilities below this are treated as 0 when taking logs of policies.
LOG_FLOOR = 1e-300

#: Largest feature magnitude ``max |phi(s, a)_k|`` the IRL optimisers are sized for. Their
#: initial ``theta`` (``N(0, 0.01^2)``, ``N(0, prior_scale^2)``) and step sizes assume
#: features of order 1: on the 15 x 15 expert grid with action indicators, MaxEnt IRL
#: reaches the same log-likelihood (-2019.5) for features scaled by 1 to 100, but stops at
#: -2.9e4 for a scale of 1e3 and -6.4e5 for 1e6 (the rewards swing by thousands per step).
FEATURE_SCALE_LIMIT = 100.0


class FeatureScaleWarning(UserWarning):
    """Features far larger than order 1: the IRL results will be poor; normalise them."""

# The MDP-shape validation (``check_mdp``: attributes, CSR shape ``(S*A, S)``, rows that are
# distributions, the initial state), seeds and number checks are those of the MDP contract,
# ``ltlrl.product.contract``: the IRL algorithms hand the checked ``Model`` straight to
# ``ltlrl.learners.soft_value_iteration``, which then does not validate it again.


def check_gamma(gamma: Any, *, allow_one: bool = True) -> float:
    """A discount factor in ``(0, 1]`` (the IRL discounts are positive)."""
    return _check_gamma(gamma, allow_one=allow_one, allow_zero=False)


class Features:
    """Reward features ``phi(s, a)`` (thesis Sec. 3.4: ``r_theta(s, a) = theta^T phi(s, a)``).

    Stored as a ``(S*A, d)`` matrix (``kind="state_action"``) or, for features ``(S, d)``
    broadcast over actions, as a ``(S, d)`` matrix (``kind="state"``), dense or sparse.
    """

    def __init__(self, features: Any, model: Model) -> None:
        S, A = model.n_states, model.n_actions
        self.n_states, self.n_actions = S, A
        if sp.issparse(features):
            if features.dtype.kind not in "biuf":
                raise ValueError(f"Expected real-valued sparse features, got dtype "
                                 f"{features.dtype}")
            M = sp.csr_matrix(features, dtype=np.float64)
            if M.shape[0] == S * A:
                kind = "state_action"
            elif M.shape[0] == S:
                kind = "state"
            else:
                raise ValueError(f"Expected sparse features of shape (S*A, d) = ({S * A}, d) or "
                                 f"(S, d) = ({S}, d), got {M.shape}")
            if M.data.size and not np.all(np.isfinite(M.data)):
                raise ValueError("Expected finite features, got NaN or inf entries")
        else:
            F = _real_array(features, S, A)
            if F.ndim == 3 and F.shape[:2] == (S, A):
                kind, M = "state_action", F.reshape(S * A, F.shape[2])
            elif F.ndim == 2 and F.shape[0] == S:
                kind, M = "state", F
            else:
                raise ValueError(f"Expected features of shape ({S}, {A}, d) or ({S}, d), got "
                                 f"shape {F.shape}")
            if not np.all(np.isfinite(M)):
                row = int(np.flatnonzero(~np.all(np.isfinite(M), axis=1))[0])
                where = (f"state {row // A}, action {row % A}" if kind == "state_action"
                         else f"state {row}")
                raise ValueError(f"Expected finite features, got NaN or inf at {where}")
        if M.shape[1] < 1:
            raise ValueError("Expected at least one feature (d >= 1), got d = 0")
        self.kind = kind
        self.matrix = M
        self.dim = int(M.shape[1])

    def max_abs(self) -> tuple[float, int, int]:
        """``max |phi_k(s, a)|`` and the (row, feature) where it is reached (row ``s*A + a``
        for state-action features, ``s`` for state features)."""
        M = self.matrix
        if sp.issparse(M):
            coo = M.tocoo()
            if not coo.nnz:
                return 0.0, 0, 0
            k = int(np.argmax(np.abs(coo.data)))
            return float(abs(coo.data[k])), int(coo.row[k]), int(coo.col[k])
        if not M.size:
            return 0.0, 0, 0
        row, col = np.unravel_index(int(np.argmax(np.abs(M))), M.shape)
        return float(abs(M[row, col])), int(row), int(col)

    def where(self, row: int) -> str:
        """``"state s, action a"`` (or ``"state s"``) of a row of :attr:`matrix`."""
        if self.kind == "state_action":
            return f"state {row // self.n_actions}, action {row % self.n_actions}"
        return f"state {row}"

    def warn_if_badly_scaled(self, *, stacklevel: int = 3) -> None:
        """A :class:`FeatureScaleWarning` when ``max |phi|`` exceeds
        :data:`FEATURE_SCALE_LIMIT`, naming the value, where it occurs and a divisor."""
        import warnings

        big, row, col = self.max_abs()
        if big > FEATURE_SCALE_LIMIT:
            warnings.warn(
                f"features reach |phi| = {big:.3g} (feature {col} at {self.where(row)}); the "
                f"IRL optimisers are sized for features of order 1 (up to "
                f"{FEATURE_SCALE_LIMIT:g}), and at this scale they stop far from the optimum "
                f"(a much lower log-likelihood): normalise the features, e.g. divide them by "
                f"{big:.3g}", FeatureScaleWarning, stacklevel=stacklevel)

    def reward(self, theta: np.ndarray) -> np.ndarray:
        """``r(s, a) = theta^T phi(s, a)`` as ``(S, A)``."""
        r = np.asarray(self.matrix @ theta).ravel()
        if self.kind == "state":
            return np.repeat(r[:, None], self.n_actions, axis=1)
        return r.reshape(self.n_states, self.n_actions)

    def expectation(self, D: np.ndarray) -> np.ndarray:
        """``sum_{s,a} D(s, a) phi(s, a)`` (Eq. 3.37) for ``D`` ``(S, A)`` or ``(K, S, A)``."""
        D = np.asarray(D)
        lead = D.shape[:-2]
        flat = D.reshape(-1, self.n_states, self.n_actions)
        if self.kind == "state":
            X = flat.sum(axis=2)                      # (K, S)
        else:
            X = flat.reshape(flat.shape[0], -1)       # (K, S*A)
        out = np.asarray((self.matrix.T @ X.T)).T     # (K, d)
        return out.reshape(*lead, self.dim)

    def squared(self) -> "Features":
        """The element-wise squares ``phi_k(s, a)^2``, same kind and storage."""
        out = copy.copy(self)
        M = self.matrix
        out.matrix = M.multiply(M).tocsr() if sp.issparse(M) else M * M
        return out

    def per_pair(self) -> np.ndarray:
        """Dense ``(S*A, d)`` features (small models only)."""
        M = self.matrix.toarray() if sp.issparse(self.matrix) else self.matrix
        if self.kind == "state":
            M = np.repeat(M, self.n_actions, axis=0)
        return M


def _real_array(features: Any, S: int, A: int) -> np.ndarray:
    """Dense features as float64, refusing what a silent conversion would get wrong: complex
    numbers (the imaginary part would be dropped) and strings (``"1"`` would become 1.0)."""
    expected = f"a numeric array of shape ({S}, {A}, d) or ({S}, d)"
    try:
        raw = np.asarray(features)
    except (TypeError, ValueError):
        raise ValueError(f"Expected features as {expected}, got {type(features).__name__}"
                         ) from None
    kind = raw.dtype.kind
    if kind == "c":
        raise ValueError(f"Expected real-valued features, got complex numbers (dtype "
                         f"{raw.dtype}); pass the real part explicitly if that is meant")
    if kind in "USV":
        raise ValueError(f"Expected features as {expected}, got dtype {raw.dtype} "
                         f"({'strings' if kind in 'US' else 'raw bytes'})")
    try:
        F = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):  # an object array of non-numbers or a ragged list
        raise ValueError(f"Expected features as {expected}, got {type(features).__name__} "
                         f"with dtype {raw.dtype} that is not numeric") from None
    if kind == "O" and any(isinstance(x, (complex, np.complexfloating, str, bytes))
                           for x in raw.ravel()[:1000]):
        raise ValueError(f"Expected real-valued features, got complex numbers or strings in "
                         f"an object array")
    return F


@dataclass(frozen=True, eq=False)
class Demos:
    """Demonstrations packed into flat arrays (one entry per action step).

    Attributes:
        trajectories: the list of :class:`Trajectory`.
        n: number of demonstrations.
        lengths: ``(n,)`` number of actions of each demonstration.
        starts: ``(n,)`` first state of each demonstration.
        demo, step, state, action, next_state: ``(N,)`` over all steps.
        counts: CSR ``(n, S*A)``, undiscounted state-action counts per demonstration.
        log_dynamics: ``(n,)``, ``sum_t log P(s_{t+1} | s_t, a_t)``.
    """

    trajectories: list[Trajectory]
    n: int
    lengths: np.ndarray
    starts: np.ndarray
    demo: np.ndarray
    step: np.ndarray
    state: np.ndarray
    action: np.ndarray
    next_state: np.ndarray
    counts: sp.csr_matrix
    log_dynamics: np.ndarray


def pack_demos(demos: Any, model: Model) -> Demos:
    """Validate demonstrations against the MDP and pack them.

    Raises ValueError naming the demonstration index and step of a state or action out of
    range, of an action disabled in its state (``model.enabled``), or of a transition with
    probability 0 under the MDP.
    """
    trajs = as_trajectories(demos)
    S, A, P = model.n_states, model.n_actions, model.P
    n = len(trajs)
    lengths = np.array([len(t) for t in trajs], dtype=np.int64)
    for i, t in enumerate(trajs):
        check_in_range(i, t, S, A)
        check_enabled_actions(i, t, model.enabled)
    starts = np.array([int(t.states[0]) for t in trajs], dtype=np.int64)
    N = int(lengths.sum())
    demo = np.repeat(np.arange(n, dtype=np.int64), lengths)
    if N:
        step = np.concatenate([np.arange(L, dtype=np.int64) for L in lengths])
        state = np.concatenate([t.states[:-1] for t in trajs]).astype(np.int64)
        action = np.concatenate([t.actions for t in trajs]).astype(np.int64)
        next_state = np.concatenate([t.states[1:] for t in trajs]).astype(np.int64)
    else:
        step = state = action = next_state = np.zeros(0, dtype=np.int64)
    rows = state * A + action
    probs = np.asarray(P[rows, next_state]).ravel() if N else np.zeros(0)
    bad = np.flatnonzero(probs <= 0)
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"demonstration {int(demo[k])}, step {int(step[k])}: expected a possible "
                         f"move, got state {int(state[k])} --action {int(action[k])}--> state "
                         f"{int(next_state[k])}, which has probability 0 in the MDP")
    log_dyn = np.bincount(demo, weights=np.log(probs), minlength=n) if N else np.zeros(n)
    counts = sp.csr_matrix((np.ones(N), (demo, rows)), shape=(n, S * A))
    counts.sum_duplicates()
    return Demos(trajs, n, lengths, starts, demo, step, state, action, next_state, counts,
                 log_dyn)


def discounted_counts(d: Demos, gamma: float, n_sa: int, A: int) -> sp.csr_matrix:
    """CSR ``(n, S*A)``: ``sum_t gamma^t 1(s_t = s, a_t = a)`` per demonstration (Eq. 3.38)."""
    w = gamma ** d.step.astype(np.float64)
    m = sp.csr_matrix((w, (d.demo, d.state * A + d.action)), shape=(d.n, n_sa))
    m.sum_duplicates()
    return m


def check_responsibilities(responsibilities: Any, n: int) -> tuple[np.ndarray, bool]:
    """Responsibilities ``(n,)`` or ``(n, K)`` as ``(n, K)`` plus whether the input was 1-d."""
    if responsibilities is None:
        return np.ones((n, 1)), True
    b = as_float_array(responsibilities,
                       f"responsibilities as a numeric array of shape ({n},) or ({n}, K)")
    single = b.ndim == 1
    if single:
        b = b[:, None]
    if b.ndim != 2 or b.shape[0] != n:
        raise ValueError(f"Expected responsibilities of shape ({n},) or ({n}, K) (one row per "
                         f"demonstration), got shape {np.shape(responsibilities)}")
    bad = first_invalid_row(b)
    if bad is not None:
        i = bad[0]
        raise ValueError(f"demonstration {i}: expected non-negative finite responsibilities, "
                         f"got {b[i].tolist()}")
    return b, single


def log_policy(policy: np.ndarray) -> np.ndarray:
    """``log pi`` with zeros mapped to ``log(1e-300)`` (finite)."""
    return np.log(np.maximum(policy, LOG_FLOOR))
