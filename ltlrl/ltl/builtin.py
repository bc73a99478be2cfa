"""The builtin backend: formula progression, canonical residuals, minimisation.

No Spot needed. The construction (thesis, chapter 2; progression in the style of Bacchus
and Kabanza, LTLf as De Giacomo and Vardi):

1. **Negation normal form** (:func:`nnf`): negations on atoms only; ``->``, ``<->``, ``^``
   expanded; ``F/G``, ``U/R``, ``W/M`` dual; over finite traces the weak next ``X`` and
   the strong next ``X[!]`` are dual (``!X a == X[!] !a``), over infinite words both are
   ``X``.
2. **Components**: the top-level positive Boolean structure (``&``, ``|``, with ``X``
   pushed through them) is split off; each remaining node is a *component*, progressed on
   its own, and the automaton state is the tuple of component residuals.
3. **Progression with canonical residuals**: a residual is a positive Boolean
   combination of *obligations* "``γ`` holds from the next letter on" (strong: the next
   letter must exist; weak: the trace may end), kept as the minimal DNF of the monotone
   function of the obligations (a set of clauses, each a bitset of obligations, no clause
   containing another), which is canonical. One letter ``σ`` unrolls each obligation by
   the expansion laws ``F a = a | X[!] F a``, ``G a = a & X G a``, ``a U b = b | (a &
   X[!](a U b))``, ``a R b = b & (a | X(a R b))``, ``a W b = b | (a & X(a W b))``,
   ``a M b = b & (a | X[!](a M b))``, evaluating the propositional part on ``σ``.
4. **Acceptance**.
   Finite traces: a component accepts when its residual has a clause of weak obligations
   only (the trace may end now); the state accepts when the Boolean structure of step 2
   evaluates true. Every LTLf formula is handled (progression is complete there).
   Infinite words: components that are syntactically co-safe or syntactically safe
   here (recurrence and persistence components: step 6). A co-safe component is
   *satisfied* when its residual is ``true`` (a satisfied co-safe formula reaches
   ``true`` after finitely many letters); a safety component is *alive* while its
   residual is not ``false`` (a violated syntactic safety formula reaches ``false`` after
   finitely many letters). Along a run these statuses
   change at most once, so the Boolean structure over them is eventually constant and
   equals the truth of the formula on the word: Büchi acceptance with the states where
   it is true is exact, and the automaton is weak.
5. **Minimisation** by partition refinement (Moore) with acceptance as the first
   partition. For finite traces this is the minimal DFA. For infinite words the
   acceptance of transient states is first normalised by the colouring of Dax, Eisinger
   and Klaedtke (2007) (as in Spot's ``minimize_wdba``), so that the result is the minimal
   weak deterministic Büchi automaton.
6. **Recurrence and persistence** (infinite words): components ``G psi`` (``psi``
   co-safe), ``G(p | G psi)``, ``G(psi | G p)``, ``p R psi`` (``p`` propositional) are
   deterministic Büchi components by a breakpoint construction (:class:`_Breakpoint`),
   their duals ``F phi`` (``phi`` safe), ``F(p & F phi)``, ``F(phi & F p)``, ``p U phi``
   the complements (co-Büchi); formulas with other components are first lifted
   (:func:`_lift`). The Emerson-Lei
   acceptance over their marks, fixed in each strongly connected component of the
   product, becomes parity min even (a counter for one generalised Rabin pair, else a
   latest-appearance record) and the result is Moore-minimised: :func:`_omega_automaton`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .automaton import MAX_DENSE_ATOMS, Automaton
from .boolean import guard_from_truth
from .errors import UnsupportedFormulaError, shorten
from .formula import FALSE, TRUE, Formula, Not

__all__ = ["translate_builtin", "nnf", "FRAGMENT", "MAX_CLAUSES"]

FRAGMENT = ("over infinite words: every formula, within limits (positive Boolean "
            "combinations, after negation normal form with X pushed through & and |, of "
            "syntactically co-safe formulas (X, F, U, M), syntactically safe formulas (X, "
            "G, R, W), G of a co-safe formula, F of a safe one, G(p | G co-safe), "
            "G(co-safe | G p) and p R co-safe with p propositional and their duals, also "
            "after lifting G F / F G parts to the Boolean structure, e.g. 'F(a & F b) & "
            "G !c', 'G F a & G(b -> F c) | F G !d'; every other part by the Master "
            "Theorem); "
            "over finite traces (semantics='finite'): every LTLf formula")


# ---------------------------------------------------------------------- NNF
def _mk(op: str, args: list[Formula], make=None) -> Formula:
    """n-ary & / | with constant folding, flattening and duplicate removal (``make(op,
    args)`` builds the node, :class:`Formula` by default)."""
    unit, zero = (TRUE, FALSE) if op == "&" else (FALSE, TRUE)
    flat: list[Formula] = []
    seen: set[Formula] = set()
    for a in args:
        for b in (a.args if a.op == op else (a,)):
            if b == zero:
                return zero
            if b == unit or b in seen:
                continue
            seen.add(b)
            flat.append(b)
    if not flat:
        return unit
    if len(flat) == 1:
        return flat[0]
    return make(op, tuple(flat)) if make is not None else Formula(op, flat)


def nnf(f: Formula, finite: bool) -> Formula:
    """Negation normal form of ``f`` (see :func:`_nnf`)."""
    return _nnf(f, finite)[0]


def _nnf(f: Formula, finite: bool) -> tuple[Formula, dict[int, tuple[Formula, Formula]]]:
    """Negation normal form of ``f`` (negation only on atoms). Over infinite words
    ``X[!]`` becomes ``X``; over finite traces ``X`` (weak) and ``X[!]`` (strong) are kept
    and dual. Also returns, for every node of the result, the sub-formula of ``f`` (or its
    negation) it is the normal form of: ``{id(node): (node, source)}``.

    The result is hash-consed: structurally equal sub-formulas are one object, so that
    ``<->`` and ``^``, which the normal form expands into both polarities of their
    operands, give a formula DAG linear in the size of ``f`` (its tree can be exponential:
    see :func:`_tree_size`), and comparisons and dictionary look-ups of its nodes are
    identity checks.
    """
    memo: dict[tuple[Formula, bool], Formula] = {}
    table: dict[tuple, Formula] = {}
    sources: dict[int, tuple[Formula, Formula]] = {}  # id(node) -> (node, what it came from)

    def make(op: str, args: tuple[Formula, ...], name: str | None = None) -> Formula:
        key = (op, name, tuple(map(id, args)))
        hit = table.get(key)
        if hit is None:
            hit = table[key] = Formula._make(op, args, name)
            hash(hit)  # from the children's cached hashes: no deep recursion later
        return hit

    def go(g: Formula, neg: bool) -> Formula:
        key = (g, neg)
        hit = memo.get(key)
        if hit is not None:
            return hit
        op = g.op
        a = g.args
        if op == "ap":
            atom = make("ap", (), g.name)
            out = make("!", (atom,)) if neg else atom
        elif op == "true":
            out = FALSE if neg else TRUE
        elif op == "false":
            out = TRUE if neg else FALSE
        elif op == "!":
            out = go(a[0], not neg)
        elif op in ("&", "|"):
            real = op if not neg else ("|" if op == "&" else "&")
            out = _mk(real, [go(c, neg) for c in a], make)
        elif op == "->":
            # a -> b == !a | b
            out = (_mk("&", [go(a[0], False), go(a[1], True)], make) if neg
                   else _mk("|", [go(a[0], True), go(a[1], False)], make))
        elif op in ("<->", "^"):
            equiv = (op == "<->") != neg
            if equiv:
                out = _mk("|", [_mk("&", [go(a[0], False), go(a[1], False)], make),
                                _mk("&", [go(a[0], True), go(a[1], True)], make)], make)
            else:
                out = _mk("|", [_mk("&", [go(a[0], False), go(a[1], True)], make),
                                _mk("&", [go(a[0], True), go(a[1], False)], make)], make)
        elif op in ("X", "X[!]"):
            sub = go(a[0], neg)
            if not finite:
                real = "X"
            else:
                strong = (op == "X[!]") != neg
                real = "X[!]" if strong else "X"
            if not finite and sub.op in ("true", "false"):
                out = sub
            elif real == "X" and sub == TRUE:
                out = TRUE  # weak next of true
            elif real == "X[!]" and sub == FALSE:
                out = FALSE
            else:
                out = make(real, (sub,))
        elif op in ("F", "G"):
            real = op if not neg else ("G" if op == "F" else "F")
            sub = go(a[0], neg)
            out = sub if sub.op in ("true", "false") else make(real, (sub,))
        else:  # U R W M
            dual = {"U": "R", "R": "U", "W": "M", "M": "W"}
            real = dual[op] if neg else op
            out = make(real, (go(a[0], neg), go(a[1], neg)))
        memo[key] = out
        if id(out) not in sources:
            sources[id(out)] = (out, Not(g) if neg else g)
        return out

    return go(f, False), sources


# ---------------------------------------------------------------------- DNF residuals
_DNF = frozenset  # frozenset[int]: clauses as obligation bitsets
_TRUE_DNF: frozenset = frozenset((0,))
_FALSE_DNF: frozenset = frozenset()


def _minimise(clauses) -> frozenset:
    out: list[int] = []
    for c in sorted(set(clauses), key=lambda x: (x.bit_count(), x)):
        if not any((o & c) == o for o in out):
            out.append(c)
    return frozenset(out)


#: a residual with more clauses than this (or a product of two with 16 times as many
#: before minimisation) stops the translation: minimal DNFs of long <->/^ chains over
#: obligations (``G(X p0 ^ ... ^ X p13)``: 2**13) are exponential, and _minimise is
#: quadratic in the clauses
MAX_CLAUSES = 256


class _ResidualTooLarge(Exception):
    """Raised inside the progression; translate_builtin words the error."""


def _and(d1: frozenset, d2: frozenset) -> frozenset:
    if not d1 or not d2:
        return _FALSE_DNF
    if d1 == _TRUE_DNF:
        return d2
    if d2 == _TRUE_DNF:
        return d1
    if len(d1) * len(d2) > 16 * MAX_CLAUSES:
        raise _ResidualTooLarge(len(d1) * len(d2))
    return _checked(_minimise(a | b for a in d1 for b in d2))


def _or(d1: frozenset, d2: frozenset) -> frozenset:
    if not d1:
        return d2
    if not d2:
        return d1
    if d1 == _TRUE_DNF or d2 == _TRUE_DNF:
        return _TRUE_DNF
    return _checked(_minimise(d1 | d2))


def _checked(d: frozenset) -> frozenset:
    if len(d) > MAX_CLAUSES:
        raise _ResidualTooLarge(len(d))
    return d


class _Progression:
    """Obligations, residuals and their one-letter transitions for one translation."""

    def __init__(self, order: tuple[str, ...], finite: bool) -> None:
        self.order = order
        self.pos = {a: i for i, a in enumerate(order)}
        self.finite = finite
        self.sources: dict[int, tuple[Formula, Formula]] = {}  # from _nnf
        self.size_memo: dict[int, int] = {}
        self.obl_index: dict[tuple[Formula, bool], int] = {}
        self.obls: list[tuple[Formula, bool]] = []  # (node, strong)
        self.unroll_memo: dict[tuple[Formula, int], frozenset] = {}
        self.atom_mask: dict[Formula, int] = {}
        self.res_index: dict[frozenset, int] = {}
        self.res: list[frozenset] = []
        self.res_table: dict[int, tuple[tuple[int, ...], np.ndarray]] = {}
        self.weak_bits = 0  # bitset of weak obligations
        self.reads = 0  # atoms (position bitset) read by the current evaluation

    def obligation(self, node: Formula, strong: bool) -> int:
        if not self.finite:
            strong = True
        key = (node, strong)
        i = self.obl_index.get(key)
        if i is None:
            i = len(self.obls)
            self.obl_index[key] = i
            self.obls.append(key)
            if not strong:
                self.weak_bits |= 1 << i
        return 1 << i

    def residual_id(self, d: frozenset) -> int:
        i = self.res_index.get(d)
        if i is None:
            i = len(self.res)
            self.res_index[d] = i
            self.res.append(d)
        return i

    def mask_of(self, node: Formula) -> int:
        m = self.atom_mask.get(node)
        if m is None:
            m = 0
            for a in node.atoms:
                m |= 1 << self.pos[a]
            self.atom_mask[node] = m
        return m

    def unroll(self, g: Formula, mask: int) -> frozenset:
        """DNF of obligations equivalent to ``g`` once the current letter ``mask`` is read."""
        key = (g, mask & self.mask_of(g))
        hit = self.unroll_memo.get(key)
        if hit is not None:
            self.reads |= hit[1]
            return hit[0]
        saved = self.reads
        self.reads = 0
        op = g.op
        a = g.args
        if op == "true":
            out = _TRUE_DNF
        elif op == "false":
            out = _FALSE_DNF
        elif op == "ap":
            p = self.pos[g.name]
            self.reads |= 1 << p
            out = _TRUE_DNF if (mask >> p) & 1 else _FALSE_DNF
        elif op == "!":  # NNF: literal
            p = self.pos[a[0].name]
            self.reads |= 1 << p
            out = _FALSE_DNF if (mask >> p) & 1 else _TRUE_DNF
        elif op == "&":
            out = _TRUE_DNF
            for c in a:
                out = _and(out, self.unroll(c, mask))
                if not out:
                    break
        elif op == "|":
            out = _FALSE_DNF
            for c in a:
                out = _or(out, self.unroll(c, mask))
                if out == _TRUE_DNF:
                    break
        elif op == "X":
            out = frozenset((self.obligation(a[0], False),))
        elif op == "X[!]":
            out = frozenset((self.obligation(a[0], True),))
        elif op == "F":
            out = _or(self.unroll(a[0], mask), frozenset((self.obligation(g, True),)))
        elif op == "G":
            out = _and(self.unroll(a[0], mask), frozenset((self.obligation(g, False),)))
        elif op == "U":
            out = _or(self.unroll(a[1], mask),
                      _and(self.unroll(a[0], mask), frozenset((self.obligation(g, True),))))
        elif op == "W":
            out = _or(self.unroll(a[1], mask),
                      _and(self.unroll(a[0], mask), frozenset((self.obligation(g, False),))))
        elif op == "R":
            out = _and(self.unroll(a[1], mask),
                       _or(self.unroll(a[0], mask), frozenset((self.obligation(g, False),))))
        elif op == "M":
            out = _and(self.unroll(a[1], mask),
                       _or(self.unroll(a[0], mask), frozenset((self.obligation(g, True),))))
        else:  # pragma: no cover - nnf() removes the other operators
            raise ValueError(f"Expected a formula in negation normal form, got {g}")
        reads = self.reads
        self.unroll_memo[key] = (out, reads)
        self.reads = saved | reads
        return out

    def step_residual(self, d: frozenset, mask: int) -> frozenset:
        out = _FALSE_DNF
        for clause in d:
            acc = _TRUE_DNF
            c = clause
            while c and acc:
                low = c & -c
                node = self.obls[low.bit_length() - 1][0]
                acc = _and(acc, self.unroll(node, mask))
                c ^= low
            out = _or(out, acc)
            if out == _TRUE_DNF:
                break
        return out

    def table(self, rid: int) -> tuple[tuple[int, ...], np.ndarray]:
        """Successor residual ids of residual ``rid`` for every valuation of the atoms it
        depends on: (atom positions, int array of length 2**len(positions))."""
        hit = self.res_table.get(rid)
        if hit is not None:
            return hit
        d = self.res[rid]
        m = 0
        for clause in d:
            c = clause
            while c:
                low = c & -c
                m |= self.mask_of(self.obls[low.bit_length() - 1][0])
                c ^= low
        positions = tuple(i for i in range(len(self.order)) if (m >> i) & 1)
        sub_index = {p: j for j, p in enumerate(positions)}
        subs = np.arange(1 << len(positions), dtype=np.int64)
        out = np.full(1 << len(positions), -1, dtype=np.int64)
        # Decision tree over the atoms the progression actually reads: evaluate at the
        # representative of a cube (unfixed atoms false); if it read only fixed atoms, the
        # result holds on the whole cube, else split on one more atom it read.
        stack = [(0, 0)]  # (fixed atoms, their values) as masks over atom positions
        while stack:
            care, val = stack.pop()
            self.reads = 0
            nxt = self.residual_id(self.step_residual(d, val))
            extra = self.reads & ~care
            if extra:
                low = extra & -extra
                stack.append((care | low, val))
                stack.append((care | low, val | low))
                continue
            sub_care = sub_val = 0
            c = care
            while c:
                low = c & -c
                bit = 1 << sub_index[low.bit_length() - 1]
                sub_care |= bit
                if val & low:
                    sub_val |= bit
                c ^= low
            out[(subs & sub_care) == sub_val] = nxt
        self.res_table[rid] = (positions, out)
        return positions, out

    def accepts_now(self, rid: int) -> bool:
        """Finite traces: the trace may end here (a clause of weak obligations only)."""
        return any((c & ~self.weak_bits) == 0 for c in self.res[rid])

    def readable(self, node: Formula) -> Formula:
        """``node``, or, when its tree is too large to print (normal forms of <-> and ^),
        the equivalent sub-formula of the input it came from."""
        if _tree_size(node, _PRINT_CAP, self.size_memo) < _PRINT_CAP:
            return node
        hit = self.sources.get(id(node))
        if hit is not None:
            return hit[1]
        if node.op in ("X", "X[!]"):  # pushed through & / | by _decompose
            hit = self.sources.get(id(node.args[0]))
            if hit is not None:
                return Formula._make(node.op, (hit[1],))
        return node

    def formula_of(self, rid: int) -> Formula:
        """The residual as a formula (to hold from the next letter on)."""
        clauses = []
        for clause in sorted(self.res[rid]):
            lits = []
            c = clause
            while c:
                low = c & -c
                lits.append(self.readable(self.obls[low.bit_length() - 1][0]))
                c ^= low
            clauses.append(_mk("&", lits))
        return _mk("|", clauses)


# ---------------------------------------------------------------------- recurrence
class _MarkedStates:
    """States of a deterministic component with marks (:class:`_Breakpoint`,
    :class:`_AfterMonitor`): tuples whose third entry is the mark, numbered ``-1, -2, ...``
    so that they never collide with residual ids (the ``true`` / ``false`` sinks)."""

    def _intern(self, key: tuple) -> int:
        i = self.index.get(key)
        if i is None:
            i = -1 - len(self.states)
            self.index[key] = i
            self.states.append(key)
        return i

    def marked(self, sid: int) -> bool:
        return sid < 0 and self.states[-1 - sid][2]


class _Breakpoint(_MarkedStates):
    """Deterministic Büchi automaton of ``G psi`` for a co-safe ``psi`` (breakpoint
    construction over canonical residuals).

    A state is ``(o, n, flag, wait)`` (``wait``: letters still to read before the first
    instance, for ``X X G psi``) with ``o``, ``n`` residual ids: ``o`` is the conjunction of
    the instances of ``psi`` (one started at each position) of the batch being checked,
    ``n`` that of the instances started since the batch began. Reading a letter progresses
    both and adds the new instance of ``psi`` to ``n``; when ``o`` becomes ``true`` the
    batch is done: the state is *marked* (``flag``) and ``n`` becomes the batch (an empty
    batch, ``o`` already ``true``, is replaced without a mark unless the new one is done
    too: between two marks every instance started before the first is fulfilled). When either
    becomes ``false`` an instance of ``psi`` is violated and ``G psi`` is false for ever
    (the state is the component's ``dead`` sink). ``G psi`` holds iff every instance is
    satisfied after finitely many letters (co-safety), iff every batch finishes, iff marked
    states are visited infinitely often: the acceptance is exact.

    State ids are negative (``-1 - index``) so that they never collide with residual ids,
    which the sinks (``true``/``false``) keep.
    """

    def __init__(self, prog: _Progression, psi: Formula, delay: int = 0,
                 hold: Formula | None = None, excuse: Formula | None = None,
                 stop: Formula | None = None) -> None:
        self.prog = prog
        self.psi = psi
        self.delay = delay  # X^delay G psi: no instance of psi for the first letters
        # G(hold | G psi), hold propositional: wait (wait == -1, a marked state: waiting
        # for ever satisfies it) while hold is true, then G psi from the first letter
        # where it is false (G(hold | G psi) = hold W G psi, and G psi at some position
        # before that letter implies G psi from it on)
        self.hold = hold
        # G(psi | G s), s propositional (= G(F !s -> psi)): the instances of psi started
        # since the last letter where s failed wait in q and join the batch n at the next
        # such letter (if s never fails again they are excused)
        self.excuse = excuse
        self.with_q: dict[tuple[int, int], int] = {}
        # stop R psi, stop propositional: no new instance after the first letter where
        # stop holds (wait == -2 from then on)
        self.stop = stop
        self.psi_bit = prog.obligation(psi, True)
        self.states: list[tuple[int, int, bool, int, int]] = []  # (o, n, flag, wait, q)
        self.index: dict[tuple[int, int, bool, int, int], int] = {}
        self.cache: dict[int, np.ndarray] = {}
        self.with_psi: dict[int, int] = {}

    def start(self, true_id: int, false_id: int, dead: int) -> None:
        self.true_id, self.false_id, self.dead = true_id, false_id, dead
        wait = self._after(self.delay + 1)
        self.initial = self.state_id(true_id, true_id, wait < 0, wait)

    def _after(self, wait: int) -> int:
        """The wait counter after one more letter: ``-1`` (waiting for ``hold`` to fail)
        once the ``X``s are read, if there is a ``hold``."""
        wait -= 1
        return -1 if wait == 0 and self.hold is not None else wait

    def _with_psi(self, r: int) -> int:
        """Residual id of ``r & psi`` (``psi`` from the next letter on)."""
        hit = self.with_psi.get(r)
        if hit is None:
            hit = self.with_psi[r] = self.prog.residual_id(
                _and(self.prog.res[r], frozenset((self.psi_bit,))))
        return hit

    def state_id(self, o: int, n: int, flag: bool, wait: int = 0, q: int | None = None) -> int:
        return self._intern((o, n, flag, wait, self.true_id if q is None else q))

    def successors(self, sid: int, gather) -> np.ndarray:
        """Successor ids of state ``sid`` (< 0) for every valuation mask."""
        hit = self.cache.get(sid)
        if hit is not None:
            return hit
        prog = self.prog
        o, n, _, wait, _ = self.states[-1 - sid]
        if wait > 0:
            nxt = self._after(wait)
            out = np.full(len(gather(())), self.state_id(o, n, nxt < 0, nxt), dtype=np.int64)
            self.cache[sid] = out
            return out
        if wait == -1:
            masks = np.arange(len(gather(())), dtype=np.int64)
            holds = self.hold.evaluate_masks(prog.order, masks)
            fresh = self.successors(self.state_id(o, n, False, 0), gather)
            out = np.where(holds, sid, fresh)
            self.cache[sid] = out
            return out
        T, F = self.true_id, self.false_id
        q = self.states[-1 - sid][4]
        npsi = self._with_psi(n)
        po, to = prog.table(o)
        o_next = to[gather(po)]
        w_next = None
        if wait == -2:  # stopped: no new instances
            pn, tn = prog.table(n)
            n_next = tn[gather(pn)]
            q_next = np.full_like(n_next, T)
            w_next = np.full_like(n_next, -2)
        elif self.excuse is None:
            pn, tn = prog.table(npsi)
            n_next = tn[gather(pn)]
            q_next = np.full_like(n_next, T)
            if self.stop is not None:
                w_next = np.where(self.stop.evaluate_masks(
                    prog.order, np.arange(len(gather(())), dtype=np.int64)), -2, 0)
        else:
            qpsi = self._with_psi(q)
            nq = self.with_q.get((n, qpsi))
            if nq is None:
                nq = self.with_q[(n, qpsi)] = prog.residual_id(
                    _and(prog.res[n], prog.res[qpsi]))
            fails = ~self.excuse.evaluate_masks(
                prog.order, np.arange(len(gather(())), dtype=np.int64))
            pn, tn = prog.table(n)
            pnq, tnq = prog.table(nq)
            pq, tq = prog.table(qpsi)
            n_next = np.where(fails, tnq[gather(pnq)], tn[gather(pn)])
            q_next = np.where(fails, T, tq[gather(pq)])
        if w_next is None:
            w_next = np.zeros_like(n_next)
        triples, inverse = np.unique(np.stack([o_next, n_next, q_next, w_next], axis=1),
                                     axis=0, return_inverse=True)
        ids = np.empty(len(triples), dtype=np.int64)
        for j, (a, b, c, w) in enumerate(triples.tolist()):
            if a == F or b == F:
                ids[j] = self.dead
            elif a == T:
                # an empty batch (o true before) is not an event: mark only if the batch
                # it is replaced by is already done too
                ids[j] = self.state_id(b, T, o != T or b == T, w, c)
            else:
                ids[j] = self.state_id(a, b, False, w, c)
        out = ids[inverse.reshape(-1)]
        self.cache[sid] = out
        return out

    def formula(self, sid: int) -> Formula:
        """The language of state ``sid`` as a formula (from the next letter on):
        ``o & n & G psi``, or before the start ``X^wait G psi`` / ``X^wait G(hold | G
        psi)``."""
        o, n, _, wait, q = self.states[-1 - sid]
        g_psi = Formula("G", (self.psi,))
        if self.excuse is not None:
            g_s = Formula("G", (self.excuse,))
            g_psi = Formula("G", (_mk("|", [self.psi, g_s]),))
            if wait == 0:
                return _mk("&", [self.prog.formula_of(o), self.prog.formula_of(n),
                                 _mk("|", [self.prog.formula_of(q), g_s]), g_psi])
        if wait == -2:
            return _mk("&", [self.prog.formula_of(o), self.prog.formula_of(n)])
        if wait == 0 and self.stop is not None:
            return _mk("&", [self.prog.formula_of(o), self.prog.formula_of(n),
                             Formula("R", (self.stop, self.psi))])
        if wait == 0:
            return _mk("&", [self.prog.formula_of(o), self.prog.formula_of(n), g_psi])
        out = g_psi if self.hold is None else Formula("G", (_mk("|", [self.hold, g_psi]),))
        for _ in range(max(wait, 0)):
            out = Formula("X", (out,))
        return out


#: formerly the limit on recurrence / persistence components; kept for compatibility
MAX_RECURRENCE = 5
#: at most this many marks (recurrence / persistence components) whose visits matter in
#: one strongly connected component of the product (the latest-appearance record that
#: turns their Emerson-Lei acceptance into parity has k! orders)
MAX_COLOURS = 16
#: the parity automaton (before minimisation) may have at most this many states
MAX_PARITY_STATES = 200_000


def _omega_automaton(f: Formula, order: tuple[str, ...], structure: _Node,
                     components: list[Formula], kind: list[str], bps: dict,
                     prog: _Progression, table: np.ndarray, res: np.ndarray,
                     cosafe: list[bool], true_id: int, false_id: int) -> Automaton:
    """Deterministic parity automaton (min even) from the raw product of the components
    when some are recurrence (``G psi``, Büchi) or persistence (``F psi``, co-Büchi).

    Co-safe and safe components, and dead recurrence / persistence components, have a
    status that changes at most once along a run, so it is constant on every cycle. The
    acceptance of a run is thus the Boolean structure evaluated, in the strongly connected
    component where the run stays, with those statuses and with ``Inf(j)`` / ``Fin(j)`` for
    the marks of the live recurrence / persistence components: an Emerson-Lei condition
    over k colours. It is turned into parity with a latest-appearance record (the order of
    the colours by last visit, and the position ``h`` of the oldest colour just seen): if
    ``T`` is the set of colours seen infinitely often, the largest ``h`` seen infinitely
    often is ``|T| - 1``, with ``T`` the first ``h + 1`` colours of the record; priority
    ``2 (k - h - 1)`` plus 0 if the structure accepts ``T`` (else 1) is then exact.
    """
    n_raw = res.shape[0]
    live = sorted(bps)
    k = len(live)
    colours = np.zeros(n_raw, dtype=np.int64)
    for j, c in enumerate(live):
        bp = bps[c]
        colours |= np.array([bp.marked(int(r)) for r in res[:, c]], dtype=np.int64) << j
    base = np.where(np.array(cosafe)[None, :], res == true_id, res != false_id)
    kinds_buchi = np.array([kind[c] == "buchi" for c in live], dtype=bool)
    # Merge raw states with the same marks, statuses and successors (up to that
    # equivalence) before the record multiplies them.
    sinks = np.stack([np.where(res[:, c] == true_id, 1, np.where(res[:, c] == false_id, 2, 0))
                      for c in live], axis=1)
    sig = np.concatenate([colours[:, None], base.astype(np.int64), sinks], axis=1)
    _, first = np.unique(sig, axis=0, return_inverse=True)
    blocks = _refine(table, first.reshape(-1))
    if blocks.max() + 1 < n_raw:
        _, rep = np.unique(blocks, return_index=True)
        rep = np.sort(rep)  # the block of the initial state 0 first
        number = np.empty(len(rep), dtype=np.int64)
        number[blocks[rep]] = np.arange(len(rep))
        table = number[blocks[table[rep]]]
        res, colours, base = res[rep], colours[rep], base[rep]
        n_raw = len(rep)

    def acceptance_table(state: int, cm: int) -> dict[int, bool]:
        """Whether the structure accepts when the colours seen infinitely often are ``x``,
        for every ``x`` within ``cm``, in the strongly connected component of ``state``
        (statuses of the other components are constant there)."""
        bits = [j for j in range(k) if (cm >> j) & 1]
        if len(bits) > MAX_COLOURS:
            raise UnsupportedFormulaError(
                f"Expected at most {MAX_COLOURS} recurrence / persistence marks in one "
                f"strongly connected component for the builtin backend, got {len(bits)} "
                f"for {shorten(str(f))}. Use backend='spot' (pip install \"ltlrl[spot]\").")
        sub = np.arange(1 << len(bits), dtype=np.int64)
        xs = np.zeros(len(sub), dtype=np.int64)
        for i, j in enumerate(bits):
            xs |= ((sub >> i) & 1) << j
        status = np.repeat(base[state][None, :], len(sub), axis=0)
        for j, c in enumerate(live):
            r = int(res[state, c])
            if r == true_id or r == false_id:
                status[:, c] = r == true_id
            else:
                inside = ((xs >> j) & 1).astype(bool)
                status[:, c] = inside if kinds_buchi[j] else ~inside
        out = _evaluate(structure, status) if components else np.ones(len(sub), bool)
        return dict(zip(xs.tolist(), out.tolist()))

    # A run ends in a strongly connected component of the raw automaton, where the
    # acceptance over the colours seen infinitely often is fixed: per component, a single
    # generalised Rabin pair "Fin(B) & Inf(r_1) & ... & Inf(r_m)" (G F a & G F b & G !o,
    # F G a & G F b) needs only a counter over r_1..r_m (priorities 1: B seen, 2: counter
    # complete, 3: else); anything else (G F a | G F b) the latest-appearance record over
    # the component's colours.
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    n_masks = table.shape[1]
    src = np.repeat(np.arange(n_raw), n_masks)
    adj = csr_matrix((np.ones(src.size, dtype=np.int8), (src, table.reshape(-1))),
                     shape=(n_raw, n_raw))
    n_scc, scc = connected_components(adj, directed=True, connection="strong")
    scc_colours = np.zeros(n_scc, dtype=np.int64)
    np.bitwise_or.at(scc_colours, scc, colours)
    scc_rep = np.full(n_scc, -1, dtype=np.int64)
    scc_rep[scc[::-1]] = np.arange(n_raw)[::-1]  # the first state of each component
    modes: dict[int, tuple] = {}

    def mode_of(t: int) -> tuple:
        lab = int(scc[t])
        hit = modes.get(lab)
        if hit is None:
            cm, rep_state = int(scc_colours[lab]), int(scc_rep[lab])
            acc = acceptance_table(rep_state, cm)
            # colours whose visits never change the verdict here are left out
            for j in range(k):
                if (cm >> j) & 1 and all(v == acc[x ^ (1 << j)] for x, v in acc.items()):
                    cm &= ~(1 << j)
            acc = {x: v for x, v in acc.items() if x & ~cm == 0}
            subs = list(acc)
            good = [x for x in subs if acc[x]]
            if not good:
                hit = ("pair", (), cm, False)
            else:
                need, union = cm, 0
                for x in good:
                    need &= x
                    union |= x
                banned = cm & ~union
                if all(acc[x] == ((x & need) == need and not x & banned) for x in subs):
                    hit = ("pair", tuple(c for c in range(k) if (need >> c) & 1), banned,
                           True)
                else:
                    hit = ("tree", _ZielonkaTree(cm, acc), cm)
            modes[lab] = hit
        return hit

    def enter(t: int, mem) -> tuple[tuple, int]:
        """The state (t, memory) entered from memory ``mem`` (None: from another
        component), and its priority."""
        mode = mode_of(t)
        cs = int(colours[t])
        if mode[0] == "pair":
            _, need, banned, ok = mode
            j = 0 if mem is None or mem == len(need) else mem
            while j < len(need) and (cs >> need[j]) & 1:
                j += 1
            p = 1 if (cs & banned or not ok) else (2 if j == len(need) else 3)
            return (t, j), p
        _, tree, cm = mode
        return tree.enter(t, cs & cm, mem)

    scc_list = scc.tolist()
    unique_rows = []
    for row in table:
        u, inv = np.unique(row, return_inverse=True)
        unique_rows.append((u.tolist(), inv.reshape(-1)))
    start, p0 = enter(0, None)
    index = {start: 0}
    states = [start]
    prios = [p0]
    rows: list[np.ndarray] = []
    i = 0
    while i < len(states):
        s, mem = states[i]
        uniq, inverse = unique_rows[s]
        ids = np.empty(len(uniq), dtype=np.int64)
        for j, t in enumerate(uniq):
            key, p = enter(t, mem if scc_list[t] == scc_list[s] else None)
            q = index.get(key)
            if q is None:
                q = index[key] = len(states)
                states.append(key)
                prios.append(p)
            ids[j] = q
        rows.append(ids[inverse])
        i += 1
        if len(states) > MAX_PARITY_STATES:
            raise UnsupportedFormulaError(
                f"Expected at most {MAX_PARITY_STATES} parity states in the builtin "
                f"backend, got more for {shorten(str(f))}. Use backend='spot' (pip install "
                f"\"ltlrl[spot]\").")
    lar = np.stack(rows)
    # States on no cycle are visited at most once: their priority does not matter. Give
    # them that of their successor on the empty letter (so that more states merge).
    n_lar = len(states)
    src = np.repeat(np.arange(n_lar), n_masks)
    adj = csr_matrix((np.ones(src.size, dtype=np.int8), (src, lar.reshape(-1))),
                     shape=(n_lar, n_lar))
    _, lab = connected_components(adj, directed=True, connection="strong")
    size = np.bincount(lab)
    transient = (size[lab] == 1) & ~(lar == np.arange(n_lar)[:, None]).any(axis=1)

    def settle(prio: np.ndarray) -> np.ndarray:
        for _ in range(min(n_lar, 64)):
            new_prio = np.where(transient, prio[lar[:, 0]], prio)
            if np.array_equal(new_prio, prio):
                break
            prio = new_prio
        # Normalise: the least priority becomes 0 or 1 (same parity).
        return prio - (prio.min() - prio.min() % 2)

    # Moore minimisation with the record's priorities and with the reduced ones (either
    # may merge more): the smaller quotient is kept
    raw_prio = np.array(prios, dtype=np.int64)
    best = None
    for prio in (settle(raw_prio), settle(_reduce_parity(lar, raw_prio))):
        blocks = _refine(lar, prio)
        if best is None or blocks.max() < best[0].max():
            best = (blocks, prio)
    blocks, prio = best
    n_blocks = int(blocks.max()) + 1
    rep, quotient, renum = _block_numbering(blocks, lar)
    final_table = np.empty((n_blocks, lar.shape[1]), dtype=np.int64)
    node_attrs: list[dict] = [{} for _ in range(n_blocks)]
    residual_memo: dict[int, Formula] = {}

    def residual_of(s: int) -> Formula:
        hit = residual_memo.get(s)
        if hit is None:
            parts = []
            for c, r in enumerate(res[s].tolist()):
                if r >= 0:
                    parts.append(prog.formula_of(r))
                elif kind[c] == "buchi" or isinstance(bps[c], _AfterMonitor):
                    parts.append(bps[c].formula(r))
                else:
                    parts.append(nnf(Not(bps[c].formula(r)), False))
            hit = residual_memo[s] = _substitute(structure, parts)
        return hit

    for b in range(n_blocks):
        q = int(rep[b])
        final_table[renum[b]] = renum[quotient[b]]
        s = states[q][0]
        r = f if s == 0 else residual_of(s)
        node_attrs[renum[b]] = {"priority": int(prio[q]), "residual": r}

    edge_factory = _edge_factory(order, final_table)

    return Automaton._from_backend(initial=0, atoms=order, acceptance="parity",
                                   node_attrs=node_attrs, table=final_table,
                                   edge_factory=edge_factory, formula=f, backend="builtin")


class _ZielonkaTree:
    """The Zielonka tree of an Emerson-Lei condition (``acc``: colour set -> accepted, for
    the subsets of ``cm``) and the parity automaton it gives (Casares, Colcombet and
    Fijalkow 2021: the memory is a leaf, the priority the depth of the node the letter
    stays in, which is optimal among such conversions).

    A node is a colour set ``C``; its children are the maximal ``D`` within ``C`` with
    ``acc(D) != acc(C)``. Reading a state with colours ``cs`` from the leaf ``l``: ``n`` is
    the deepest ancestor of ``l`` whose set contains ``cs``; the priority is ``depth(n)``
    (plus one if the root rejects: min even), and the memory moves to the leftmost leaf of
    the child of ``n`` after the one containing ``l`` (cyclically), or stays at ``l`` if
    ``n`` is ``l``. The least depth seen infinitely often is that of the deepest node
    containing the colours seen infinitely often, ``T``, whose acceptance is ``acc(T)``.
    """

    def __init__(self, cm: int, acc: dict[int, bool]) -> None:
        self.label: list[int] = []
        self.children: list[list[int]] = []
        self.parent: list[int] = []
        self.depth: list[int] = []
        self.root_acc = acc[cm]
        stack = [(cm, -1)]
        while stack:
            c, par = stack.pop()
            node = len(self.label)
            self.label.append(c)
            self.children.append([])
            self.parent.append(par)
            self.depth.append(0 if par < 0 else self.depth[par] + 1)
            if par >= 0:
                self.children[par].append(node)
            flip = [d for d in acc if d & ~c == 0 and d != c and acc[d] != acc[c]]
            flip.sort(key=lambda d: -d.bit_count())
            maximal: list[int] = []
            for d in flip:
                if not any(d & ~m == 0 for m in maximal):
                    maximal.append(d)
            for d in reversed(maximal):  # pushed in reverse: children in order
                stack.append((d, node))
        self.leaf_of = [self._leftmost(n) for n in range(len(self.label))]

    def _leftmost(self, n: int) -> int:
        while self.children[n]:
            n = self.children[n][0]
        return n

    def enter(self, t: int, cs: int, mem) -> tuple[tuple, int]:
        """The state ``(t, (leaf, node))`` entered from memory ``mem`` (``None``: from
        another component) on colours ``cs``, and its priority."""
        leaf = self.leaf_of[0] if mem is None else mem[0]
        n, below = leaf, -1
        while self.label[n] & cs != cs:
            n, below = self.parent[n], n
        if below >= 0:
            kids = self.children[n]
            leaf = self.leaf_of[kids[(kids.index(below) + 1) % len(kids)]]
        return (t, (leaf, n)), self.depth[n] + (0 if self.root_acc else 1)


def _reduce_parity(table: np.ndarray, prio: np.ndarray) -> np.ndarray:
    """Priorities (parity min even) with the same accepting cycles and as few distinct
    values as the graph allows (Carton and Maceiras 1999), so that Moore minimisation
    merges more states. In each strongly connected component, the states of the least
    priority ``m`` get the largest value of ``m``'s parity not above what the rest of the
    component (recursively, without them) gets; the least priority of every cycle keeps
    its parity. States on no cycle keep theirs."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    new = prio.copy()
    top = 2 * int(prio.max(initial=0)) + 4
    n = len(prio)
    src = np.repeat(np.arange(n), table.shape[1])
    dst = table.reshape(-1)
    # frames (nodes, fill): fill is None at the top, else (members, m) of the component
    # whose states of priority m the frame's value goes to; children follow parents
    work: list = [(np.arange(n), None)]
    order: list = []
    while work:
        nodes, fill = work.pop()
        inside = np.zeros(n, dtype=bool)
        inside[nodes] = True
        keep = inside[src] & inside[dst]
        pos = np.full(n, -1, dtype=np.int64)
        pos[nodes] = np.arange(len(nodes))
        adj = csr_matrix((np.ones(int(keep.sum()), dtype=np.int8),
                          (pos[src[keep]], pos[dst[keep]])), shape=(len(nodes), len(nodes)))
        _, lab = connected_components(adj, directed=True, connection="strong")
        size = np.bincount(lab)
        loop = np.zeros(len(size), dtype=bool)
        coo = adj.tocoo()
        loop[lab[coo.row[coo.row == coo.col]]] = True
        cyclic = (size > 1) | loop
        order.append((nodes, lab, cyclic, fill))
        for c in np.flatnonzero(cyclic):
            members = nodes[lab == c]
            m = int(prio[members].min())
            work.append((members[prio[members] != m], (members, m)))
    for nodes, lab, cyclic, fill in reversed(order):
        inner = [int(new[nodes[lab == c]].min()) for c in np.flatnonzero(cyclic)]
        if fill is None:
            continue
        members, m = fill
        k = min(inner, default=top)
        val = k if k % 2 == m % 2 else k - 1
        trivial = nodes[~cyclic[lab]] if len(nodes) else nodes
        new[members[prio[members] == m]] = val
        new[trivial] = val
    # runs of values of one parity merge (the least value of a cycle keeps its parity)
    values = np.unique(new)
    compact = {}
    level = int(values[0]) % 2 if len(values) else 0
    for v in values.tolist():
        if v % 2 != level % 2:
            level += 1
        compact[v] = level
    return np.array([compact[v] for v in new.tolist()], dtype=np.int64)


# ---------------------------------------------------------------------- lifting
def _prefix_independent(f: Formula, memo: dict) -> bool:
    """Syntactically prefix-independent (``w |= f`` iff ``u w |= f`` for every finite
    ``u``): ``G F a``, ``F G a``, constants, and ``X``, ``F``, ``G``, ``&``, ``|`` of such."""
    hit = memo.get(f)
    if hit is None:
        op = f.op
        if (op in ("true", "false") or (op == "G" and f.args[0].op == "F")
                or (op == "F" and f.args[0].op == "G")):
            hit = True
        elif op in ("X", "F", "G", "&", "|"):
            hit = all(_prefix_independent(a, memo) for a in f.args)
        else:
            hit = False
        memo[f] = hit
    return hit


def _lift(f: Formula, memo: dict, pi: dict) -> Formula:
    """An equivalent formula (infinite words, negation normal form) with recurrence and
    persistence pulled up to the Boolean structure, so that more formulas split into
    components of the builtin fragment. Rules (each a language equivalence): ``F`` over
    ``|`` and ``G`` over ``&``; for a prefix-independent ``r``: ``X r = F r = G r = r``,
    ``F(a & r) = F a & r``, ``G(a | r) = G a | r``; ``F G(a | F b) = F G a | G F b``,
    ``G F(a & G b) = G F a & F G b``, ``F G(a & b) = F G a & F G b``, ``G F(a | b) = G F a |
    G F b``, ``F F a = F a``, ``G G a = G a``, ``(G a) U b = b | (G a & F b)``, ``(G a) W b
    = b | G a`` and their duals."""
    hit = memo.get(f)
    if hit is not None:
        return hit
    op = f.op
    args = [_lift(a, memo, pi) for a in f.args]

    def again(g: Formula) -> Formula:
        return _lift(g, memo, pi)

    if op in ("&", "|"):
        out = _mk(op, args)
    elif op == "X":
        out = args[0] if _prefix_independent(args[0], pi) else Formula("X", (args[0],))
    elif op in ("F", "G"):
        a = args[0]
        spread, keep = ("|", "&") if op == "F" else ("&", "|")
        dual = "G" if op == "F" else "F"
        if _prefix_independent(a, pi) or a.op == op:
            out = a
        elif a.op == spread:
            out = _mk(spread, [again(Formula(op, (x,))) for x in a.args])
        elif a.op == keep and any(_prefix_independent(x, pi) for x in a.args):
            ind = [x for x in a.args if _prefix_independent(x, pi)]
            rest = [x for x in a.args if not _prefix_independent(x, pi)]
            out = _mk(keep, [again(Formula(op, (_mk(keep, rest),)))] + ind)
        elif a.op == dual and a.args[0].op == op:  # F G F b = G F b
            out = a
        elif a.op == dual and a.args[0].op == keep:
            # F G(a | F b) = F G a | G F b; G F(a & G b) = G F a & F G b
            inner = a.args[0].args
            moved = [x for x in inner if x.op == op]
            rest = [x for x in inner if x.op != op]
            if moved and rest:
                out = _mk(keep, [again(Formula(op, (Formula(dual, (_mk(keep, rest),)),)))]
                          + [again(Formula(dual, (x,))) for x in moved])
            else:
                out = Formula(op, (a,))
        elif a.op == dual and a.args[0].op == spread:
            # F G(a & b) = F G a & F G b; G F(a | b) = G F a | G F b
            out = _mk(spread, [again(Formula(op, (Formula(dual, (x,)),)))
                               for x in a.args[0].args])
        elif a.op == dual and a.args[0].op == dual:  # F G G a = F G a
            out = again(Formula(op, (a.args[0],)))
        else:
            out = Formula(op, (a,))
    elif op in ("U", "W") and args[0].op == "G":
        # (G a) U b = b | (G a & F b); (G a) W b = b | G a
        b = args[1]
        out = _mk("|", [b, _mk("&", [args[0], again(Formula("F", (b,)))])
                        if op == "U" else args[0]])
    elif op in ("R", "M") and args[0].op == "F":
        # (F a) R b = b & (F a | G b); (F a) M b = b & F a
        b = args[1]
        out = _mk("&", [b, _mk("|", [args[0], again(Formula("G", (b,)))])
                        if op == "R" else args[0]])
    elif args:
        out = Formula(op, tuple(args))
    else:
        out = f
    memo[f] = out
    return out


def _triggered(c: Formula) -> tuple[str, Formula, Formula] | None:
    """``G(p | G psi)`` (``p`` propositional, ``psi`` co-safe; ``G(a -> G(b -> F c))``):
    ``("buchi", p, psi)``; its dual ``F(p & F phi)`` (``phi`` safe): ``("cobuchi", !p,
    !phi)`` in negation normal form; else ``None``."""
    if c.op not in ("G", "F") or c.args[0].op != ("|" if c.op == "G" else "&"):
        return None
    parts = c.args[0].args
    inner = [x for x in parts if x.op == c.op
             and (x.args[0].is_cosafe() if c.op == "G" else x.args[0].is_safety())]
    props = [x for x in parts if x.is_propositional()]
    if len(inner) != 1 or len(props) != len(parts) - 1:
        return None
    if c.op == "G":
        return "buchi", _mk("|", props), inner[0].args[0]
    return "cobuchi", nnf(Not(_mk("&", props)), False), nnf(Not(inner[0].args[0]), False)


def _excused(c: Formula) -> tuple[str, Formula, Formula] | None:
    """``G(psi | G s)`` (``psi`` co-safe, ``s`` propositional; ``G((a & F b) -> (!c U
    b))``): ``("buchi", psi, s)``; its dual ``F(phi & F p)`` (``phi`` safe, ``p``
    propositional): ``("cobuchi", !phi, !p)`` in negation normal form; else ``None``."""
    if c.op not in ("G", "F") or c.args[0].op != ("|" if c.op == "G" else "&"):
        return None
    parts = c.args[0].args
    excuse = [x for x in parts if x.op == c.op and x.args[0].is_propositional()]
    rest = [x for x in parts if not (x.op == c.op and x.args[0].is_propositional())]
    if len(excuse) != 1 or not rest:
        return None
    if c.op == "G":
        psi = _mk("|", rest)
        return ("buchi", psi, excuse[0].args[0]) if psi.is_cosafe() else None
    phi = _mk("&", rest)
    if not phi.is_safety():
        return None
    return "cobuchi", nnf(Not(phi), False), nnf(Not(excuse[0].args[0]), False)


def _released(c: Formula) -> tuple[str, Formula, Formula] | None:
    """``p R psi`` (``p`` propositional, ``psi`` co-safe: ``psi`` at every letter up to the
    first where ``p`` holds): ``("buchi", psi, p)``; its dual ``p U phi`` (``phi`` safe;
    ``a U (b & G c)``): ``("cobuchi", !phi, !p)`` in negation normal form; else ``None``."""
    if c.op == "R" and c.args[0].is_propositional() and c.args[1].is_cosafe():
        return "buchi", c.args[1], c.args[0]
    if c.op == "U" and c.args[0].is_propositional() and c.args[1].is_safety():
        return "cobuchi", nnf(Not(c.args[1]), False), nnf(Not(c.args[0]), False)
    return None


def _omega_supported(c: Formula) -> bool:
    """Whether ``c`` is a component the builtin backend translates over infinite words."""
    if c.is_cosafe() or c.is_safety():
        return True
    while c.op == "X":
        c = c.args[0]
    return ((c.op == "G" and c.args[0].is_cosafe())
            or (c.op == "F" and c.args[0].is_safety()) or _triggered(c) is not None
            or _excused(c) is not None or _released(c) is not None)


# ---------------------------------------------------------------------- master theorem
def _fold(op: str, args: list[Formula]) -> Formula:
    """``op(args)`` with the constant laws of LTL over infinite words (``G true = true``,
    ``a U false = false``, ``F F a = F a``, ...)."""
    if op in ("&", "|"):
        return _mk(op, args)
    if op == "X":
        a = args[0]
        return a if a.op in ("true", "false") else Formula("X", (a,))
    if op in ("F", "G"):
        a = args[0]
        return a if a.op in ("true", "false") or a.op == op else Formula(op, (a,))
    a, b = args
    if op == "U":  # b | (a & X(a U b))
        if b.op in ("true", "false") or a.op == "false":
            return b
        return _fold("F", [b]) if a.op == "true" else Formula("U", (a, b))
    if op == "W":
        if b.op == "true" or a.op == "true":
            return TRUE
        if a.op == "false":
            return b
        return _fold("G", [a]) if b.op == "false" else Formula("W", (a, b))
    if op == "R":  # b & (a | X(a R b))
        if b.op in ("true", "false") or a.op == "true":
            return b
        return _fold("G", [b]) if a.op == "false" else Formula("R", (a, b))
    # M: b & (a | X[!](a M b))
    if b.op == "false" or a.op == "false":
        return FALSE
    if a.op == "true":
        return b
    return _fold("F", [a]) if b.op == "true" else Formula("M", (a, b))


_MU_OPS = ("F", "U", "M")
_NU_OPS = ("G", "R", "W")


def _nu_of(g: Formula, xs: frozenset, memo: dict) -> Formula:
    """``g[X]_nu`` (Esparza, Kretinsky, Sickert 2020): the mu-subformulas in ``X`` (assumed
    to hold infinitely often) by their weak versions (``F a -> true``, ``U -> W``, ``M ->
    R``), the others by ``false``: a syntactically safe formula."""
    return _guessed(g, xs, True, memo)


def _mu_of(g: Formula, ys: frozenset, memo: dict) -> Formula:
    """``g[Y]_mu``: the nu-subformulas in ``Y`` (assumed to hold from some point on) by
    ``true``, the others by their strong versions (``G a -> false``, ``W -> U``, ``R ->
    M``): a syntactically co-safe formula."""
    return _guessed(g, ys, False, memo)


def _guessed(g: Formula, chosen: frozenset, to_nu: bool, memo: dict) -> Formula:
    """``g[chosen]_nu`` (``to_nu``) or ``g[chosen]_mu``, memoised in ``memo``."""
    hit = memo.get(g)
    if hit is None:
        op = g.op
        ops, swap = ((_MU_OPS, {"U": "W", "M": "R"}) if to_nu
                     else (_NU_OPS, {"W": "U", "R": "M"}))
        if not g.args or op == "!":
            hit = g
        elif op in ops and (g in chosen) != to_nu:  # nu: not guessed; mu: guessed
            hit = FALSE if to_nu else TRUE
        elif op in ops and op in ("F", "G"):  # F a -> true (nu), G a -> false (mu)
            hit = TRUE if to_nu else FALSE
        else:
            args = [_guessed(a, chosen, to_nu, memo) for a in g.args]
            hit = _fold(swap.get(op, op) if op in ops else op, args)
        memo[g] = hit
    return hit


def _scoped(g: Formula) -> tuple[list[Formula], list[Formula]]:
    """The mu-subformulas of ``g`` in the scope of a nu-operator and the nu-subformulas in
    the scope of a mu-operator (only they can matter in the Master Theorem: a
    mu-subformula outside every ``G``/``R``/``W`` is unrolled finitely often, a
    nu-subformula outside every ``F``/``U``/``M`` appears in no ``psi[Y]_mu``)."""
    mus: dict[Formula, None] = {}
    nus: dict[Formula, None] = {}
    seen: set[tuple[Formula, bool, bool]] = set()
    stack = [(g, False, False)]
    while stack:
        h, under_nu, under_mu = stack.pop()
        if (h, under_nu, under_mu) in seen:
            continue
        seen.add((h, under_nu, under_mu))
        if h.op in _MU_OPS and under_nu:
            mus[h] = None
        if h.op in _NU_OPS and under_mu:
            nus[h] = None
        for a in h.args:
            stack.append((a, under_nu or h.op in _NU_OPS, under_mu or h.op in _MU_OPS))
    return list(mus), list(nus)


def _goal(m: Formula) -> Formula:
    """For a mu-formula: ``G F m == G F goal`` (``F a``: ``a``; ``a U b``: ``b``; ``a M b``:
    ``a & b``)."""
    return m.args[0] if m.op == "F" else m.args[1] if m.op == "U" else _mk("&", list(m.args))


def _core(n: Formula) -> Formula:
    """For a nu-formula: ``F G n == F G core`` (``G a``: ``a``; ``a R b``: ``b``; ``a W b``:
    ``a | b``)."""
    return n.args[0] if n.op == "G" else n.args[1] if n.op == "R" else _mk("|", list(n.args))


def _gf_implies(a: Formula, b: Formula, depth: int = 0) -> bool:
    """Syntactic sufficient check of ``G F a -> G F b``."""
    if a == b or b == TRUE:
        return True
    if depth > 12:
        return False
    d = depth + 1
    if b.op == "|" and any(_gf_implies(a, x, d) for x in b.args):
        return True
    if b.op in ("X", "F", "U") and _gf_implies(a, b.args[-1], d):
        return True
    if a.op == "&":
        return any(_gf_implies(x, b, d) for x in a.args)
    if a.op == "X" or a.op in _MU_OPS:
        return _gf_implies(a.args[0] if a.op == "X" else _goal(a), b, d)
    return False


def _fg_implies(a: Formula, b: Formula, depth: int = 0) -> bool:
    """Syntactic sufficient check of ``F G a -> F G b``."""
    if a == b or b == TRUE:
        return True
    if depth > 12:
        return False
    d = depth + 1
    if b.op == "&":
        return all(_fg_implies(a, x, d) for x in b.args)
    if b.op == "|" and any(_fg_implies(a, x, d) for x in b.args):
        return True
    if (b.op == "X" or b.op in _NU_OPS) and _fg_implies(
            a, b.args[0] if b.op == "X" else _core(b), d):
        return True
    if a.op == "&":
        return any(_fg_implies(x, b, d) for x in a.args)
    if a.op == "X" or a.op in _NU_OPS:
        return _fg_implies(a.args[0] if a.op == "X" else _core(a), b, d)
    return False


def _gf(a: Formula) -> Formula:
    """``G F a`` simplified: ``G F(b U c) = G F c``, ``G F(b M c) = G F(b & c)``, ``G F X b =
    G F F b = G F b``, constants."""
    while a.op in ("X", "F", "U", "M"):
        a = _goal(a) if a.op in _MU_OPS else a.args[0]
    return a if a.op in ("true", "false") else Formula("G", (Formula("F", (a,)),))


def _fg(a: Formula) -> Formula:
    """``F G a`` simplified: ``F G(b R c) = F G c``, ``F G(b W c) = F G(b | c)``, ``F G X b
    = F G G b = F G b``, ``F G(b & c) = F G b & F G c``, constants."""
    while a.op in ("X", "G", "R", "W"):
        a = _core(a) if a.op in _NU_OPS else a.args[0]
    if a.op == "&":
        return _mk("&", [_fg(x) for x in a.args])
    return a if a.op in ("true", "false") else Formula("F", (Formula("G", (a,)),))


#: at most this many mu / nu subformulas in scope (2**n pairs (X, Y)) for one component
MAX_MASTER = 10


def _master(c: Formula, placeholders: dict) -> Formula:
    """``c`` (negation normal form, infinite words) as the disjunction of the Master
    Theorem (Esparza, Kretinsky, Sickert, J. ACM 2020, Thm. 5.7?): ``w |= c`` iff for some
    ``X`` (mu-subformulas) and ``Y`` (nu-subformulas) (1) ``w_i |= af(c, w_0..i)[X]_nu``
    for some ``i``, (2) ``G F psi[Y]_mu`` for ``psi`` in ``X`` and (3) ``F G psi[X]_nu`` for
    ``psi`` in ``Y``. (2) and (3) are recurrence / persistence components; (1) is a
    placeholder atom, registered in ``placeholders`` as ``(c, X)``, that becomes an
    :class:`_AfterMonitor`. Pairs whose conditions are implied by another pair's are left
    out (``X`` smaller and conditions a superset: (1) is monotone in ``X``)."""
    mus, nus = _scoped(c)
    if len(mus) + len(nus) > MAX_MASTER:
        raise UnsupportedFormulaError(
            f"Expected at most {MAX_MASTER} F/U/M subformulas under G/R/W and G/R/W "
            f"subformulas under F/U/M together in one part for the builtin backend, got "
            f"{len(mus) + len(nus)} in {_shown(c)}. Use backend='spot' (pip install "
            f"\"ltlrl[spot]\").")
    # The exact sets (X = the mu-subformulas true infinitely often, Y = the nu-subformulas
    # true from some point on) satisfy the conditions; they are closed under the
    # implications G F psi -> G F psi' and F G psi -> F G psi' (and F G psi -> G F psi'),
    # so only closed sets are tried.
    gf_next = [[j for j, m in enumerate(mus) if j != i and _gf_implies(mi, m)]
               for i, mi in enumerate(mus)]
    fg_next = [[j for j, n in enumerate(nus) if j != i and _fg_implies(ni, n)]
               for i, ni in enumerate(nus)]
    fg_gf = [[j for j, m in enumerate(mus) if _gf_implies(_core(ni), m)]
             for ni in nus]
    def implied(c1: Formula, c2: Formula) -> bool:  # c1 -> c2 (both G F or F G)
        if c1 == c2:
            return True
        if c1.op == c2.op == "G":
            return _gf_implies(c1.args[0].args[0], c2.args[0].args[0])
        if c1.op == c2.op == "F":
            return _fg_implies(c1.args[0].args[0], c2.args[0].args[0])
        return False

    pairs: list[tuple[frozenset, frozenset]] = []
    for xb in range(1 << len(mus)):
        if any((xb >> i) & 1 and any(not (xb >> j) & 1 for j in gf_next[i])
               for i in range(len(mus))):
            continue
        xs = frozenset(m for j, m in enumerate(mus) if (xb >> j) & 1)
        nu_memo: dict = {}
        for yb in range(1 << len(nus)):
            if any((yb >> i) & 1 and (any(not (yb >> j) & 1 for j in fg_next[i])
                                      or any(not (xb >> j) & 1 for j in fg_gf[i]))
                   for i in range(len(nus))):
                continue
            ys = frozenset(n for j, n in enumerate(nus) if (yb >> j) & 1)
            mu_memo: dict = {}
            conds = []
            for psi in xs:
                conds.append(_gf(_mu_of(psi, ys, mu_memo)))
            for psi in ys:
                fg = _fg(_nu_of(psi, xs, nu_memo))
                conds.extend(fg.args if fg.op == "&" else [fg])
            if any(x == FALSE for x in conds):
                continue
            conds = [x for x in dict.fromkeys(conds) if x != TRUE]
            # a condition implied by another one of the pair is left out
            conds = [x for i, x in enumerate(conds)
                     if not any(j != i and implied(y, x) and (not implied(x, y) or j < i)
                                for j, y in enumerate(conds))]
            pairs.append((xs, frozenset(conds)))

    def weaker(a: tuple, b: tuple) -> bool:  # pair b implies pair a
        return a[0] >= b[0] and all(any(implied(y, x) for y in b[1]) for x in a[1])

    kept: list[tuple[frozenset, frozenset]] = []
    for i, pr in enumerate(pairs):
        if not any(j != i and weaker(other, pr) and (not weaker(pr, other) or j < i)
                   for j, other in enumerate(pairs)):
            kept.append(pr)
    disjuncts = []
    for xs, cs in kept:
        key = (c, xs)
        hold = placeholders.get(key)
        if hold is None:
            hold = Formula._make("ap", (), f"\x00af{len(placeholders)}")
            placeholders[key] = hold
        disjuncts.append(_mk("&", [hold] + sorted(cs, key=str)))
    return _mk("|", disjuncts)


class _AfterMonitor(_MarkedStates):
    """Deterministic co-Büchi automaton of condition (1) of the Master Theorem, "``w_i |=
    af(c, w_0..i)[X]_nu`` for some ``i``" (see :func:`_master`).

    A state is ``(a, s)``: ``a`` the residual of ``c`` (the after-function), ``s`` the
    residual of the safety check of ``af(c, w_0..j)[X]_nu`` started at the last reset
    ``j``. When ``s`` becomes ``false`` the check failed (the condition is false at ``j``)
    and restarts on the current residual: the state is *marked*. ``[X]_nu`` commutes with
    progression up to implication (``af(g[X]_nu, u) -> af(g, u)[X]_nu``), so once the
    condition holds at ``i`` it holds at every later position: the condition holds iff
    finitely many checks fail (co-Büchi, exact). ``a = true`` or ``s = true``: the condition
    holds for ever (the ``true`` sink); ``a = false``: it never will (the ``false`` sink).
    """

    def __init__(self, prog: _Progression, c: Formula, xs: frozenset) -> None:
        self.prog = prog
        self.c = c
        self.xs = xs
        self.nu_memo: dict = {}
        self.res_nu: dict[int, int] = {}
        self.states: list[tuple[int, int, bool]] = []
        self.index: dict[tuple[int, int, bool], int] = {}
        self.cache: dict[int, np.ndarray] = {}

    def nu(self, r: int) -> int:
        """Residual id of ``r[X]_nu``."""
        hit = self.res_nu.get(r)
        if hit is None:
            prog = self.prog
            out = _FALSE_DNF
            for clause in prog.res[r]:
                acc = _TRUE_DNF
                cl = clause
                while cl and acc:
                    low = cl & -cl
                    node = _nu_of(prog.obls[low.bit_length() - 1][0], self.xs, self.nu_memo)
                    if node == FALSE:
                        acc = _FALSE_DNF
                    elif node != TRUE:
                        acc = _and(acc, frozenset((prog.obligation(node, True),)))
                    cl ^= low
                out = _or(out, acc)
            hit = self.res_nu[r] = prog.residual_id(out)
        return hit

    def start(self, true_id: int, false_id: int, dead: int) -> None:
        self.true_id, self.false_id = true_id, false_id
        a = self.prog.residual_id(frozenset((self.prog.obligation(self.c, True),)))
        self.initial = self._state(a, self.nu(a), False)

    def _state(self, a: int, s: int, flag: bool) -> int:
        if a == self.true_id or s == self.true_id:
            return self.true_id
        if a == self.false_id:
            return self.false_id
        return self._intern((a, s, flag))

    def successors(self, sid: int, gather) -> np.ndarray:
        hit = self.cache.get(sid)
        if hit is not None:
            return hit
        prog = self.prog
        a, s, _ = self.states[-1 - sid]
        pa, ta = prog.table(a)
        ps, ts = prog.table(s)
        pairs, inverse = np.unique(np.stack([ta[gather(pa)], ts[gather(ps)]], axis=1),
                                   axis=0, return_inverse=True)
        ids = np.empty(len(pairs), dtype=np.int64)
        for j, (a2, s2) in enumerate(pairs.tolist()):
            if s2 == self.false_id and a2 != self.false_id:
                ids[j] = self._state(a2, self.nu(a2), True)
            else:
                ids[j] = self._state(a2, s2, False)
        out = ids[inverse.reshape(-1)]
        self.cache[sid] = out
        return out

    def formula(self, sid: int) -> Formula:
        """The after-function part ``a`` (the pairs of :func:`_master` together have the
        language of ``a``)."""
        return self.prog.formula_of(self.states[-1 - sid][0])


# ---------------------------------------------------------------------- structure
@dataclass(frozen=True)
class _Node:
    op: str  # "&", "|" or "comp"
    args: tuple = ()
    index: int = -1


def _decompose(f: Formula, comps: dict[Formula, int],
               memo: dict[int, _Node] | None = None) -> _Node:
    """The Boolean structure of ``f`` over its components (a DAG of :class:`_Node`, one
    node per distinct sub-formula: linear for the hash-consed output of :func:`nnf`)."""
    if memo is None:
        memo = {}
    hit = memo.get(id(f))
    if hit is not None:
        return hit[0]
    op = f.op
    if op in ("&", "|"):
        kids = []
        for c in f.args:  # a loop, not a generator: one frame per level of nesting
            kids.append(_decompose(c, comps, memo))
        out = _Node(op, tuple(kids))
    elif op in ("X", "X[!]") and f.args[0].op in ("&", "|"):
        inner = f.args[0]
        out = _decompose(_mk(inner.op, [Formula(op, (c,)) for c in inner.args]), comps, memo)
    else:
        out = _Node("comp", index=comps.setdefault(f, len(comps)))
    memo[id(f)] = (out, f)  # f kept alive, so its id stays unique
    return out


def _evaluate(node: _Node, status: np.ndarray, memo: dict | None = None) -> np.ndarray:
    """Boolean structure over components; ``status`` is (n_states, n_components) bool.
    Shared nodes are evaluated once."""
    if node.op == "comp":
        return status[:, node.index]
    if memo is None:
        memo = {}
    hit = memo.get(id(node))
    if hit is not None:
        return hit
    out = None
    for c in node.args:
        v = _evaluate(c, status, memo)
        out = v.copy() if out is None else (out & v) if node.op == "&" else (out | v)
    memo[id(node)] = out
    return out


def _substitute(node: _Node, parts: list[Formula], memo: dict | None = None) -> Formula:
    if node.op == "comp":
        return parts[node.index]
    if memo is None:
        memo = {}
    hit = memo.get(id(node))
    if hit is None:
        kids = []
        for c in node.args:
            kids.append(_substitute(c, parts, memo))
        hit = memo[id(node)] = _mk(node.op, kids)
    return hit


def _canonical(structure: _Node, key: tuple[int, ...], true_id: int,
               false_id: int) -> tuple[int, ...]:
    """A raw state (component residual ids) with the components that can no longer matter
    replaced by ``false``: the same language, so that the exploration does not multiply
    states the minimisation would merge (``G p1 & ... & G p12``: once one ``G`` fails,
    the others no longer matter; 2**12 raw states without this).

    ``true``/``false`` residuals are absorbing. With them as decided and the others
    unknown, a node of the structure whose three-valued value is decided keeps it for
    ever. If the root is decided, the state is the all-``true`` or all-``false`` tuple;
    else every undecided component that is reached from the root only through decided
    nodes becomes ``false`` (decided nodes do not depend on it, undecided ones do not see
    it)."""
    value: dict[int, bool | None] = {}

    def val(node: _Node) -> bool | None:
        if node.op == "comp":
            r = key[node.index]
            return True if r == true_id else False if r == false_id else None
        if id(node) in value:
            return value[id(node)]
        absorbing = node.op == "|"  # '|' is decided by a true child, '&' by a false one
        out: bool | None = not absorbing
        for c in node.args:
            v = val(c)
            if v is None:
                out = None
            elif v == absorbing:
                out = absorbing
                break
        value[id(node)] = out
        return out

    root = val(structure)
    if root is not None:
        return (true_id if root else false_id,) * len(key)
    live: set[int] = set()
    seen: set[int] = set()
    stack = [structure]
    while stack:
        node = stack.pop()
        for c in node.args:
            if c.op == "comp":
                live.add(c.index)
            elif val(c) is None and id(c) not in seen:
                seen.add(id(c))
                stack.append(c)
    return tuple(r if (i in live or r == true_id or r == false_id) else false_id
                 for i, r in enumerate(key))


def _tree_size(f: Formula, cap: int, memo: dict | None = None) -> int:
    """Number of nodes of ``f`` as a tree (what ``str(f)`` prints), counted on the DAG and
    capped at ``cap``."""
    if memo is None:
        memo = {}
    hit = memo.get(id(f))
    if hit is None:
        hit = 1
        for c in f.args:
            hit += _tree_size(c, cap, memo)
            if hit >= cap:
                hit = cap
                break
        memo[id(f)] = hit
    return hit


# ---------------------------------------------------------------------- minimisation
def _edge_factory(order: tuple[str, ...], table: np.ndarray):
    """The lazy edge builder of an automaton with successor ``table`` ``(n, 2**len(order))``:
    per state, one ``(guard, successor)`` per distinct successor."""
    def edge_factory() -> list[list[tuple[Formula, int]]]:
        out = []
        for row in table:
            out.append([(guard_from_truth(order, row == t), int(t))
                        for t in dict.fromkeys(row.tolist())])
        return out

    return edge_factory


def _block_numbering(blocks: np.ndarray, table: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Representatives, quotient table and BFS numbering of the blocks of a partition.

    ``blocks`` ``(n,)`` block id of every raw state, ``table`` ``(n, n_masks)`` raw successor
    of every state and letter. Returns ``rep`` ``(n_blocks,)`` (the smallest raw state of each
    block represents it), ``quotient`` ``(n_blocks, n_masks)`` successor blocks, and ``renum``
    ``(n_blocks,)`` the block numbers in BFS order from the block of raw state 0 (a
    deterministic numbering)."""
    n_blocks = int(blocks.max()) + 1
    rep = np.full(n_blocks, -1, dtype=np.int64)
    for s in range(len(blocks)):
        if rep[blocks[s]] < 0:
            rep[blocks[s]] = s
    quotient = blocks[table[rep]]
    number = {int(blocks[0]): 0}
    queue = [int(blocks[0])]
    while queue:
        b = queue.pop(0)
        for t in dict.fromkeys(quotient[b].tolist()):
            if t not in number:
                number[t] = len(number)
                queue.append(t)
    renum = np.array([number[b] for b in range(n_blocks)], dtype=np.int64)
    return rep, quotient, renum


def _refine(table: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    """Moore partition refinement: coarsest partition refining ``blocks`` that is
    compatible with ``table`` (n_states, n_letters)."""
    _, blocks = np.unique(blocks, return_inverse=True)
    count = blocks.max() + 1 if len(blocks) else 0
    while True:
        sig = np.concatenate([blocks[:, None], blocks[table]], axis=1)
        _, new = np.unique(sig, axis=0, return_inverse=True)
        new = new.reshape(-1)
        new_count = new.max() + 1
        if new_count == count:
            return new
        blocks, count = new, new_count


def _dax_colouring(table: np.ndarray, accepting: np.ndarray) -> np.ndarray:
    """Even/odd colouring of a weak DBA (Dax, Eisinger, Klaedtke 2007): returns the bool
    array of "final" states whose DFA minimisation is the minimal weak DBA."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    n = table.shape[0]
    rows = np.repeat(np.arange(n), table.shape[1])
    adj = csr_matrix((np.ones(rows.size, dtype=np.int8), (rows, table.reshape(-1))),
                     shape=(n, n))
    adj.sum_duplicates()
    n_scc, label = connected_components(adj, directed=True, connection="strong")
    coo = adj.tocoo()
    cross = label[coo.row] != label[coo.col]
    succ: list[set[int]] = [set() for _ in range(n_scc)]
    for u, v in zip(label[coo.row][cross], label[coo.col][cross]):
        succ[u].add(int(v))
    size = np.bincount(label, minlength=n_scc)
    self_loop = np.zeros(n_scc, dtype=bool)
    diag = coo.row == coo.col
    self_loop[label[coo.row[diag]]] = True
    nontrivial = (size > 1) | self_loop
    scc_acc = np.zeros(n_scc, dtype=bool)
    scc_acc[label[accepting]] = True  # constant on non-trivial SCCs (weak automaton)
    # Topological order of the condensation (successors first).
    order: list[int] = []
    state = np.zeros(n_scc, dtype=np.int8)
    for root in range(n_scc):
        if state[root]:
            continue
        stack = [(root, iter(succ[root]))]
        state[root] = 1
        while stack:
            u, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                stack.pop()
                order.append(u)
            elif not state[nxt]:
                state[nxt] = 1
                stack.append((nxt, iter(succ[nxt])))
    top = 2 * n_scc + 2
    colour = np.zeros(n_scc, dtype=np.int64)
    for c in order:  # successors are coloured before c
        low = min((colour[d] for d in succ[c]), default=top)
        if not nontrivial[c]:
            colour[c] = low
        elif scc_acc[c]:
            colour[c] = low if low % 2 == 0 else low - 1
        else:
            colour[c] = low if low % 2 == 1 else low - 1
    return colour[label] % 2 == 0


# ---------------------------------------------------------------------- translation
#: residuals whose tree has this many nodes are not printed to compare their lengths
_PRINT_CAP = 20_000


def _shown(g: Formula) -> str:
    """``g`` for a message, without printing a huge tree."""
    size = _tree_size(g, _PRINT_CAP)
    if size >= _PRINT_CAP:
        return f"(a sub-formula of at least {_PRINT_CAP} nodes)"
    return shorten(str(g))


def _unsupported(f: Formula, sub: Formula) -> UnsupportedFormulaError:
    return UnsupportedFormulaError(
        f"Expected a formula of the builtin backend's fragment ({FRAGMENT}), got "
        f"{shorten(str(f))} over infinite words, whose part {_shown(sub)} is neither "
        f"syntactically co-safe nor syntactically safe, nor of the recurrence / persistence "
        f"shapes. Use backend='spot' (pip install \"ltlrl[spot]\"), or "
        f"semantics='finite' if the task is episodic.")


def translate_builtin(f: Formula, semantics: str = "infinite") -> Automaton:
    """Translate ``f`` with the builtin backend (see the module docstring).

    Raises :class:`UnsupportedFormulaError` outside the fragment :data:`FRAGMENT`, and when
    a residual would need more than :data:`MAX_CLAUSES` clauses.
    """
    try:
        return _translate_builtin(f, semantics)
    except _ResidualTooLarge as exc:
        raise UnsupportedFormulaError(
            f"Expected residuals of at most {MAX_CLAUSES} clauses in the builtin backend, got "
            f"one of {exc.args[0]} for {shorten(str(f))} (the normal form of long <-> / ^ "
            f"chains under temporal operators is exponential). Use backend='spot' (pip "
            f"install \"ltlrl[spot]\").") from None


def _translate_builtin(f: Formula, semantics: str) -> Automaton:
    if semantics not in ("infinite", "finite"):
        raise ValueError(f"Expected semantics 'infinite' or 'finite', got {semantics!r}")
    finite = semantics == "finite"
    order = tuple(sorted(f.atoms))
    if len(order) > MAX_DENSE_ATOMS:
        raise UnsupportedFormulaError(
            f"Expected at most {MAX_DENSE_ATOMS} atoms for the builtin backend, got "
            f"{len(order)} in {shorten(str(f))}. Use backend='spot' (pip install "
            f"\"ltlrl[spot]\").")
    g, sources = _nnf(f, finite)
    placeholders: dict[tuple[Formula, frozenset], Formula] = {}  # Master Theorem (1)
    comps: dict[Formula, int] = {}
    structure = _decompose(g, comps)
    components = list(comps)
    if not finite and not all(map(_omega_supported, components)):
        lifted = _lift(g, {}, {})
        comps2: dict[Formula, int] = {}
        structure2 = _decompose(lifted, comps2)
        if all(map(_omega_supported, comps2)):
            g, comps, structure, components = lifted, comps2, structure2, list(comps2)
        else:  # the Master Theorem for the parts outside the fragments
            parts = [c if _omega_supported(c) else _master(c, placeholders)
                     for c in comps2]
            comps = {}
            structure = _decompose(_substitute(structure2, parts), comps)
            components = list(comps)
    cosafe = [c.is_cosafe() for c in components]
    prog = _Progression(order, finite)
    prog.sources = sources
    # Recurrence / persistence components (infinite words): kind[k] is "res" (co-safe or
    # safe: a residual), "buchi" (G psi, psi co-safe) or "cobuchi" (F psi, psi safe: the
    # complement of the Büchi component of G !psi); see _Breakpoint.
    kind = ["res"] * len(components)
    bps: dict[int, _Breakpoint] = {}
    monitors = {hold: key for key, hold in placeholders.items()}
    if not finite:
        for k, c in enumerate(components):
            if c in monitors:
                kind[k] = "cobuchi"
                bps[k] = _AfterMonitor(prog, *monitors[c])
                continue
            if c.is_cosafe() or c.is_safety():
                continue
            inner, delay = c, 0
            while inner.op == "X":  # X X G psi: the same, started `delay` letters later
                inner, delay = inner.args[0], delay + 1
            trig = _triggered(inner)
            if inner.op == "G" and inner.args[0].is_cosafe():
                kind[k] = "buchi"
                bps[k] = _Breakpoint(prog, inner.args[0], delay)
            elif inner.op == "F" and inner.args[0].is_safety():
                kind[k] = "cobuchi"
                bps[k] = _Breakpoint(prog, nnf(Not(inner.args[0]), False), delay)
            elif trig is not None:
                kind[k] = trig[0]
                bps[k] = _Breakpoint(prog, trig[2], delay, trig[1])
            elif (exc := _excused(inner)) is not None:
                kind[k] = exc[0]
                bps[k] = _Breakpoint(prog, exc[1], delay, excuse=exc[2])
            elif (rel := _released(inner)) is not None:
                kind[k] = rel[0]
                bps[k] = _Breakpoint(prog, rel[1], delay, stop=rel[2])
            else:
                raise _unsupported(f, c)
    n_masks = 1 << len(order)
    all_masks = np.arange(n_masks, dtype=np.int64)
    gather_cache: dict[tuple[int, ...], np.ndarray] = {}

    def gather(positions: tuple[int, ...]) -> np.ndarray:
        hit = gather_cache.get(positions)
        if hit is None:
            hit = np.zeros(n_masks, dtype=np.int64)
            for j, p in enumerate(positions):
                hit |= ((all_masks >> p) & 1) << j
            gather_cache[positions] = hit
        return hit

    # Initial state: every component as a (strong) obligation of the first letter.
    true_id, false_id = prog.residual_id(_TRUE_DNF), prog.residual_id(_FALSE_DNF)
    for k, bp in bps.items():
        # a dead Büchi component is false for ever; a dead G !psi makes F psi true for ever
        bp.start(true_id, false_id, false_id if kind[k] == "buchi" else true_id)
    init = tuple(bps[k].initial if k in bps else
                 prog.residual_id(frozenset((prog.obligation(c, True),)))
                 for k, c in enumerate(components))
    canon_cache: dict[tuple[int, ...], tuple[int, ...]] = {}

    def canon(key: tuple[int, ...]) -> tuple[int, ...]:
        hit = canon_cache.get(key)
        if hit is None:
            hit = key
            if len(key) > 1 and (true_id in key or false_id in key):
                hit = _canonical(structure, key, true_id, false_id)
            canon_cache[key] = hit
        return hit

    index = {init: 0}
    states = [init]
    rows: list[np.ndarray] = []
    i = 0
    while i < len(states):
        st = states[i]
        succ = np.empty((len(components), n_masks), dtype=np.int64)
        for k, rid in enumerate(st):
            if k in bps and rid < 0:
                succ[k] = bps[k].successors(rid, gather)
                continue
            positions, tab = prog.table(rid)
            succ[k] = tab[gather(positions)]
        if len(components) == 1:
            uniq, inverse = np.unique(succ[0], return_inverse=True)
            keys = [(int(u),) for u in uniq]
        else:
            uniq, inverse = np.unique(succ.T, axis=0, return_inverse=True)
            keys = list(map(tuple, uniq.tolist()))
        ids = np.empty(len(keys), dtype=np.int64)
        for j, key in enumerate(keys):
            key = canon(key)
            s = index.get(key)
            if s is None:
                s = len(states)
                index[key] = s
                states.append(key)
            ids[j] = s
        rows.append(ids[inverse.reshape(-1)])
        i += 1
    table = np.stack(rows)
    res = np.array(states, dtype=np.int64).reshape(len(states), len(components))
    if bps:
        return _omega_automaton(f, order, structure, components, kind, bps, prog, table,
                                res, cosafe, true_id, false_id)
    # Component statuses and acceptance.
    if finite:
        status = np.vectorize(prog.accepts_now, otypes=[bool])(res) if res.size else \
            np.zeros(res.shape, dtype=bool)
    else:
        true_id = prog.res_index.get(_TRUE_DNF, -1)
        false_id = prog.res_index.get(_FALSE_DNF, -1)
        status = np.where(np.array(cosafe)[None, :], res == true_id, res != false_id)
    accepting = _evaluate(structure, status) if components else np.ones(len(states), bool)
    final = accepting if finite else _dax_colouring(table, accepting)
    blocks = _refine(table, final.astype(np.int64))
    # Number the blocks in BFS order from the initial block (deterministic numbering).
    n_blocks = int(blocks.max()) + 1
    rep, quotient, renum = _block_numbering(blocks, table)
    order_blocks = sorted(range(n_blocks), key=lambda x: renum[x])

    size_memo: dict[int, int] = {}

    def printed_size(r: Formula) -> int:
        # len(str(r)) for formulas of printable size; beyond, the (capped) tree size,
        # ranked after every printable one
        size = _tree_size(r, _PRINT_CAP, size_memo)
        return len(str(r)) if size < _PRINT_CAP else 10 * _PRINT_CAP + size

    def residual_of(s: int) -> Formula:
        if s == 0:
            # the normal form, unless it blew up (<-> and ^ expand into both polarities)
            return g if _tree_size(g, _PRINT_CAP, size_memo) < _PRINT_CAP else f
        return _substitute(structure, [prog.formula_of(int(r)) for r in res[s]])

    # Every raw state of a block has an equivalent residual; show the shortest one (for
    # small automata; beyond that, the first state of the block).
    best: dict[int, Formula] = {}
    if len(states) <= 2000:
        best_size: dict[int, int] = {}
        for s in range(len(states)):
            b = int(blocks[s])
            r = residual_of(s)
            size = printed_size(r)
            if b not in best or size < best_size[b]:
                best[b], best_size[b] = r, size
    node_attrs = []
    for b in order_blocks:
        s = int(rep[b])
        residual = best[b] if b in best else residual_of(s)
        node_attrs.append({"accepting": bool(final[s]), "residual": residual})
    final_table = np.empty((n_blocks, n_masks), dtype=np.int64)
    for b in order_blocks:
        final_table[renum[b]] = renum[quotient[b]]

    edge_factory = _edge_factory(order, final_table)

    acceptance = "finite" if finite else "buchi"
    return Automaton._from_backend(initial=0, atoms=order, acceptance=acceptance,
                                   node_attrs=node_attrs, table=final_table,
                                   edge_factory=edge_factory, formula=f, backend="builtin")
