"""Labelled Markov decision processes (thesis Sec. 2.1 MDPs, Sec. 2.5 labelling function L).

A :class:`LabelledMDP` is a finite MDP ``(S, A, P, s0)`` with every action enabled in every
state, together with a labelling ``L: S -> 2^AP`` that says which atomic propositions hold in
each state. Transition probabilities are stored as one scipy.sparse CSR matrix of shape
``(S*A, S)``: row ``s*A + a`` is the distribution ``P(. | s, a)``.

Constructors:

- :meth:`LabelledMDP.from_dense` -- ``P`` of shape ``(S, A, S)`` (small models, tests);
- :meth:`LabelledMDP.from_sparse` -- ``P`` a scipy.sparse ``(S*A, S)`` matrix;
- :meth:`LabelledMDP.from_gymnasium` -- environments exposing their model as
  ``env.unwrapped.P[s][a] = [(prob, next_state, reward, done), ...]`` (FrozenLake,
  CliffWalking, Taxi).

Every constructor validates its input and raises :class:`ValueError` naming what is wrong and
where (the state and action of a row that does not sum to one, with the sum).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp

__all__ = ["LabelledMDP", "PROBABILITY_TOLERANCE", "check_transition_probabilities"]

#: Absolute tolerance on ``|sum_s' P(s'|s,a) - 1|`` accepted by the validation.
PROBABILITY_TOLERANCE = 1e-9


def check_transition_probabilities(P: sp.csr_matrix, n_actions: int, *,
                                   tolerance: float = PROBABILITY_TOLERANCE) -> None:
    """Raise a ``ValueError`` naming ``(s, a)`` unless every row of ``P`` is a distribution.

    Args:
        P: CSR ``(S*A, S)``, row ``s*A + a``, in canonical format.
        n_actions: ``A``.
        tolerance: accepted ``|sum_s' P(s'|s,a) - 1|``.
    """
    data = P.data
    if data.size and not np.all(np.isfinite(data)):
        k = int(np.flatnonzero(~np.isfinite(data))[0])
        row = int(np.searchsorted(P.indptr, k, side="right") - 1)
        s, a = divmod(row, n_actions)
        raise ValueError(f"Expected finite probabilities, got P({int(P.indices[k])} | s={s}, "
                         f"a={a}) = {data[k]}")
    if data.size and np.any(data < 0):
        k = int(np.flatnonzero(data < 0)[0])
        row = int(np.searchsorted(P.indptr, k, side="right") - 1)
        s, a = divmod(row, n_actions)
        raise ValueError(f"Expected non-negative probabilities, got P({int(P.indices[k])} | "
                         f"s={s}, a={a}) = {data[k]}")
    sums = np.asarray(P.sum(axis=1)).ravel()
    bad = np.flatnonzero(np.abs(sums - 1.0) > tolerance)
    if bad.size:
        s, a = divmod(int(bad[0]), n_actions)
        more = f" ({bad.size - 1} more rows are wrong)" if bad.size > 1 else ""
        raise ValueError(f"Expected the probabilities of row (s={s}, a={a}) to sum to 1, got "
                         f"sum {sums[bad[0]]:.12g}{more}")


def _collect(value: Any, convert: Callable[[Any], Any], expected: str, *,
             string_hint: str = "") -> Any:
    """``convert(value)`` for an iterable ``value``; a ``ValueError`` "Expected {expected},
    got ..." for a bare string (which would otherwise be split into characters) or for what
    ``convert`` refuses with a ``TypeError``."""
    if isinstance(value, (str, bytes)):
        raise ValueError(f"Expected {expected}, got the string {value!r}{string_hint}")
    try:
        return convert(value)
    except TypeError:
        raise ValueError(f"Expected {expected}, got {type(value).__name__}") from None


def _entry(container: Any, key: Any, missing: str) -> Any:
    """``container[key]``, or ``ValueError(missing)`` when it has no such entry."""
    try:
        return container[key]
    except (KeyError, IndexError, TypeError):
        raise ValueError(missing) from None


def as_atom_set(value: Any, where: str) -> frozenset[str]:
    """``value`` (an iterable of atom names) as a frozenset, or a ``ValueError`` naming ``where``.

    A bare string is refused (``"ab"`` would otherwise become the atoms ``a`` and ``b``).
    """
    atoms = _collect(value, frozenset, f"an iterable of atom names for {where}",
                     string_hint=f" (write {{{value!r}}} for a single atom)")
    for a in atoms:
        if not isinstance(a, str) or not a:
            raise ValueError(f"Expected non-empty strings as atom names in {where}, got {a!r}")
    return atoms


def check_enabled(enabled: Any, n_states: int, n_actions: int) -> np.ndarray | None:
    """An enabled-action mask checked: bool ``(S, A)`` (read-only) with an enabled action in
    every state, or ``None`` for ``None`` or a mask that enables everything."""
    if enabled is None:
        return None
    mask = np.array(enabled)
    if mask.shape != (n_states, n_actions) or mask.dtype != np.bool_:
        raise ValueError(f"Expected an enabled-action mask of booleans with shape ({n_states}, "
                         f"{n_actions}), got {mask.dtype} of shape {mask.shape}")
    none = np.flatnonzero(~mask.any(axis=1))
    if none.size:
        raise ValueError(f"Expected at least one enabled action in every state, got none at "
                         f"state {int(none[0])}")
    if mask.all():
        return None
    return _readonly(mask)


def _labels_tuple(labels: Sequence[Iterable[str]], n_states: int) -> tuple[frozenset[str], ...]:
    labels = _collect(labels, list,
                      f"a sequence of {n_states} iterables of atom names for labels")
    if len(labels) != n_states:
        raise ValueError(f"Expected labels for {n_states} states, got {len(labels)} labels")
    out = []
    checked: set[frozenset[str]] = set()
    for s, lab in enumerate(labels):
        if type(lab) is frozenset and lab in checked:
            out.append(lab)
            continue
        fs = as_atom_set(lab, f"labels[{s}]")
        checked.add(fs)
        out.append(fs)
    return tuple(out)


def _names_tuple(names: Sequence[Any] | None, n: int, what: str) -> tuple[str, ...] | None:
    if names is None:
        return None
    names = _collect(names, lambda v: tuple(str(x) for x in v), f"a sequence of {n} {what}")
    if len(names) != n:
        raise ValueError(f"Expected {n} {what}, got {len(names)}")
    return names


def _check_index(value: Any, n: int, what: str) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"Expected an integer {what} in [0, {n}), got {value!r}")
    value = int(value)
    if not 0 <= value < n:
        raise ValueError(f"Expected {what} in [0, {n}), got {value}")
    return value


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class LabelledMDP:
    """A finite labelled MDP with sparse transitions (thesis Sec. 2.1, labelling of Sec. 2.5).

    Attributes (read-only):
        n_states: ``S``.
        n_actions: ``A`` (every action is enabled in every state).
        transitions: scipy.sparse CSR matrix ``(S*A, S)``, float64; row ``s*A + a`` holds
            ``P(. | s, a)``. Canonical: indices sorted, duplicates summed, explicit zeros
            removed (so the sparsity pattern is exactly the support -- graph algorithms may
            rely on it). Its arrays are read-only.
        labels: tuple of ``S`` frozensets of atom names, ``labels[s] = L(s)``.
        atoms: frozenset of every atom name (those in ``labels`` plus any declared ``atoms``).
        initial: the initial state ``s0``.
        state_names, action_names: tuples of strings, or ``None``.
        positions: ``(S, 2)`` float array of grid coordinates ``(x, y)`` (for drawing), or
            ``None``.

    Build it with :meth:`from_dense`, :meth:`from_sparse` or :meth:`from_gymnasium`.
    """

    __slots__ = ("_n_states", "_n_actions", "_transitions", "_labels", "_atoms", "_initial",
                 "_state_names", "_action_names", "_positions", "_label_table", "_frozen",
                 "_enabled")

    def __init__(self, transitions: sp.spmatrix | sp.sparray, labels: Sequence[Iterable[str]],
                 initial: int, *, state_names: Sequence[str] | None = None,
                 action_names: Sequence[str] | None = None,
                 positions: np.ndarray | None = None,
                 atoms: Iterable[str] | None = None) -> None:
        """Same as :meth:`from_sparse` (validates everything)."""
        if not (sp.issparse(transitions)):
            raise ValueError("Expected a scipy.sparse matrix of shape (S*A, S) for transitions, "
                             f"got {type(transitions).__name__}")
        if transitions.ndim != 2:
            raise ValueError("Expected a 2-d sparse matrix (S*A, S), got shape "
                             f"{transitions.shape}")
        n_rows, n_states = transitions.shape
        if n_states == 0:
            raise ValueError("Expected at least one state, got a matrix with 0 columns")
        if n_rows == 0 or n_rows % n_states:
            raise ValueError(f"Expected a matrix of shape (S*A, S) with S*A a positive multiple of "
                             f"S = {n_states}, got shape {transitions.shape}")
        n_actions = n_rows // n_states
        P = sp.csr_matrix(transitions, dtype=np.float64, copy=True)
        P.sum_duplicates()
        P.sort_indices()
        check_transition_probabilities(P, n_actions)
        P.eliminate_zeros()
        P.sort_indices()
        for arr in (P.data, P.indices, P.indptr):
            _readonly(arr)

        labs = _labels_tuple(labels, n_states)
        # as_atom_set refuses a bare string: atoms="ab" must not become {"a", "b"}
        extra = frozenset() if atoms is None else as_atom_set(atoms, "atoms")
        all_atoms = frozenset().union(*labs) | extra

        if positions is not None:
            pos = np.array(positions, dtype=np.float64)
            if pos.shape != (n_states, 2):
                raise ValueError(f"Expected positions of shape ({n_states}, 2), got {pos.shape}")
            if not np.all(np.isfinite(pos)):
                s = int(np.flatnonzero(~np.all(np.isfinite(pos), axis=1))[0])
                raise ValueError(f"Expected finite positions, got {pos[s].tolist()} for state {s}")
            positions = _readonly(pos)

        self._n_states = n_states
        self._n_actions = n_actions
        self._transitions = P
        self._labels = labs
        self._atoms = all_atoms
        self._initial = _check_index(initial, n_states, "initial state")
        self._state_names = _names_tuple(state_names, n_states, "state names")
        self._action_names = _names_tuple(action_names, n_actions, "action names")
        self._positions = positions
        self._label_table = None
        self._frozen = True

    def __setattr__(self, name: str, value: Any) -> None:
        if getattr(self, "_frozen", False):
            raise AttributeError(f"LabelledMDP is immutable; cannot set {name!r}")
        object.__setattr__(self, name, value)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_sparse(cls, P: sp.spmatrix | sp.sparray, labels: Sequence[Iterable[str]],
                    initial: int, *, state_names: Sequence[str] | None = None,
                    action_names: Sequence[str] | None = None,
                    positions: np.ndarray | None = None,
                    atoms: Iterable[str] | None = None) -> LabelledMDP:
        """Build from a scipy.sparse matrix ``P`` of shape ``(S*A, S)``, row ``s*A + a``.

        ``A`` is inferred as ``P.shape[0] // P.shape[1]``. ``labels``: ``S`` iterables of
        atom names. ``atoms``: extra atom names that hold nowhere (optional).
        Raises ValueError on a bad shape, negative/non-finite entries, a row not summing to 1
        (naming ``s``, ``a`` and the sum), labels of the wrong length, or an initial state out
        of range.
        """
        return cls(P, labels, initial, state_names=state_names, action_names=action_names,
                   positions=positions, atoms=atoms)

    @classmethod
    def from_prism(cls, path: Any, constants: Any = None) -> LabelledMDP:
        """A PRISM model file built by stormpy (the optional extra), ``constants`` a dict of
        values for its undefined constants. State-dependent choices are padded (see
        :mod:`ltlrl.product.io`, whose :func:`~ltlrl.product.io.read_prism` also returns the
        enabled-action mask and the choice labels); PRISM labels are atoms (quote them in
        formulas: ``F "elected"``)."""
        from .io import read_prism

        return read_prism(path, constants).mdp

    @classmethod
    def from_jani(cls, path: Any, constants: Any = None) -> LabelledMDP:
        """A JANI model file built by stormpy, as :meth:`from_prism`."""
        from .io import read_jani

        return read_jani(path, constants).mdp

    @classmethod
    def from_dense(cls, P: np.ndarray | Sequence, labels: Sequence[Iterable[str]],
                   initial: int, *, state_names: Sequence[str] | None = None,
                   action_names: Sequence[str] | None = None,
                   positions: np.ndarray | None = None,
                   atoms: Iterable[str] | None = None) -> LabelledMDP:
        """Build from a dense array ``P`` of shape ``(S, A, S)``, ``P[s, a, s'] = P(s'|s,a)``."""
        try:
            arr = np.asarray(P, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"Expected a numeric array of shape (S, A, S) for P, got {exc}"
                             ) from None
        if arr.ndim != 3 or arr.shape[0] != arr.shape[2]:
            raise ValueError(f"Expected P of shape (S, A, S), got shape {arr.shape}")
        if arr.shape[0] == 0 or arr.shape[1] == 0:
            raise ValueError(f"Expected at least one state and one action, got shape {arr.shape}")
        S, A, _ = arr.shape
        flat = arr.reshape(S * A, S)
        return cls(sp.csr_matrix(flat), labels, initial, state_names=state_names,
                   action_names=action_names, positions=positions, atoms=atoms)

    @classmethod
    def from_gymnasium(cls, env: Any, labeller: Callable[[Any], Iterable[str]], *,
                       initial: int | None = None, terminal: str = "absorb",
                       atoms: Iterable[str] | None = None) -> LabelledMDP:
        """Build from a gymnasium environment exposing ``env.unwrapped.P``.

        ``env.unwrapped.P[s][a]`` is a list of ``(prob, next_state, reward, done)`` tuples (the
        toy-text convention of FrozenLake, CliffWalking and Taxi); observation and action
        spaces must be ``Discrete``. ``labeller(s)`` gives the atoms holding in observation
        ``s``. Duplicate next states in one ``P[s][a]`` list are merged (probabilities
        added; FrozenLake lists the same neighbour twice at walls). Rewards are ignored: the
        task is the LTL specification.

        Terminal states (``terminal``):

        - ``"absorb"`` (default): every state entered by a transition with ``done=True`` is
          made absorbing (all actions loop on it with probability 1), because the episode
          ends there. FrozenLake's ``P`` already loops on holes and the goal; CliffWalking's
          goal (state 47) and Taxi's "passenger delivered" states have outgoing moves in
          ``P`` that an episode never takes, so without this the MDP would continue past
          the end of the episode. If some transition enters such a state with ``done=False``
          from a non-terminal state the model is ambiguous and a ValueError is raised (use
          ``"keep"``). (Moves out of terminal states are ignored: they are replaced.)
        - ``"keep"``: use ``P`` exactly as given.

        ``initial``: the initial state; by default the single state of
        ``env.unwrapped.initial_state_distrib`` (FrozenLake, CliffWalking). Environments with
        a random start (Taxi) need it given explicitly.
        """
        if terminal not in ("absorb", "keep"):
            raise ValueError(f"Expected terminal='absorb' or 'keep', got {terminal!r}")
        base = getattr(env, "unwrapped", env)
        model = getattr(base, "P", None)
        if model is None:
            raise ValueError(f"Expected an environment exposing its model as env.unwrapped.P, "
                             f"got {type(base).__name__} without P")
        obs_space = getattr(base, "observation_space", None)
        act_space = getattr(base, "action_space", None)
        S = getattr(obs_space, "n", None)
        A = getattr(act_space, "n", None)
        if S is None or A is None:
            raise ValueError("Expected Discrete observation and action spaces, got "
                             f"{obs_space!r} and {act_space!r}")
        S, A = int(S), int(A)
        rows: list[int] = []
        cols: list[int] = []
        vals: list[float] = []
        done_into = np.zeros(S, dtype=bool)
        notdone_src: list[int] = []
        notdone_dst: list[int] = []
        for s in range(S):
            per_action = _entry(model, s, f"Expected env.unwrapped.P[{s}] for every state "
                                          f"s < {S}, state {s} is missing")
            for a in range(A):
                outcomes = _entry(per_action, a, f"Expected env.unwrapped.P[{s}][{a}] for "
                                                 f"every action a < {A}, it is missing")
                where = f"env.unwrapped.P[{s}][{a}]"
                if isinstance(outcomes, (str, bytes)) or not isinstance(outcomes, Sequence):
                    raise ValueError(f"Expected a list of (prob, next_state, reward, done) "
                                     f"tuples in {where}, got {type(outcomes).__name__} "
                                     f"{outcomes!r}")
                if len(outcomes) == 0:
                    raise ValueError(f"Expected at least one outcome in {where}, got none")
                for item in outcomes:
                    try:
                        prob, nxt, _reward, done = item[:4]
                    except (TypeError, ValueError):
                        raise ValueError(f"Expected (prob, next_state, reward, done) tuples in "
                                         f"{where}, got {item!r}") from None
                    if isinstance(prob, (bool, np.bool_)) or not isinstance(
                            prob, (int, float, np.integer, np.floating)):
                        raise ValueError(f"Expected a probability (a number) first in each "
                                         f"outcome of {where}, got {prob!r} in {item!r}")
                    if not isinstance(done, (bool, np.bool_, int, np.integer)):
                        raise ValueError(f"Expected done (a boolean) fourth in each outcome of "
                                         f"{where}, got {done!r} in {item!r}")
                    nxt = _check_index(nxt, S, f"next state in {where}")
                    prob = float(prob)
                    rows.append(s * A + a)
                    cols.append(nxt)
                    vals.append(prob)
                    if prob > 0:
                        if done:
                            done_into[nxt] = True
                        else:
                            notdone_src.append(s)
                            notdone_dst.append(nxt)
        # coo -> csr sums duplicates (merges repeated next states)
        P = sp.coo_matrix((vals, (rows, cols)), shape=(S * A, S)).tocsr()
        isd = getattr(base, "initial_state_distrib", None)
        starts = np.zeros(S, dtype=bool)
        if isd is not None:
            isd = np.asarray(isd, dtype=np.float64).ravel()
            if isd.shape == (S,):
                starts = isd > 0
        if initial is None:
            if isd is None:
                raise ValueError("Expected initial= (the environment has no "
                                 "initial_state_distrib)")
            support = np.flatnonzero(starts)
            if support.size != 1:
                raise ValueError(f"Expected a single initial state, the environment starts in "
                                 f"{support.size} states; pass initial=")
            initial = int(support[0])
        initial = _check_index(initial, S, "initial state")
        starts[initial] = True
        if terminal == "absorb" and done_into.any():
            src = np.asarray(notdone_src, dtype=np.int64)
            dst = np.asarray(notdone_dst, dtype=np.int64)
            # States an episode can visit: reachable from a start state without passing
            # through a terminal state. Only there may a done=False step enter a terminal.
            keep = ~done_into[src]
            G = sp.coo_matrix((np.ones(int(keep.sum())), (src[keep], dst[keep])),
                              shape=(S, S)).tocsr()
            live = starts & ~done_into
            frontier = live.copy()
            while frontier.any():
                nxt = np.asarray(G[frontier].sum(axis=0)).ravel() > 0
                frontier = nxt & ~live & ~done_into
                live |= frontier
            clash = np.flatnonzero(live[src] & done_into[dst])
            if clash.size:
                k = int(clash[0])
                raise ValueError(f"Expected terminal states to be entered only with done=True, "
                                 f"state {int(dst[k])} is entered with done=True and also from "
                                 f"state {int(src[k])} with done=False; pass terminal='keep'")
            term = np.flatnonzero(done_into)
            rows_term = (term[:, None] * A + np.arange(A)[None, :]).ravel()
            keep_rows = np.ones(S * A)
            keep_rows[rows_term] = 0.0
            loops = sp.csr_matrix((np.ones(rows_term.size), (rows_term, np.repeat(term, A))),
                                  shape=(S * A, S))
            P = (sp.diags(keep_rows) @ P + loops).tocsr()
        labels = []
        for s in range(S):
            lab = labeller(s)
            if isinstance(lab, (str, bytes)):
                raise ValueError(f"Expected labeller({s}) to return an iterable of atom names, "
                                 f"got the string {lab!r}")
            labels.append(lab)
        return cls(P, labels, initial, atoms=atoms)

    # ------------------------------------------------------------------ attributes
    @property
    def n_states(self) -> int:
        return self._n_states

    @property
    def n_actions(self) -> int:
        return self._n_actions

    @property
    def transitions(self) -> sp.csr_matrix:
        return self._transitions

    @property
    def labels(self) -> tuple[frozenset[str], ...]:
        return self._labels

    @property
    def atoms(self) -> frozenset[str]:
        return self._atoms

    @property
    def initial(self) -> int:
        return self._initial

    @property
    def state_names(self) -> tuple[str, ...] | None:
        return self._state_names

    @property
    def action_names(self) -> tuple[str, ...] | None:
        return self._action_names

    @property
    def positions(self) -> np.ndarray | None:
        return self._positions

    @property
    def enabled(self) -> np.ndarray | None:
        """Bool ``(S, A)`` read-only: the actions enabled in each state (state-dependent
        choices), or ``None`` when every action is enabled everywhere. Set by
        :meth:`with_enabled` (and the model readers of :mod:`ltlrl.product.io`); every planner,
        learner and IRL routine of ltlrl uses only enabled actions."""
        return getattr(self, "_enabled", None)

    def with_enabled(self, enabled: Any) -> LabelledMDP:
        """The same MDP with the enabled-action mask ``enabled`` (bool ``(S, A)``; every
        state needs at least one enabled action; ``None`` or all-true: no mask)."""
        new = LabelledMDP(self._transitions, self._labels, self._initial,
                          state_names=self._state_names, action_names=self._action_names,
                          positions=self._positions, atoms=self._atoms)
        mask = check_enabled(enabled, self._n_states, self._n_actions)
        object.__setattr__(new, "_enabled", mask)
        return new

    # ------------------------------------------------------------------ helpers
    def label_table(self) -> tuple[tuple[frozenset[str], ...], np.ndarray]:
        """Distinct labels and the index of each state's label.

        Returns ``(distinct, index)`` with ``distinct`` a tuple of the distinct frozensets (in
        order of first appearance) and ``index`` an int array ``(S,)`` with
        ``labels[s] == distinct[index[s]]``. With ``Automaton.transition_table(distinct)``
        this gives ``step(q, L(s))`` for all ``q, s`` without a loop over states.
        """
        if self._label_table is None:
            seen: dict[frozenset[str], int] = {}
            idx = np.empty(self._n_states, dtype=np.int64)
            for s, lab in enumerate(self._labels):
                idx[s] = seen.setdefault(lab, len(seen))
            object.__setattr__(self, "_label_table", (tuple(seen), _readonly(idx)))
        return self._label_table

    def relabel(self, labels: Sequence[Iterable[str]] | Callable[[int], Iterable[str]]
                ) -> LabelledMDP:
        """The same MDP with another labelling (a sequence of ``S`` label sets or a callable
        ``s -> labels``)."""
        if callable(labels):
            labels = [labels(s) for s in range(self._n_states)]
        out = LabelledMDP(self._transitions, labels, self._initial,
                          state_names=self._state_names, action_names=self._action_names,
                          positions=self._positions)
        return out if self.enabled is None else out.with_enabled(self.enabled)

    def to_dense(self) -> np.ndarray:
        """``P`` as a dense ``(S, A, S)`` array (for small models and tests only)."""
        return self._transitions.toarray().reshape(self._n_states, self._n_actions,
                                                   self._n_states)

    def holds(self, atom: str) -> np.ndarray:
        """Boolean mask ``(S,)`` of the states whose label contains ``atom``."""
        return np.fromiter((atom in lab for lab in self._labels), dtype=bool,
                           count=self._n_states)

    def __repr__(self) -> str:
        return (f"LabelledMDP(n_states={self._n_states}, n_actions={self._n_actions}, "
                f"transitions={self._transitions.nnz} nonzeros, atoms={sorted(self._atoms)}, "
                f"initial={self._initial})")
