"""The MDP contract: what the algorithms of ltlrl accept as an MDP, and its input checks.

Every planner and learner downstream of :mod:`ltlrl.product` (``ltlrl.shaping``,
``ltlrl.learners``, ``ltlrl.irl``) accepts any *MDP-like* object, described by the
:class:`MDPLike` protocol:

``n_states``  ``S``, a positive int;
``n_actions`` ``A``, a positive int;
``transitions`` a scipy.sparse matrix of shape ``(S*A, S)`` whose row ``s*A + a`` is the
    distribution ``P(. | s, a)`` (thesis Sec. 2.1);
``initial``   the initial state (an int) or an initial distribution ``(S,)``;
``enabled``   (optional) a bool ``(S, A)`` enabled-action mask, ``None`` or absent when every
    action is enabled.

:class:`~ltlrl.product.LabelledMDP` and :class:`~ltlrl.product.ProductMDP` satisfy it, and so
do a plain ``types.SimpleNamespace`` with those attributes and the checked :class:`Model`
itself. :class:`ProductLike` adds the masks of a product MDP that the task rewards read
(``accepting``, ``rejecting``; optionally ``violating``).

:func:`check_mdp` validates such an object once and returns its arrays as a :class:`Model`
(canonical CSR ``P``, initial distribution, enabled mask). The other validators turn the
per-call arguments into checked arrays: :func:`reward_array` (``(S,)`` or ``(S, A)`` ->
``(S, A)``), :func:`terminal_mask`, :func:`state_array`, :func:`policy_matrix`,
:func:`check_gamma`, :func:`check_positive`, :func:`check_count` and :func:`as_generator`
(seeds). Bad input raises :class:`ValueError` worded "Expected X, got Y", naming the state and
action where it is wrong.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp

from ltlrl.product.graph import mask_choices
from ltlrl.product.mdp import check_enabled, check_transition_probabilities

__all__ = ["MDPLike", "ProductLike", "Model", "SeedLike", "ROW_SUM_TOLERANCE", "check_mdp",
           "initial_distribution", "as_generator", "check_gamma", "check_positive",
           "check_count", "reward_array", "terminal_mask", "state_array", "policy_matrix",
           "policy_operator", "mask_reward", "masked_probabilities", "as_float_array",
           "first_invalid_row"]

#: Tolerance on the row sums of ``P`` accepted by :func:`check_mdp`.
ROW_SUM_TOLERANCE = 1e-8

#: What a ``seed`` argument accepts (see :func:`as_generator`).
SeedLike = int | np.random.Generator | np.random.SeedSequence | None


@runtime_checkable
class MDPLike(Protocol):
    """An MDP as the algorithms read it (see the module docstring for the layout).

    ``isinstance(x, MDPLike)`` checks that the four attributes exist; :func:`check_mdp` checks
    their values. An optional ``enabled`` attribute (bool ``(S, A)`` or ``None``) restricts
    the actions; a protocol cannot express an optional attribute, so it is not listed here.
    """

    @property
    def n_states(self) -> int: ...

    @property
    def n_actions(self) -> int: ...

    @property
    def transitions(self) -> sp.spmatrix: ...

    @property
    def initial(self) -> Any: ...


@runtime_checkable
class ProductLike(MDPLike, Protocol):
    """A product MDP as the task rewards read it: an :class:`MDPLike` with the bool ``(S,)``
    masks ``accepting`` (the task is satisfied) and ``rejecting`` (it can no longer be), and
    optionally ``violating`` (entered by a step that violates the task; with
    ``compose(violation="sink")`` the same as ``rejecting``). :class:`~ltlrl.product.ProductMDP`
    satisfies it."""

    @property
    def accepting(self) -> np.ndarray: ...

    @property
    def rejecting(self) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class Model:
    """The arrays of an MDP-like object, checked once (itself :class:`MDPLike`).

    Attributes:
        n_states: ``S``.
        n_actions: ``A``.
        P: CSR ``(S*A, S)`` float64 with sorted indices and no explicit zeros.
        initial: ``(S,)`` initial distribution.
        enabled: bool ``(S, A)`` enabled-action mask of the MDP (``mdp.enabled``), or
            ``None`` when every action is enabled. ``P``'s rows of disabled actions are
            copies of the state's first enabled action (``ltlrl.product.graph.mask_choices``),
            so a max over actions is right even where the mask is not looked at; learners
            never sample a disabled action and DP gives them reward ``-inf``.
    """

    n_states: int
    n_actions: int
    P: sp.csr_matrix
    initial: np.ndarray
    enabled: np.ndarray | None = None

    @property
    def transitions(self) -> sp.csr_matrix:
        """``P`` (the name of :class:`MDPLike`)."""
        return self.P


def as_generator(seed: SeedLike) -> np.random.Generator:
    """``np.random.default_rng(seed)``, with a clear error for anything else."""
    if isinstance(seed, (bool, np.bool_)):
        raise ValueError(f"Expected an int, a numpy Generator or a SeedSequence as seed, got {seed!r}")
    if seed is None or isinstance(seed, (int, np.integer, np.random.Generator,
                                         np.random.SeedSequence)):
        return np.random.default_rng(seed)
    raise ValueError("Expected an int, a numpy Generator or a SeedSequence as seed, "
                     f"got {type(seed).__name__}")


def _int_attr(mdp: Any, name: str) -> int:
    if not hasattr(mdp, name):
        raise ValueError(f"Expected an MDP-like object with attribute {name!r} "
                         f"(n_states, n_actions, transitions, initial), got {type(mdp).__name__}")
    value = getattr(mdp, name)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"Expected a positive integer mdp.{name}, got {value!r}")
    return int(value)


def initial_distribution(initial: Any, n_states: int) -> np.ndarray:
    """An initial state (int) or distribution (array ``(S,)``) as a distribution ``(S,)``."""
    if isinstance(initial, (int, np.integer)) and not isinstance(initial, (bool, np.bool_)):
        if not 0 <= int(initial) < n_states:
            raise ValueError(f"Expected an initial state in [0, {n_states}), got {int(initial)}")
        d = np.zeros(n_states)
        d[int(initial)] = 1.0
        return d
    d = np.asarray(initial, dtype=np.float64)
    if d.shape != (n_states,):
        raise ValueError(f"Expected an initial state (int) or a distribution of shape ({n_states},), "
                         f"got {initial!r}")
    if not np.all(np.isfinite(d)) or np.any(d < 0) or abs(d.sum() - 1.0) > ROW_SUM_TOLERANCE:
        raise ValueError(f"Expected a non-negative initial distribution summing to 1, got sum "
                         f"{d.sum():.12g}")
    return d


def check_mdp(mdp: MDPLike) -> Model:
    """Validate an MDP-like object and return its arrays (:class:`Model`).

    Raises ValueError naming the state and action of a row that is not a distribution. A
    :class:`Model` is returned as it is (it was checked when it was made).
    """
    if isinstance(mdp, Model):
        return mdp
    S = _int_attr(mdp, "n_states")
    A = _int_attr(mdp, "n_actions")
    if not hasattr(mdp, "transitions"):
        raise ValueError(f"Expected an MDP-like object with attribute 'transitions', "
                         f"got {type(mdp).__name__}")
    T = mdp.transitions
    if not sp.issparse(T):
        raise ValueError("Expected mdp.transitions to be a scipy.sparse matrix of shape "
                         f"({S * A}, {S}), got {type(T).__name__}")
    if T.shape != (S * A, S):
        raise ValueError(f"Expected mdp.transitions of shape (S*A, S) = ({S * A}, {S}), "
                         f"got {T.shape}")
    P = T if (sp.isspmatrix_csr(T) and T.dtype == np.float64) else sp.csr_matrix(T, dtype=np.float64)
    if not P.has_canonical_format or (P.data.size and np.any(P.data == 0)):
        P = P.copy()
        P.sum_duplicates()
        P.eliminate_zeros()
        P.sort_indices()
    check_transition_probabilities(P, A, tolerance=ROW_SUM_TOLERANCE)
    if not hasattr(mdp, "initial"):
        raise ValueError(f"Expected an MDP-like object with attribute 'initial', "
                         f"got {type(mdp).__name__}")
    enabled = check_enabled(getattr(mdp, "enabled", None), S, A)
    if enabled is not None:
        P = mask_choices(P, A, enabled)
    return Model(S, A, P, initial_distribution(mdp.initial, S), enabled)


def mask_reward(r: np.ndarray, model: Model) -> np.ndarray:
    """``r`` ``(S, A)`` with ``-inf`` on the disabled actions of ``model`` (forbidden)."""
    if model.enabled is None:
        return r
    return np.where(model.enabled, r, -np.inf)


def masked_probabilities(pi: np.ndarray, model: Model) -> np.ndarray:
    """Action probabilities ``(S, A)`` restricted to the enabled actions and renormalised
    (uniform over the enabled actions of a state with no mass on them)."""
    if model.enabled is None:
        return pi
    out = np.where(model.enabled, pi, 0.0)
    sums = out.sum(axis=1, keepdims=True)
    uniform = model.enabled / model.enabled.sum(axis=1, keepdims=True)
    return np.where(sums > 0, out / np.where(sums > 0, sums, 1.0), uniform)


def as_float_array(x: Any, expected: str, *, copy: bool = False) -> np.ndarray:
    """``x`` as a float64 array (a new one with ``copy=True``), or ``ValueError("Expected
    {expected}, got {type}")`` for what numpy cannot convert (``None`` included)."""
    try:
        return np.array(x, dtype=np.float64) if copy else np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"Expected {expected}, got {type(x).__name__}") from None


def first_invalid_row(x: np.ndarray, n_lead: int = 1) -> tuple[int, ...] | None:
    """The index (over the first ``n_lead`` axes) of the first row of ``x`` with a negative or
    non-finite entry, ``None`` when every entry is finite and ``>= 0`` (probabilities,
    weights)."""
    ok = np.isfinite(x) & (x >= 0)
    if ok.all():
        return None
    bad = ~ok.reshape(x.shape[:n_lead] + (-1,)).all(axis=-1)
    return tuple(int(i) for i in np.argwhere(bad)[0])


def reward_array(reward: Any, model: MDPLike, name: str = "reward") -> np.ndarray:
    """A reward ``(S,)`` or ``(S, A)`` as a float ``(S, A)`` array (a new array)."""
    S, A = model.n_states, model.n_actions
    r = as_float_array(reward, f"{name} as a numeric array of shape ({S}, {A}) or ({S},)",
                       copy=True)
    if r.shape == (S,):
        r = np.repeat(r[:, None], A, axis=1)
    elif r.shape != (S, A):
        raise ValueError(f"Expected {name} of shape ({S}, {A}) or ({S},), got shape {r.shape}")
    if np.any(np.isnan(r)) or np.any(r == np.inf):
        s, a = map(int, np.argwhere(np.isnan(r) | (r == np.inf))[0])
        raise ValueError(f"Expected finite {name} (or -inf to forbid an action), got "
                         f"{r[s, a]} at state {s}, action {a}")
    return r


def terminal_mask(terminal: Any, model: MDPLike) -> np.ndarray:
    """``None`` or a boolean mask / index list as a boolean ``(S,)`` array."""
    S = model.n_states
    if terminal is None:
        return np.zeros(S, dtype=bool)
    t = np.asarray(terminal)
    if t.dtype == bool:
        if t.shape != (S,):
            raise ValueError(f"Expected a boolean terminal mask of shape ({S},), got shape {t.shape}")
        return t.copy()
    if t.ndim == 1 and (t.size == 0 or np.issubdtype(t.dtype, np.integer)):
        if t.size and (t.min() < 0 or t.max() >= S):
            raise ValueError(f"Expected terminal state indices in [0, {S}), got {t.min()}..{t.max()}")
        m = np.zeros(S, dtype=bool)
        m[t] = True
        return m
    raise ValueError(f"Expected terminal as a boolean mask of shape ({S},) or a list of state "
                     f"indices, got {terminal!r}")


def state_array(x: Any, model: MDPLike, name: str) -> np.ndarray:
    """One finite float per state: ``x`` as a new ``(S,)`` array (e.g. initial values)."""
    S = model.n_states
    arr = as_float_array(x, f"{name} as a float array of shape ({S},)", copy=True)
    if arr.shape != (S,):
        raise ValueError(f"Expected {name} of shape ({S},) (one value per state), "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        s = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ValueError(f"Expected finite {name}, got {arr[s]} at state {s}")
    return arr


def check_gamma(gamma: Any, *, allow_one: bool = True, allow_zero: bool = True) -> float:
    """A discount factor in ``[0, 1]`` (``allow_one=False``: ``< 1``; ``allow_zero=False``:
    ``> 0``)."""
    lo, hi = ("[" if allow_zero else "("), ("]" if allow_one else ")")
    rng = f"{lo}0, 1{hi}"
    if isinstance(gamma, (bool, np.bool_)) or not isinstance(gamma, (int, float, np.floating,
                                                                      np.integer)):
        raise ValueError(f"Expected gamma in {rng} (a discount factor), got {gamma!r}")
    g = float(gamma)
    lower_ok = 0.0 <= g if allow_zero else 0.0 < g
    upper_ok = g <= 1.0 if allow_one else g < 1.0
    if not (lower_ok and upper_ok):
        raise ValueError(f"Expected gamma in {rng} (a discount factor), got {g}")
    return g


def check_positive(value: Any, name: str, *, allow_zero: bool = False) -> float:
    """A finite number ``> 0`` (``allow_zero=True``: ``>= 0``)."""
    kind = "non-negative" if allow_zero else "positive"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.floating,
                                                                      np.integer)):
        raise ValueError(f"Expected a {kind} number for {name}, got {value!r}")
    v = float(value)
    if not ((v >= 0 if allow_zero else v > 0) and np.isfinite(v)):
        raise ValueError(f"Expected a {kind} number for {name}, got {v}")
    return v


def check_count(value: Any, name: str, *, minimum: int = 1) -> int:
    """An int ``>= minimum`` (``bool`` and floats such as ``3.0`` are refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"Expected an integer {name} >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"Expected an integer {name} >= {minimum}, got {value}")
    return int(value)


def policy_matrix(policy: Any, model: Model) -> np.ndarray:
    """A policy as a row-stochastic ``(S, A)`` array.

    Accepts ``(S,)`` integer actions (deterministic) or ``(S, A)`` probabilities.
    """
    S, A = model.n_states, model.n_actions
    p = np.asarray(policy)
    if p.shape == (S,) and (np.issubdtype(p.dtype, np.integer)):
        if p.size and (p.min() < 0 or p.max() >= A):
            s = int(np.flatnonzero((p < 0) | (p >= A))[0])
            raise ValueError(f"Expected actions in [0, {A}), got {int(p[s])} at state {s}")
        out = np.zeros((S, A))
        out[np.arange(S), p] = 1.0
        _check_policy_enabled(out, model)
        return out
    if p.shape != (S, A):
        raise ValueError(f"Expected a policy of shape ({S},) (integer actions) or ({S}, {A}) "
                         f"(probabilities), got shape {p.shape} with dtype {p.dtype}")
    p = p.astype(np.float64)
    bad = first_invalid_row(p)
    if bad is not None:
        s = bad[0]
        raise ValueError(f"Expected non-negative finite policy probabilities, got {p[s].tolist()} "
                         f"at state {s}")
    sums = p.sum(axis=1)
    wrong = np.flatnonzero(np.abs(sums - 1.0) > 1e-6)
    if wrong.size:
        raise ValueError(f"Expected policy probabilities to sum to 1 in every state, got "
                         f"{sums[wrong[0]]:.9g} at state {int(wrong[0])}")
    p = p / sums[:, None]
    _check_policy_enabled(p, model)
    return p


def _check_policy_enabled(p: np.ndarray, model: Model) -> None:
    if model.enabled is None:
        return
    bad = np.argwhere((p > 0) & ~model.enabled)
    if bad.size:
        s, a = map(int, bad[0])
        raise ValueError(f"Expected a policy over the enabled actions only, got probability "
                         f"{p[s, a]:.6g} for the disabled action {a} at state {s}")


def policy_operator(pi: np.ndarray, model: Model) -> sp.csr_matrix:
    """The sparse ``(S, S*A)`` matrix ``Pi`` with ``Pi[s, s*A + a] = pi(a|s)``."""
    S, A = model.n_states, model.n_actions
    rows = np.repeat(np.arange(S), A)
    cols = np.arange(S * A)
    return sp.csr_matrix((pi.ravel(), (rows, cols)), shape=(S, S * A))
