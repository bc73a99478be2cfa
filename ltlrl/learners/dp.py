"""Dynamic programming on sparse MDPs (thesis Sec. 2.2, Eqs. 2.17-2.22; soft VI Sec. 3.4).

All functions take an MDP-like object (``n_states`` S, ``n_actions`` A, ``transitions`` CSR
``(S*A, S)`` with row ``s*A + a``, ``initial``), a reward of shape ``(S, A)`` or ``(S,)`` and an
optional boolean ``terminal`` mask ``(S,)``: after entering a terminal state there is no more
reward and no more value (``V(s) = Q(s, .) = 0`` for terminal ``s``). Expectations over next
states are sparse products ``P @ v`` reshaped to ``(S, A)``; nothing builds a dense
``(S, A, S)`` tensor.

- :func:`soft_value_iteration` -- Eqs. 3.1-3.3 with a temperature, in log-sum-exp form.
- :func:`value_iteration` -- Eq. 2.20 (Bellman optimality, Eq. 2.18/2.19).
- :func:`policy_evaluation` -- Eq. 2.17 solved exactly as one sparse linear system.
- :func:`policy_iteration` -- Eqs. 2.21/2.22 with exact evaluation.
- :func:`reachability_probability` / :func:`max_reachability_probability` -- the probability
  of reaching a target set before an avoid set (under a policy / maximised over policies); used
  for the exact success probability of a learned policy on a product MDP. Both are thin
  wrappers of the reachability engine :mod:`ltlrl.product.reachability` (the one checked
  against Storm), with the avoid set made absorbing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike

from ltlrl.product.contract import (MDPLike, Model, check_count, check_gamma, check_mdp,
                                    check_positive, mask_reward, policy_matrix, policy_operator,
                                    reward_array, state_array, terminal_mask)
from ltlrl.product.graph import (SparseGraph, attractor, enabled_actions, make_absorbing)
from ltlrl.product.reachability import evaluate_reachability, max_reachability

__all__ = ["SoftValueResult", "ValueResult", "PolicyValue", "MaxReachability", "ConvergenceError",
           "soft_value_iteration", "value_iteration", "policy_evaluation", "policy_iteration",
           "reachability_probability", "max_reachability_probability", "q_from_v"]


class ConvergenceError(RuntimeError):
    """An iterative method did not reach its tolerance within ``max_iter`` iterations."""


class _ValuesAlias:
    """``values``: the values ``v`` under the name the product stage uses
    (``Satisfaction.values``, ``ReachabilityResult.values``, :class:`MaxReachability`)."""

    v: np.ndarray

    @property
    def values(self) -> np.ndarray:
        """The same array as ``v``."""
        return self.v


@dataclass(frozen=True, eq=False)
class SoftValueResult(_ValuesAlias):
    """Result of :func:`soft_value_iteration`.

    Attributes:
        q: ``(S, A)`` soft Q-values, Eq. 3.3.
        v: ``(S,)`` soft values, Eq. 3.1/3.2 (0 on terminal states).
        policy: ``(S, A)`` maximum-entropy policy ``exp((Q - V) / temperature)``; rows sum to 1
            (uniform on terminal states).
        iterations: number of sweeps done.
    """

    q: np.ndarray
    v: np.ndarray
    policy: np.ndarray
    iterations: int


@dataclass(frozen=True, eq=False)
class ValueResult(_ValuesAlias):
    """Result of :func:`value_iteration` / :func:`policy_iteration`.

    Attributes:
        q: ``(S, A)`` optimal Q-values (Eq. 4.2 with ``V*``).
        v: ``(S,)`` optimal values ``V*`` (Eq. 2.18).
        policy: ``(S,)`` int, a greedy optimal action per state (Eq. 2.19; lowest index on ties).
        iterations: sweeps (value iteration) or improvement steps (policy iteration).
    """

    q: np.ndarray
    v: np.ndarray
    policy: np.ndarray
    iterations: int


@dataclass(frozen=True, eq=False)
class PolicyValue(_ValuesAlias):
    """Result of :func:`policy_evaluation`: ``v`` ``(S,)`` (Eq. 2.17) and ``q`` ``(S, A)``
    (Eq. 4.2) of the evaluated policy."""

    v: np.ndarray
    q: np.ndarray


class MaxReachability(NamedTuple):
    """Result of :func:`max_reachability_probability`, a ``(values, policy)`` tuple.

    Attributes:
        values: ``(S,)`` maximal probability of reaching the target before the avoid set.
        policy: ``(S,)`` int, a memoryless action per state attaining it (``0`` where every
            action is as good: target, avoid and ``Pmax = 0`` states).
    """

    values: np.ndarray
    policy: np.ndarray


def _backup(model: Model, r: np.ndarray, gamma: float, v: np.ndarray,
            terminal: np.ndarray) -> np.ndarray:
    """``Q(s, a) = r(s, a) + gamma * sum_s' P(s'|s, a) v(s')``, 0 on terminal states."""
    q = r + gamma * (model.P @ v).reshape(model.n_states, model.n_actions)
    q[terminal] = 0.0
    return q


def q_from_v(mdp: MDPLike, reward: ArrayLike, v: np.ndarray, *, gamma: float,
             terminal: ArrayLike | None = None) -> np.ndarray:
    """``Q(s, a) = r(s, a) + gamma * sum_s' P(s'|s, a) v(s')`` (Eq. 4.2), shape ``(S, A)``."""
    model = check_mdp(mdp)
    v = np.asarray(v, dtype=np.float64)
    if v.shape != (model.n_states,):
        raise ValueError(f"Expected values of shape ({model.n_states},), got {v.shape}")
    return _backup(model, reward_array(reward, model), check_gamma(gamma), v,
                   terminal_mask(terminal, model))


def _logsumexp_rows(x: np.ndarray) -> np.ndarray:
    m = x.max(axis=1)
    safe = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        return safe + np.log(np.exp(x - safe[:, None]).sum(axis=1))


def _check_some_action(r: np.ndarray, terminal: np.ndarray) -> None:
    dead = np.all(r == -np.inf, axis=1) & ~terminal
    if np.any(dead):
        s = int(np.flatnonzero(dead)[0])
        raise ValueError(f"Expected at least one action with a finite reward in every "
                         f"non-terminal state, got reward -inf for every action at state {s}")


@dataclass(frozen=True, eq=False)
class _Problem:
    """Checked inputs of :func:`soft_value_iteration` / :func:`value_iteration`."""

    model: Model
    r: np.ndarray
    terminal: np.ndarray
    gamma: float
    tol: float
    max_iter: int
    v0: np.ndarray


def _check_problem(mdp: MDPLike, reward: Any, gamma: Any, terminal: Any, tol: Any, max_iter: Any,
                   v0: Any) -> _Problem:
    model = check_mdp(mdp)
    r = mask_reward(reward_array(reward, model), model)   # disabled actions: forbidden
    term = terminal_mask(terminal, model)
    _check_some_action(r, term)
    if v0 is None:
        v = np.zeros(model.n_states)
    else:
        v = state_array(v0, model, "initial values v0")
        v[term] = 0.0
    return _Problem(model, r, term, check_gamma(gamma), check_positive(tol, "tol"),
                    check_count(max_iter, "max_iter"), v)


_ROUNDING = 8.0 * np.finfo(np.float64).eps


def _fixed_point(sweep: Any, v: np.ndarray, gamma: float, tol: float, max_iter: int,
                 what: str) -> tuple[np.ndarray, int]:
    """Iterate ``v <- sweep(v)`` from ``v`` until the values are within ``tol`` of the fixed point.

    ``sweep`` is a Bellman operator (hard or soft), a ``gamma``-contraction in the sup norm, so
    ``||v_n - v*|| <= gamma / (1 - gamma) * ||v_n - v_{n-1}||``: stopping when the right-hand
    side is below ``tol`` bounds the error of the returned ``v_n`` by ``tol`` (one subtraction and
    one reduction per sweep). With ``gamma = 1`` there is no such bound and the rule is
    ``||v_n - v_{n-1}|| < tol``. A change at the rounding level of the values
    (``<= 8 eps max|v|``, where float64 sweeps stall and cannot get closer) also stops: a
    ``tol`` below what float64 can resolve at the values' magnitude gets the closest values
    float64 allows instead of a :class:`ConvergenceError`. A non-finite change (diverging
    values) raises :class:`ConvergenceError` naming the state.
    """
    factor = gamma / (1.0 - gamma) if gamma < 1.0 else 1.0
    delta = np.inf
    for it in range(1, max_iter + 1):
        v_new = sweep(v)
        delta = float(np.max(np.abs(v_new - v)))
        if not np.isfinite(delta):
            bad = ~np.isfinite(v_new)
            s = int(np.flatnonzero(bad)[0]) if bad.any() else 0
            raise ConvergenceError(f"Expected finite values in {what}, got {v_new[s]} at state {s} "
                                   f"after {it} sweeps (gamma={gamma}: the values diverge)")
        v = v_new
        if factor * delta < tol or delta <= _ROUNDING * float(np.max(np.abs(v), initial=0.0)):
            return v, it
    raise ConvergenceError(f"Expected {what} to converge to tol={tol:g} within "
                           f"max_iter={max_iter} sweeps, got a last change of {delta:.3g} "
                           f"(gamma={gamma})")


def soft_value_iteration(mdp: MDPLike, reward: ArrayLike, *, gamma: float,
                         temperature: float = 1.0, terminal: ArrayLike | None = None,
                         tol: float = 1e-10,
                         max_iter: int = 100_000, v0: ArrayLike | None = None,
                         method: str = "auto") -> SoftValueResult:
    """Soft (maximum-entropy) value iteration, thesis Eqs. 3.1-3.3, with a temperature.

    Iterates ``V(s) <- tau * log sum_a exp(Q(s, a) / tau)`` with
    ``Q(s, a) = r(s, a) + gamma * sum_s' P(s'|s, a) V(s')`` (computed as the sparse product
    ``transitions @ V`` reshaped to ``(S, A)``), in log-sum-exp form (the row maximum is
    subtracted before exponentiating, so large rewards do not overflow). ``temperature=1`` is
    Eq. 3.1 exactly; as ``temperature -> 0`` the result tends to :func:`value_iteration`.
    A reward of ``-inf`` forbids an action.

    The soft Bellman operator is a ``gamma``-contraction in the sup norm, so iteration converges
    from any start: ``v0`` warm-starts it (e.g. with the values of a nearby reward, as the IRL
    algorithms do between gradient steps), which only changes the number of sweeps. It stops
    when ``gamma / (1 - gamma) * max |V_{n+1} - V_n| < tol``, which guarantees
    ``max |V - V*| < tol`` for the returned ``V`` (so a warm and a cold start agree to
    ``2 * tol``); with ``gamma = 1`` (terminal states needed) when ``max |V_{n+1} - V_n| < tol``.

    Sweeps cost ``~log(tol) / log(gamma)``, i.e. they grow like ``1 / (1 - gamma)``.
    ``method="newton"`` instead runs *soft policy iteration*, which is Newton's method on the
    soft Bellman equation: evaluate the softmax policy ``pi`` of the current values exactly,
    ``(I - gamma P_pi) V = sum_a pi(a|s) (r(s, a) - tau log pi(a|s))`` (one sparse LU
    solve), then take ``pi`` from the new values; it converges quadratically near the fixed
    point, in a handful of solves whatever ``gamma``. It stops by the same rule as the sweeps
    (one soft Bellman sweep ``W = B V`` of the evaluated values, returned when
    ``gamma / (1 - gamma) * max |W - V| < tol``), so the same ``tol`` guarantee holds;
    ``iterations`` then counts the linear solves. ``method="auto"`` (default) takes Newton for
    ``gamma >= NEWTON_MIN_GAMMA`` (below it the sweeps are cheap) when ``gamma < 1``, and the
    sweeps otherwise; ``method="sweeps"`` forces the sweeps.

    Args:
        mdp: MDP-like object (``n_states``, ``n_actions``, ``transitions``, ``initial``).
        reward: ``(S, A)`` or ``(S,)`` (broadcast over actions).
        gamma: discount in ``[0, 1]`` (with ``gamma = 1`` convergence needs terminal states
            and rewards that make the soft values finite).
        temperature: ``tau > 0``.
        terminal: optional boolean mask ``(S,)``; ``V = Q = 0`` there.
        tol: bound on the sup-norm error of ``V`` (see above).
        max_iter: maximal number of sweeps; :class:`ConvergenceError` if exceeded.
        v0: optional ``(S,)`` finite initial values (default zeros; ignored on terminal states).
        method: ``"auto"``, ``"sweeps"`` or ``"newton"`` (see above; ``"newton"`` needs
            ``gamma < 1``).

    Returns:
        :class:`SoftValueResult` with ``q (S, A)``, ``v (S,)``, ``policy (S, A)``
        (``pi(a|s) = exp((Q(s, a) - V(s)) / tau)``, rows sum to 1) and the number of sweeps
        (Newton: of linear solves).
    """
    pb = _check_problem(mdp, reward, gamma, terminal, tol, max_iter, v0)
    tau = check_positive(temperature, "temperature")
    if method not in ("auto", "sweeps", "newton"):
        raise ValueError(f"Expected method 'auto', 'sweeps' or 'newton', got {method!r}")
    if method == "newton" and pb.gamma >= 1.0:
        raise ValueError(f"Expected gamma < 1 for method='newton', got gamma={pb.gamma}")
    if method == "newton" or (method == "auto" and NEWTON_MIN_GAMMA <= pb.gamma < 1.0):
        return _soft_newton(pb, tau)
    return _soft_sweeps(pb, tau, pb.v0, 0)


def _soft_sweeps(pb: _Problem, tau: float, v0: np.ndarray, done: int) -> SoftValueResult:
    """Soft value iteration by sweeps from ``v0`` (see :func:`soft_value_iteration`);
    ``done`` is added to the reported iterations."""
    model, r, term, g = pb.model, pb.r, pb.terminal, pb.gamma
    S, A, P = model.n_states, model.n_actions, model.P
    r_tau = r / tau
    g_tau = g / tau
    live = ~term
    any_term = bool(term.any())

    def sweep(v: np.ndarray) -> np.ndarray:
        # logits Q / tau; every non-terminal row has a finite entry, so the row maximum is
        # finite and no guard is needed (terminal rows are overwritten below)
        z = r_tau + g_tau * (P @ v).reshape(S, A)
        m = z.max(axis=1)
        z -= m[:, None]
        np.exp(z, out=z)
        out = tau * (m + np.log(z.sum(axis=1)))
        if any_term:
            out[term] = 0.0
        return out

    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if any_term:
            r_tau = np.where(live[:, None], r_tau, 0.0)
        v, it = _fixed_point(sweep, v0, g, pb.tol, pb.max_iter,
                             f"soft value iteration (temperature={tau})")
    return _soft_result(model, r, g, v, term, tau, it + done)


#: ``soft_value_iteration(method="auto")`` uses soft policy iteration (Newton) from this
#: discount on: below it a sweep-based solve needs few enough sweeps to be cheaper.
NEWTON_MIN_GAMMA = 0.9
#: Soft policy iteration whose residual stops decreasing below this (relative to the values)
#: has reached the round-off of its linear solves and hands over to sweeps.
NEWTON_STALL = 1e-9


def _soft_policy(q: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """``(pi, V)`` of soft Q-values ``(S, A)``: ``V = tau lse(Q / tau)``, ``pi = exp((Q - V) /
    tau)`` (0 where ``Q = -inf``)."""
    logits = q / tau
    lse = _logsumexp_rows(logits)
    pi = np.exp(logits - lse[:, None])
    return pi, tau * lse


def _soft_newton(pb: _Problem, tau: float) -> SoftValueResult:
    """Soft policy iteration (Newton's method on the soft Bellman equation), see
    :func:`soft_value_iteration`."""
    model, r, term, g = pb.model, pb.r, pb.terminal, pb.gamma
    S, A, P = model.n_states, model.n_actions, model.P
    live = np.flatnonzero(~term)
    if live.size == 0:
        return _soft_result(model, r, g, np.zeros(S), term, tau, 0)
    factor = g / (1.0 - g)
    rows = np.repeat(np.arange(S), A)
    cols = np.arange(S * A)
    keep = np.zeros(S, dtype=bool)
    keep[live] = True
    v = pb.v0.copy()
    delta = previous = np.inf
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for it in range(1, pb.max_iter + 1):
            q = _backup(model, r, g, v, term)
            pi, _ = _soft_policy(q, tau)
            # rows summing to 1 to the last bit: with logits of size ~|V|, exp(logits - lse)
            # sums to 1 only up to eps * |V|, a bias the solve would amplify by 1 / (1 - gamma)
            pi /= pi.sum(axis=1, keepdims=True)
            pi[term] = 0.0
            # reward of the policy: sum_a pi (r - tau log pi), 0 for pi = 0 (also r = -inf)
            logpi = np.log(pi)
            r_pi = np.where(pi > 0, pi * (r - tau * logpi), 0.0).sum(axis=1)
            Pi = sp.csr_matrix((pi.ravel(), (rows, cols)), shape=(S, S * A))
            P_pi = (Pi @ P).tocsr()[live][:, live]
            system = (sp.identity(live.size, format="csc") - g * P_pi).tocsc()
            b = r_pi[live]
            try:
                lu = spla.splu(system)
            except RuntimeError as exc:  # a singular system cannot happen for gamma < 1
                raise ConvergenceError(f"soft policy iteration: the policy evaluation system "
                                       f"is singular ({exc})") from exc
            x = lu.solve(b)
            x += lu.solve(b - system @ x)   # one step of iterative refinement
            v_eval = np.zeros(S)
            v_eval[live] = x
            # one soft Bellman sweep of the evaluated values decides (same rule as sweeps)
            q = _backup(model, r, g, v_eval, term)
            _, w = _soft_policy(q, tau)
            w[term] = 0.0
            delta = float(np.max(np.abs(w - v_eval)))
            if not np.isfinite(delta):
                raise ConvergenceError(f"Expected finite values in soft policy iteration, got "
                                       f"a change of {delta} after {it} solves")
            v = w
            if factor * delta < pb.tol or \
                    delta <= _ROUNDING * float(np.max(np.abs(w), initial=0.0)):
                return _soft_result(model, r, g, v, term, tau, it)
            if delta >= previous and delta <= NEWTON_STALL * max(1.0, float(np.abs(w).max())):
                # Newton has reached the round-off of the solves (far from the fixed point the
                # residual may grow for a step, monotone values notwithstanding): finish with
                # sweeps, which from values this close take few and stop by the same rule
                return _soft_sweeps(pb, tau, v, it)
            previous = delta
    raise ConvergenceError(f"Expected soft policy iteration to converge to tol={pb.tol:g} "
                           f"within max_iter={pb.max_iter} solves, got a last change of "
                           f"{delta:.3g} (gamma={g})")


def _soft_result(model: Model, r: np.ndarray, g: float, v: np.ndarray, term: np.ndarray,
                 tau: float, it: int) -> SoftValueResult:
    q = _backup(model, r, g, v, term)
    logits = q / tau
    logits[term] = 0.0
    lse = _logsumexp_rows(logits)
    policy = np.exp(logits - lse[:, None])
    policy /= policy.sum(axis=1, keepdims=True)
    return SoftValueResult(q=q, v=v, policy=policy, iterations=it)


def value_iteration(mdp: MDPLike, reward: ArrayLike, *, gamma: float,
                    terminal: ArrayLike | None = None,
                    tol: float = 1e-10, max_iter: int = 100_000,
                    v0: ArrayLike | None = None) -> ValueResult:
    """Value iteration, Eq. 2.20: ``V <- max_a [r(s, a) + gamma * sum_s' P(s'|s, a) V(s')]``.

    Starts from ``v0`` (default ``V = 0``; any finite start converges, the Bellman operator
    being a ``gamma``-contraction) and stops when
    ``gamma / (1 - gamma) * max |V_{n+1} - V_n| < tol``, so the returned values are within
    ``tol`` of ``V*`` (``gamma = 1``: when ``max |V_{n+1} - V_n| < tol``). Shapes and
    arguments as in :func:`soft_value_iteration`; the policy is greedy w.r.t. the final Q
    (Eq. 2.19).
    """
    pb = _check_problem(mdp, reward, gamma, terminal, tol, max_iter, v0)
    model, r, term, g = pb.model, pb.r, pb.terminal, pb.gamma

    def sweep(v: np.ndarray) -> np.ndarray:
        return _backup(model, r, g, v, term).max(axis=1)

    v, it = _fixed_point(sweep, pb.v0, g, pb.tol, pb.max_iter, "value iteration")
    q = _backup(model, r, g, v, term)
    return ValueResult(q=q, v=v, policy=q.argmax(axis=1), iterations=it)


def _can_reach(M: sp.csr_matrix, target: np.ndarray) -> np.ndarray:
    """Boolean mask of the states with a path (edges ``M[s, s'] > 0``) to a ``target`` state
    (the backward search :func:`ltlrl.product.graph.attractor` on the chain ``M``)."""
    return attractor(SparseGraph.from_transitions(M, 1), np.asarray(target, dtype=bool))[0]


def _chain(model: Model, pi: np.ndarray) -> sp.csr_matrix:
    """The Markov chain ``P_pi`` ``(S, S)`` of a stochastic policy ``(S, A)``."""
    return (policy_operator(pi, model) @ model.P).tocsr()


def policy_evaluation(mdp: MDPLike, policy: ArrayLike, reward: ArrayLike, *, gamma: float,
                      terminal: ArrayLike | None = None) -> PolicyValue:
    """Exact policy evaluation: solve Eq. 2.17 as one sparse linear system.

    ``(I - gamma * P_pi) V = r_pi`` with ``P_pi[s, s'] = sum_a pi(a|s) P(s'|s, a)`` and
    ``r_pi(s) = sum_a pi(a|s) r(s, a)``; rows of terminal states are ``V(s) = 0``. Solved with a
    sparse LU factorisation (SuperLU).

    Args:
        policy: ``(S,)`` integer actions or ``(S, A)`` probabilities.
        reward, gamma, terminal: as in :func:`soft_value_iteration`. With ``gamma = 1`` every
            state must reach a terminal state with positive probability under the policy
            (otherwise the value is undefined and a ValueError names such a state).

    Returns:
        :class:`PolicyValue` with ``v (S,)`` and ``q (S, A)``.
    """
    model = check_mdp(mdp)
    pi = policy_matrix(policy, model)
    r = reward_array(reward, model)
    term = terminal_mask(terminal, model)
    g = check_gamma(gamma)
    S = model.n_states
    with np.errstate(invalid="ignore"):
        r_pi = np.where(pi > 0, pi * r, 0.0).sum(axis=1)
    if np.any(np.isinf(r_pi) & ~term):
        s = int(np.flatnonzero(np.isinf(r_pi) & ~term)[0])
        raise ValueError(f"Expected the policy to give probability 0 to actions with reward -inf, "
                         f"got a forbidden action with positive probability at state {s}")
    r_pi[term] = 0.0
    P_pi = _chain(model, pi)
    keep = sp.diags((~term).astype(np.float64))
    P_pi = (keep @ P_pi).tocsr()
    if g >= 1.0:
        ok = _can_reach(P_pi, term)
        if not ok.all():
            s = int(np.flatnonzero(~ok)[0])
            raise ValueError(f"Expected every state to reach a terminal state under the policy "
                             f"when gamma = 1, got state {s} that never does (use gamma < 1 or "
                             f"add terminal states)")
    M = (sp.identity(S, format="csc") - g * P_pi).tocsc()
    v = spla.spsolve(M, r_pi) if S > 1 else np.array([r_pi[0] / M[0, 0]])
    v = np.asarray(v, dtype=np.float64).reshape(S)
    if not np.all(np.isfinite(v)):
        raise ValueError("Expected a non-singular policy-evaluation system, got a singular one "
                         f"(gamma={g})")
    v[term] = 0.0
    return PolicyValue(v=v, q=_backup(model, r, g, v, term))


def policy_iteration(mdp: MDPLike, reward: ArrayLike, *, gamma: float,
                     terminal: ArrayLike | None = None, initial_policy: ArrayLike | None = None,
                     max_iter: int = 10_000) -> ValueResult:
    """Policy iteration: exact evaluation (Eq. 2.17/2.21) and greedy improvement (Eq. 2.22).

    The policy only switches action where the improvement exceeds ``1e-12 * (1 + |Q|)``, so it
    terminates (no cycling between equally good actions); it stops when no state changes.
    With ``gamma = 1`` the initial policy must reach a terminal state from every state.

    Returns:
        :class:`ValueResult` with exact ``v``, ``q``, ``policy (S,)`` and the number of
        improvement steps.
    """
    model = check_mdp(mdp)
    r = mask_reward(reward_array(reward, model), model)   # disabled actions: forbidden
    term = terminal_mask(terminal, model)
    g = check_gamma(gamma)
    max_iter = check_count(max_iter, "max_iter")
    _check_some_action(r, term)
    S = model.n_states
    if initial_policy is None:
        pol = r.argmax(axis=1)
    else:
        pol = policy_matrix(initial_policy, model).argmax(axis=1)
    for it in range(1, max_iter + 1):
        ev = policy_evaluation(model, pol, r, gamma=g, terminal=term)
        q = ev.q
        best = q.argmax(axis=1)
        cur = q[np.arange(S), pol]
        better = q[np.arange(S), best] > cur + 1e-12 * (1.0 + np.abs(cur))
        if not better.any():
            return ValueResult(q=q, v=ev.v, policy=pol, iterations=it)
        pol = np.where(better, best, pol)
    raise ConvergenceError(f"Expected policy iteration to converge within max_iter={max_iter} "
                           f"improvement steps, got a policy still changing")


def reachability_probability(mdp: MDPLike, policy: ArrayLike, target: ArrayLike, *,
                             avoid: ArrayLike | None = None) -> np.ndarray:
    """Probability, per start state, of reaching ``target`` before ``avoid`` under ``policy``.

    Exact: the Markov chain ``P_pi`` of the policy, with the ``avoid`` states made absorbing,
    is solved by :func:`ltlrl.product.reachability.evaluate_reachability` (the engine checked
    against Storm): states that cannot reach ``target`` in its graph get 0, the others solve
    ``x = P_pi x`` with ``x = 1`` on ``target`` and ``x = 0`` on ``avoid`` (a non-singular
    sparse system once those states are removed). ``target`` wins where both masks hold. This
    is the success probability of a policy on a product MDP with ``target = accepting`` and
    ``avoid = rejecting | violating``.

    Args:
        policy: ``(S,)`` integer actions or ``(S, A)`` probabilities.
        target, avoid: boolean masks ``(S,)`` (or index lists).

    Returns:
        ``(S,)`` float array of probabilities in ``[0, 1]``.
    """
    model = check_mdp(mdp)
    pi = policy_matrix(policy, model)
    tgt = terminal_mask(target, model)
    avd = terminal_mask(avoid, model) & ~tgt
    chain = make_absorbing(_chain(model, pi), 1, avd)
    graph = SparseGraph.from_transitions(chain, 1)
    x = evaluate_reachability(graph, np.zeros(model.n_states, dtype=np.int64), tgt)
    return np.clip(x, 0.0, 1.0)


def max_reachability_probability(mdp: MDPLike, target: ArrayLike, *,
                                 avoid: ArrayLike | None = None,
                                 tol: float = 1e-12,
                                 max_iter: int = 1_000_000) -> MaxReachability:
    """Maximal probability of reaching ``target`` before ``avoid`` (over all policies).

    Solved by :func:`ltlrl.product.reachability.max_reachability` (Prob0/Prob1 graph
    precomputation, then exact policy iteration; the engine of
    :func:`~ltlrl.product.max_satisfaction`, checked against Storm) on the MDP with the
    ``avoid`` states made absorbing. ``target`` wins where both masks hold.

    Args:
        target, avoid: boolean masks ``(S,)`` (or index lists).
        tol: kept for compatibility (the values of an earlier value-iteration solver were
            within ``tol``); the engine is exact up to the round-off of its linear solves.
        max_iter: at most this many policy evaluations per batch of the engine.

    Returns:
        :class:`MaxReachability` ``(values (S,), policy (S,))``, a tuple: the maximal
        probabilities and a memoryless policy attaining them from every state (it moves
        towards ``target``: no optimal-looking self-loops). On an MDP with an enabled-action
        mask the policy picks enabled actions only.
    """
    model = check_mdp(mdp)
    tgt = terminal_mask(target, model)
    avd = terminal_mask(avoid, model) & ~tgt
    max_iter = check_count(max_iter, "max_iter")
    graph = SparseGraph.from_transitions(make_absorbing(model.P, model.n_actions, avd),
                                         model.n_actions)
    res = max_reachability(graph, tgt, max_iter=max_iter)
    # a disabled action's row copies the first enabled one (check_mdp): map it back
    pol = enabled_actions(res.policy, model.enabled)
    return MaxReachability(res.values, pol)
