"""The Spot backend: the ONE module of ltlrl that imports ``spot`` (lazily).

Infinite words (thesis, chapter 2): ``spot.translate(f, "deterministic", "complete",
"sbacc", "buchi")``; when the result is deterministic (Büchi-recognisable formulas) it is the
automaton, else ``spot.translate(f, "deterministic", "complete", "sbacc", "parity min
even", "colored")`` gives a deterministic parity automaton (one priority per state, parity
min even).

Finite traces (LTLf): ``spot.from_ltlf(f, alive)`` (a fresh ``alive`` atom), then
``spot.translate(..., "deterministic", "sbacc", "buchi")`` and ``spot.to_finite(aut,
alive)``, which removes ``alive`` again; missing edges go to a rejecting sink, so the DFA
is complete over the formula's own atoms. Spot reads ``X`` as the *weak* next of LTLf and
``X[!]`` as the strong next; so does the builtin backend.

Cost (benchmarks/bench_translate.py): the options are set once on a reused
``spot.translator`` per thread (its caches cleared after every run, so each translation
does the work of a fresh ``spot.translate``), and the successor table and acceptance are
read from Spot's own HOA printing with implicit labels (one C++ call, one numpy parse);
the guard formulas are built from the BDD edge labels only when ``Automaton.graph`` (or
another edge view) is first used.
"""

from __future__ import annotations

import re
import threading
from functools import lru_cache
from typing import Any

import numpy as np

from .automaton import MAX_DENSE_ATOMS, Automaton
from .errors import BackendNotAvailableError, SpotError, shorten
from .formula import FALSE, TRUE, And, Equiv, Formula, Implies, Not, Or, Xor, ap

__all__ = ["is_available", "import_spot", "to_spot_formula", "from_spot_formula",
           "translate_spot", "raw_spot_translate", "from_twa", "spot_error"]

INSTALL_HINT = ('the Spot backend needs Spot\'s Python bindings: pip install "ltlrl[spot]" '
                '(Linux x86_64 wheels), or use backend="builtin"')

_spot: Any = None


def import_spot():
    """Import and return the ``spot`` module, or raise :class:`BackendNotAvailableError`."""
    global _spot
    if _spot is None:
        try:
            import spot  # noqa: PLC0415 - the one place ltlrl imports Spot
        except ImportError as exc:
            raise BackendNotAvailableError(f"Expected Spot to be installed, got "
                                           f"ImportError ({exc}); {INSTALL_HINT}") from exc
        _spot = spot
    return _spot


def is_available() -> bool:
    """Whether ``import spot`` works."""
    try:
        import_spot()
    except BackendNotAvailableError:
        return False
    return True


# ---------------------------------------------------------------------- formulas
_STRONG_X: list[int] = []


def _strong_x_kind() -> int:
    """Spot's operator kind of ``X[!]`` (not exported by name in the bindings)."""
    if not _STRONG_X:
        _STRONG_X.append(import_spot().formula("X[!]a").kind())
    return _STRONG_X[0]


def to_spot_formula(f: Formula):
    """Build the ``spot.formula`` of ``f`` with Spot's constructors (not via text)."""
    spot = import_spot()
    sf = spot.formula
    memo: dict[Formula, Any] = {}
    strong_x = _strong_x_kind()

    def conv(g: Formula):
        hit = memo.get(g)
        if hit is not None:
            return hit
        op = g.op
        if op == "ap":
            out = sf.ap(g.name)
        elif op == "true":
            out = sf.tt()
        elif op == "false":
            out = sf.ff()
        else:
            args = [conv(a) for a in g.args]
            if op == "!":
                out = sf.Not(args[0])
            elif op == "&":
                out = sf.And(args)
            elif op == "|":
                out = sf.Or(args)
            elif op == "^":
                out = sf.Xor(*args)
            elif op == "->":
                out = sf.Implies(*args)
            elif op == "<->":
                out = sf.Equiv(*args)
            elif op == "X":
                out = sf.X(args[0])
            elif op == "X[!]":
                out = sf.unop(strong_x, args[0])
            elif op == "F":
                out = sf.F(args[0])
            elif op == "G":
                out = sf.G(args[0])
            else:
                out = getattr(sf, op)(*args)  # U R W M
        memo[g] = out
        return out

    return conv(f)


def from_spot_formula(sf) -> Formula:
    """Convert an LTL ``spot.formula`` into a :class:`Formula` (``ValueError`` for SERE
    and other non-LTL operators)."""
    spot = import_spot()
    strong_x = _strong_x_kind()
    unary = {spot.op_X: "X", strong_x: "X[!]", spot.op_F: "F", spot.op_G: "G"}
    binary = {spot.op_U: "U", spot.op_R: "R", spot.op_W: "W", spot.op_M: "M",
              spot.op_Xor: "^", spot.op_Implies: "->", spot.op_Equiv: "<->"}

    def conv(g) -> Formula:
        k = g.kind()
        if k == spot.op_ap:
            return ap(g.ap_name())
        if k == spot.op_tt:
            return TRUE
        if k == spot.op_ff:
            return FALSE
        kids = [conv(g[i]) for i in range(g.size())]
        if k == spot.op_Not:
            return Not(kids[0])
        if k == spot.op_And:
            return And(*kids)
        if k == spot.op_Or:
            return Or(*kids)
        if k in unary:
            return Formula(unary[k], kids)
        if k in binary:
            op = binary[k]
            if op == "^":
                return Xor(*kids)
            if op == "->":
                return Implies(*kids)
            if op == "<->":
                return Equiv(*kids)
            return Formula(op, kids)
        raise ValueError(f"Expected an LTL formula, got the Spot operator {g.kindstr()} in {g}")

    return conv(sf)


# ---------------------------------------------------------------------- translation
# One spot.translator per (thread, kind), with its options set once; its caches are
# cleared after every run, so a translation does exactly the work of a fresh
# ``spot.translate`` call (no carry-over between formulas, no unbounded cache growth).
_LOCAL = threading.local()


def _translator(kind: str):
    """The reusable ``spot.translator`` for ``kind`` ("buchi", "parity" or "finite")."""
    cache = getattr(_LOCAL, "translators", None)
    if cache is None:
        cache = _LOCAL.translators = {}
    tr = cache.get(kind)
    if tr is None:
        spot = import_spot()
        pp = spot.postprocessor
        bdict = getattr(spot, "_bdd_dict", None)  # the dict spot.translate uses
        tr = spot.translator(bdict if bdict is not None else spot.make_bdd_dict())
        if kind == "buchi":  # spot.translate(f, "deterministic", "complete", "sbacc", "buchi")
            tr.set_type(pp.Buchi)
            tr.set_pref(pp.Deterministic | pp.Complete | pp.SBAcc)
        elif kind == "parity":  # ... "parity min even", "colored"
            tr.set_type(pp.ParityMinEven)
            tr.set_pref(pp.Deterministic | pp.Complete | pp.SBAcc | pp.Colored)
        else:  # finite: spot.translate(f, "deterministic", "sbacc", "buchi")
            tr.set_type(pp.Buchi)
            tr.set_pref(pp.Deterministic | pp.SBAcc)
        tr.set_level(pp.High)
        cache[kind] = tr
    return tr


def _run(kind: str, sf):
    tr = _translator(kind)
    try:
        return tr.run(sf)
    finally:
        tr.clear_caches()


def raw_spot_translate(f: Formula, semantics: str = "infinite"):
    """Spot's own automaton (a ``spot.twa_graph``) exactly as :func:`translate_spot`
    builds it, without conversion (the same Spot calls as ``spot.translate`` with the
    options of the module docstring; finite traces: before completion)."""
    spot = import_spot()
    # Spot parses our printing back as the same formula (tested against the constructor
    # route, to_spot_formula, including quoted atoms with backslashes and quotes); parsing
    # the text is the fastest way in.
    sf = spot.formula(str(f))
    if semantics == "infinite":
        aut = _run("buchi", sf)
        if not aut.is_deterministic():
            aut = _run("parity", sf)
        return aut
    alive = _fresh_alive(f)
    aut = _run("finite", spot.from_ltlf(sf, alive))
    return spot.to_finite(aut, alive)


def _fresh_alive(f: Formula) -> str:
    name = "alive"
    i = 0
    while name in f.atoms:
        i += 1
        name = f"alive_{i}"
    return name


_PATTERNS: dict[tuple[int, int], int] = {}
_BUDDY: list = []


def _import_buddy():
    """Spot's BDD library (shipped with Spot, importable once spot is)."""
    if not _BUDDY:
        import_spot()
        import buddy

        _BUDDY.append(buddy)
    return _BUDDY[0]


def _var_pattern(k: int, p: int) -> int:
    """Python int with bit m set iff bit p of m is set, for m in 0..2**k-1."""
    key = (k, p)
    hit = _PATTERNS.get(key)
    if hit is None:
        bits = ((np.arange(1 << k) >> p) & 1).astype(np.uint8)
        hit = int.from_bytes(np.packbits(bits, bitorder="little").tobytes(), "little")
        _PATTERNS[key] = hit
    return hit


def translate_spot(f: Formula, semantics: str = "infinite") -> Automaton:
    """Translate with Spot; see the module docstring for the exact Spot calls.

    Returns a deterministic complete :class:`Automaton` over ``f.atoms`` with acceptance
    ``"buchi"``, ``"parity"`` (min even) or ``"finite"``; missing edges (Spot's DFAs
    after ``to_finite`` are not complete) lead to an added rejecting sink.
    """
    import_spot()  # BackendNotAvailableError, unwrapped
    try:
        aut, acceptance = _spot_automaton(f, semantics)
        return from_twa(aut, acceptance=acceptance, atoms=f.atoms, formula=f)
    except Exception as exc:  # noqa: BLE001 - every failure inside Spot, named
        raise spot_error(f, semantics, exc) from exc


def spot_error(f: Formula, semantics: str, exc: BaseException) -> SpotError:
    """The :class:`SpotError` for Spot's exception ``exc`` on ``f``: names the formula
    (shortened beyond 200 characters), the reading and Spot's message (first lines)."""
    text = shorten(str(f))
    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    why = " ".join(lines[:2]) if lines else "(no message)"
    reading = "finite traces (LTLf)" if semantics == "finite" else "infinite words"
    hint = ""
    if "acceptance sets" in why:
        hint = ("; Spot's automata have at most 32 acceptance sets. backend='builtin' "
                "translates every LTLf formula and, over infinite words, the co-safe/safety "
                "fragment")
    elif isinstance(exc, MemoryError) or "bad_alloc" in why:
        hint = "; Spot ran out of memory (the automaton is too large)"
    return SpotError(f"Expected Spot to translate {text} over {reading}, got "
                     f"{type(exc).__name__}: {why}{hint}")


def _spot_automaton(f: Formula, semantics: str):
    """``(twa_graph, acceptance)`` that :func:`translate_spot` converts: parity automata
    made parity min even and coloured (one colour per state)."""
    aut = raw_spot_translate(f, semantics)
    acceptance = "finite" if semantics == "finite" else "buchi"
    if semantics == "infinite":
        acc = aut.acc()
        if not (acc.is_buchi() or acc.is_t() or acc.is_f()):
            spot = import_spot()
            kind = acc.is_parity()
            if not (kind[0] and not kind[1] and not kind[2]):
                aut = spot.change_parity(aut, spot.parity_kind_min, spot.parity_style_even)
            aut = spot.colorize_parity(aut, True)
            acceptance = "parity"
    return aut, acceptance


#: the successor table is read from Spot's HOA output with implicit labels (one line of
#: successors per state, in valuation order) up to this many entries (states x 2**atoms),
#: beyond that from the BDD edge labels
HOA_TABLE_MAX = 1 << 22
_DIGITS = re.compile(r"[0-9\s]*")
_STATE = re.compile(r"State: ([0-9]+)((?: \{[0-9 ]*\})?)\n")
_AP_LINE = re.compile(r'^AP: (\d+)((?: "(?:[^"\\]|\\.)*")*)$', re.M)
_AP_NAME = re.compile(r'"((?:[^"\\]|\\.)*)"')
_UNESCAPE = re.compile(r"\\(.)", re.S)


def from_twa(aut, *, acceptance: str, atoms=(), formula: Formula | None = None) -> Automaton:
    """Convert a deterministic, state-based ``spot.twa_graph`` into an :class:`Automaton`
    (no parse of edge labels in Python).

    The dense successor table comes from Spot's own HOA printing with implicit labels
    (``aut.to_str("hoa", "i")``: for a complete deterministic automaton, the successors of
    each state listed in valuation order), so reading it costs one C++ call and one numpy
    parse; for larger tables (over :data:`HOA_TABLE_MAX` entries) it is filled from the
    truth tables of the BDD edge labels. Guards are read off the BDDs by Shannon expansion
    (one shared :class:`Formula` per BDD node) when the graph is first used. Missing edges
    go to an added rejecting sink. Raises ``ValueError`` for a nondeterministic automaton.
    """
    if acceptance not in ("buchi", "parity", "finite"):
        raise ValueError(f"Expected acceptance 'buchi', 'parity' or 'finite', got {acceptance!r}")
    atoms = frozenset(atoms)
    n = aut.num_states()
    k = len(atoms) if atoms else len(aut.ap())  # Spot's atoms are usually among `atoms`
    if k <= MAX_DENSE_ATOMS and n << k <= HOA_TABLE_MAX:
        src = aut
        spot = import_spot()
        if not spot.is_complete(aut):
            # Spot completes with a new rejecting sink numbered n (what we would add),
            # unless it reuses a state as the sink: then take the general route.
            src = None
            if acceptance != "parity" and aut.acc().is_buchi():
                done = spot.complete(aut)
                if done.num_states() == n + 1:
                    src = done
        read = None if src is None else _read_implicit_hoa(src, acceptance)
        if read is not None and set(read[2]) != {a.ap_name() for a in src.ap()}:
            read = None  # Spot's HOA printing loses some names (" " is printed "")
            table, node_attrs, hoa_aps = read
            order = tuple(sorted(atoms.union(hoa_aps)))
            if len(order) <= MAX_DENSE_ATOMS:
                if order != hoa_aps:
                    table = table[:, _column_map(order, hoa_aps)]
                return Automaton._from_backend(
                    initial=src.get_init_state_number(), atoms=order, acceptance=acceptance,
                    node_attrs=node_attrs, table=table,
                    edge_factory=_edge_factory(src, len(node_attrs), None), formula=formula,
                    backend="spot")
    if not aut.is_deterministic():
        raise ValueError("Expected a deterministic Spot automaton, got a nondeterministic one")
    order = tuple(sorted(atoms.union(a.ap_name() for a in aut.ap())))
    return _from_twa_edges(aut, acceptance, order, formula)


def _read_implicit_hoa(aut, acceptance: str):
    """``(table, node_attrs, aps)`` from ``aut.to_str("hoa", "i")``, where ``table[q, h]``
    is the successor of ``q`` on the valuation ``h`` over the HOA's own AP order (bit ``j``
    of ``h``: ``aps[j]``, which need not be ``aut.ap()``'s order), or ``None`` when Spot did
    not print implicit labels and state-based acceptance (incomplete, nondeterministic, or
    transition-based automata)."""
    text = aut.to_str("hoa", "i")
    i = text.find("\nAP: ")
    m = _AP_LINE.match(text, i + 1) if i >= 0 else None
    j = text.find("\n--BODY--\n", m.end()) if m is not None else -1
    if j < 0:
        return None
    names = m.group(2)
    aps = tuple(_AP_NAME.findall(names))
    if "\\" in names:
        aps = tuple(_UNESCAPE.sub(r"\1", a) for a in aps)
    k = int(m.group(1))
    # acc-name, Acceptance and properties: no user text between the AP line and the body
    tail = text[m.end():j]
    a = tail.find("\nAcceptance: ")
    if (len(aps) != k or a < 0 or " implicit-labels" not in tail
            or " state-acc" not in tail):
        return None
    acc = tail[a + 13:tail.find("\n", a + 13) % (len(tail) + 1)]
    if acceptance == "parity":
        n_sets = int(acc.split(None, 1)[0])
    elif acc == "1 Inf(0)":
        n_sets = -1  # accepting iff marked {0}, the only possible mark
    elif acc in ("0 t", "0 f"):
        n_sets = -2 if acc == "0 t" else -3
    else:
        return None
    body = text[j + 10:text.rfind("--END--")]
    heads = _STATE.findall(body)  # [(number, " {marks}" or ""), ...] in state order
    n = aut.num_states()
    if len(heads) != n or (n and heads[-1][0] != str(n - 1)):
        return None  # also named states: their names stay in `nums` and fail _DIGITS
    nums = _STATE.sub(" ", body)
    if not _DIGITS.fullmatch(nums):
        return None
    table = np.fromstring(nums, dtype=np.int64, sep=" ")
    if table.size != n << k:
        return None
    if n_sets >= 0:
        # colorize_parity gives every state one colour; in general (parity min even) the
        # least colour counts and no colour behaves as colour num_sets.
        node_attrs = [{"priority": min(map(int, c)) if c else n_sets}
                      for c in (m.strip(" {}").split() for _, m in heads)]
    elif n_sets == -1:
        node_attrs = [{"accepting": bool(m.strip(" {}"))} for _, m in heads]
    else:
        node_attrs = [{"accepting": n_sets == -2} for _ in heads]
    return table.reshape(n, 1 << k), node_attrs, aps


@lru_cache(maxsize=256)
def _column_map(order: tuple[str, ...], aps: tuple[str, ...]) -> np.ndarray:
    """``cols[m]``: Spot's valuation index (bit ``j`` for ``aps[j]``) of our mask ``m``
    (bit ``i`` for ``order[i]``); atoms outside ``aps`` do not matter to the automaton."""
    masks = np.arange(1 << len(order), dtype=np.int64)
    cols = np.zeros_like(masks)
    pos = {a: i for i, a in enumerate(order)}
    for j, a in enumerate(aps):
        cols |= ((masks >> pos[a]) & 1) << j
    cols.setflags(write=False)
    return cols


def _edge_factory(aut, n_nodes: int, missing: list[int] | None):
    """Lazy guards: ``edge_factory() -> [[(guard, target), ...] per state]`` read off the
    BDD edge labels of ``aut`` (kept alive until then: it owns the BDDs and their
    variables). ``missing``: states whose missing valuations go to the added sink
    ``aut.num_states()`` (``None``: ``aut`` is complete)."""
    keep_alive = [aut]

    def edge_factory() -> list[list[tuple[Formula, int]]]:
        buddy = _import_buddy()
        aut = keep_alive.pop()
        bdict = aut.get_dict()
        var_name = {bdict.varnum(a): a.ap_name() for a in aut.ap()}
        memo: dict[int, Formula] = {0: FALSE, 1: TRUE}

        def guard(b) -> Formula:
            i = b.id()
            hit = memo.get(i)
            if hit is not None:
                return hit
            x = ap(var_name[buddy.bdd_var(b)])
            lo_b, hi_b = buddy.bdd_low(b), buddy.bdd_high(b)
            lo, hi = guard(lo_b), guard(hi_b)
            lo_i, hi_i = lo_b.id(), hi_b.id()
            if lo_i == 0:
                out = x if hi_i == 1 else And(x, hi)
            elif hi_i == 0:
                out = Not(x) if lo_i == 1 else And(Not(x), lo)
            elif hi_i == 1:
                out = Or(x, lo)
            elif lo_i == 1:
                out = Or(Not(x), hi)
            else:
                out = Or(And(x, hi), And(Not(x), lo))
            memo[i] = out
            return out

        out: list[list[tuple[Formula, int]]] = [[] for _ in range(n_nodes)]
        n = aut.num_states()
        rest = [buddy.bddtrue for _ in range(n)] if missing else None
        for e in aut.edges():
            s, c = e.src, e.cond
            out[s].append((guard(c), e.dst))
            if rest is not None:
                rest[s] = buddy.bdd_and(rest[s], buddy.bdd_not(c))
        if missing:
            for s in missing:
                out[s].append((guard(rest[s]), n))
            out[n].append((TRUE, n))
        return out

    return edge_factory


def _from_twa_edges(aut, acceptance: str, order: tuple[str, ...],
                    formula: Formula | None) -> Automaton:
    """The general conversion (any size): the successor table from the truth tables of
    the BDD edge labels (dense up to :data:`MAX_DENSE_ATOMS` atoms)."""
    buddy = _import_buddy()
    bdict = aut.get_dict()
    var_name = {bdict.varnum(a): a.ap_name() for a in aut.ap()}
    pos = {a: i for i, a in enumerate(order)}
    dense = len(order) <= MAX_DENSE_ATOMS
    n = aut.num_states()
    src_l: list[int] = []
    dst_l: list[int] = []
    conds: list = []
    for e in aut.edges():
        src_l.append(e.src)
        dst_l.append(e.dst)
        conds.append(e.cond)
    if acceptance == "parity":
        # colorize_parity gives every state one colour; in general (parity min even) the
        # least colour counts and no colour behaves as colour num_sets.
        n_sets = aut.num_sets()
        node_attrs = []
        for s in range(n):
            sets = list(aut.state_acc_sets(s).sets())
            node_attrs.append({"priority": int(min(sets)) if sets else int(n_sets)})
    else:
        node_attrs = [{"accepting": bool(aut.state_is_accepting(s))} for s in range(n)]
    sink_attrs = {"priority": 1} if acceptance == "parity" else {"accepting": False}

    table = None
    missing: list[int] = []
    if dense:
        # Truth tables as Python ints (bit m = value on the valuation with mask m): one
        # and/or per BDD node, then a single unpack into the (edges, masks) bool matrix.
        n_masks = 1 << len(order)
        full = (1 << n_masks) - 1
        truth_memo: dict[int, int] = {0: 0, 1: full}
        bits: dict[int, int] = {}

        def truth(b) -> int:
            i = b.id()
            hit = truth_memo.get(i)
            if hit is not None:
                return hit
            v = buddy.bdd_var(b)
            x = bits.get(v)
            if x is None:
                x = _var_pattern(len(order), pos[var_name[v]])
                bits[v] = x
            out = (x & truth(buddy.bdd_high(b))) | (~x & full & truth(buddy.bdd_low(b)))
            truth_memo[i] = out
            return out

        if n * n_masks <= 256:
            # small automata: plain Python beats a handful of numpy calls
            rows = [[-1] * n_masks for _ in range(n)]
            for s, d, c in zip(src_l, dst_l, conds):
                t = truth(c)
                row = rows[s]
                while t:
                    low = t & -t
                    row[low.bit_length() - 1] = d
                    t ^= low
            missing = [s for s in range(n) if -1 in rows[s]]
            if missing:
                rows = [[n if x < 0 else x for x in row] for row in rows]
                rows.append([n] * n_masks)
            table = np.array(rows, dtype=np.int64)
        else:
            table = np.full((n, n_masks), -1, dtype=np.int64)
            if conds:
                nbytes = (n_masks + 7) // 8
                raw = b"".join(truth(c).to_bytes(nbytes, "little") for c in conds)
                hit = np.unpackbits(np.frombuffer(raw, dtype=np.uint8)
                                    .reshape(len(conds), nbytes),
                                    axis=1, bitorder="little")[:, :n_masks]
                ei, mi = np.nonzero(hit)
                table[np.asarray(src_l)[ei], mi] = np.asarray(dst_l)[ei]
            missing = np.flatnonzero((table < 0).any(axis=1)).tolist()
            if missing:
                table[table < 0] = n
                table = np.vstack([table, np.full((1, n_masks), n, dtype=np.int64)])
    else:
        rests = {}
        for s, c in zip(src_l, conds):
            rests[s] = buddy.bdd_and(rests.get(s, buddy.bddtrue), buddy.bdd_not(c))
        missing = [s for s in range(n) if rests.get(s, buddy.bddtrue).id() != 0]
    if missing:
        node_attrs.append(sink_attrs)

    return Automaton._from_backend(initial=aut.get_init_state_number(), atoms=order,
                                   acceptance=acceptance, node_attrs=node_attrs, table=table,
                                   edge_factory=_edge_factory(aut, len(node_attrs), missing or None),
                                   formula=formula, backend="spot")
