"""Bridge to Storm (``stormpy``, extra ``storm``): export an MDP and check ``Pmax`` there.

Used as the trusted oracle in the tests and beside our solver in ``benchmarks/``; it is not
needed by the rest of ltlrl. ``stormpy`` is imported lazily.

- :func:`to_stormpy` builds a ``stormpy`` sparse MDP from the same CSR arrays (one row group
  per state, one row per action), labelled with the atoms and ``init``.
- :func:`storm_formula` prints an LTL formula fully parenthesised in Storm's syntax (Storm's
  parser binds the unary temporal operators more loosely than ``&``: ``F a & b`` would be read
  ``F (a & b)``); ``->``, ``<->``, ``R``, ``W``, ``M``, ``^`` are rewritten into ``U``,
  ``G``, ``!``, ``&``, ``|``.
- :func:`storm_pmax` checks ``Pmax=? [ phi ]`` with topological value iteration at absolute
  precision ``1e-12`` (Storm's default solver can stall on LTL products).
- :func:`product_to_stormpy` hands a :class:`~ltlrl.product.ProductMDP` to Storm as it is
  (same CSR arrays, product states as Storm states) with a mask of product states as one
  label, e.g. to check the step-bounded ``Pmax=? [ F<=T "accept" ]`` (Storm computes bounded
  reachability by ``T`` steps of value iteration, with no precision parameter).

Storm's LTL semantics reads the label of the initial state, like :func:`ltlrl.product.compose`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ltlrl.product.contract import MDPLike, ProductLike

__all__ = ["to_stormpy", "to_stormpy_dtmc", "product_to_stormpy", "storm_formula", "storm_pmax",
           "storm_probability", "storm_environment"]


def _stormpy():
    try:
        import stormpy
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError("Expected stormpy to be installed (pip install 'ltlrl[storm]'), "
                          f"got {exc}") from None
    return stormpy


def to_stormpy(mdp: MDPLike, labels: Any = None) -> Any:
    """A ``stormpy`` sparse MDP with the transitions, labels and initial state of ``mdp``.

    ``mdp``: a :class:`~ltlrl.product.LabelledMDP` (or anything with ``n_states``,
    ``n_actions``, ``transitions`` CSR ``(S*A, S)``, ``initial`` and, unless ``labels`` is
    given, ``labels``). Atom names become Storm labels (an atom named ``init`` or
    ``deadlock`` is refused since Storm reserves them).
    """
    _stormpy()
    from stormpy import datastructures as ds, models as md

    S, A = int(mdp.n_states), int(mdp.n_actions)
    T = mdp.transitions.tocsr()
    labs = mdp.labels if labels is None else labels
    coo = T.tocoo()
    builder = ds.SparseMatrixBuilder[float](rows=S * A, columns=S, entries=int(T.nnz),
                                            force_dimensions=True,
                                            has_custom_row_grouping=True, row_groups=S)
    builder.add_next_values(coo.row.tolist(), coo.col.tolist(), coo.data.tolist(),
                            (np.arange(S) * A).tolist())
    matrix = builder.build()
    labelling = md.StateLabeling(S)
    labelling.add_label("init")
    labelling.add_label_to_state("init", int(mdp.initial))
    atoms = sorted(set().union(*map(frozenset, labs))) if S else []
    for extra in getattr(mdp, "atoms", ()):
        if extra not in atoms:
            atoms.append(extra)
    for atom in atoms:
        if atom in ("init", "deadlock"):
            raise ValueError(f"Expected atom names other than Storm's reserved {atom!r}")
        labelling.add_label(atom)
    by_atom: dict[str, list[int]] = {}
    for s, lab in enumerate(labs):
        for atom in lab:
            by_atom.setdefault(atom, []).append(s)
    for atom, states in by_atom.items():
        labelling.set_states(atom, ds.BitVector(S, states))
    components = md.SparseModelComponents[float](transition_matrix=matrix,
                                                 state_labeling=labelling)
    return md.SparseMdp[float](components)


def product_to_stormpy(product: ProductLike, mask: np.ndarray, *, label: str = "accept") -> Any:
    """A ``stormpy`` sparse MDP of ``product`` itself, labelled ``label`` on ``mask``.

    ``product``: a :class:`~ltlrl.product.ProductMDP` (anything with ``n_states``,
    ``n_actions``, ``transitions`` CSR ``(S_p*A, S_p)`` and ``initial``); Storm state ``i`` is
    product state ``i``. ``mask``: bool ``(S_p,)``, e.g. ``Satisfaction.target``. The label
    is declared even if ``mask`` is empty (so a formula naming it still parses).
    """
    from types import SimpleNamespace

    S = int(product.n_states)
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != (S,):
        raise ValueError(f"Expected a mask of shape ({S},), got {mask.shape}")
    marked = frozenset([label])
    labels = [marked if m else frozenset() for m in mask.tolist()]
    view = SimpleNamespace(n_states=S, n_actions=int(product.n_actions),
                           transitions=product.transitions, initial=int(product.initial),
                           labels=labels, atoms=(label,))
    return to_stormpy(view)


def storm_formula(f: Any) -> str:
    """``f`` (an ``ltlrl.ltl.Formula`` or a string ``ltlrl.ltl.parse`` reads) fully
    parenthesised in Storm's LTL syntax."""
    if isinstance(f, str):
        from ltlrl.ltl import parse

        f = parse(f)
    return _to_storm(f)


def _to_storm(f: Any) -> str:
    op, args = f.op, f.args
    if op == "true":
        return "true"
    if op == "false":
        return "false"
    if op == "ap":
        return f'"{f.name}"'
    if op == "!":
        return f"(!{_to_storm(args[0])})"
    if op in ("X", "X[!]"):
        return f"(X {_to_storm(args[0])})"
    if op == "F":
        return f"(F {_to_storm(args[0])})"
    if op == "G":
        return f"(G {_to_storm(args[0])})"
    if op in ("&", "|"):
        return "(" + f" {op} ".join(_to_storm(a) for a in args) + ")"
    a, b = (_to_storm(x) for x in args) if len(args) == 2 else (None, None)
    if op == "U":
        return f"({a} U {b})"
    if op == "->":
        return f"((!{a}) | {b})"
    if op == "<->":
        return f"(({a} & {b}) | ((!{a}) & (!{b})))"
    if op == "^":
        return f"(({a} & (!{b})) | ((!{a}) & {b}))"
    if op == "R":  # a R b = !(!a U !b)
        return f"(!((!{a}) U (!{b})))"
    if op == "W":  # a W b = (a U b) | G a
        return f"(({a} U {b}) | (G {a}))"
    if op == "M":  # a M b = b U (a & b)
        return f"({b} U ({a} & {b}))"
    raise ValueError(f"Expected an LTL operator, got {op!r}")


def to_stormpy_dtmc(P: Any, labels: dict[str, np.ndarray], initial: int) -> Any:
    """A ``stormpy`` sparse DTMC from a CSR matrix ``P`` ``(n, n)`` and named bool masks
    ``labels`` (``init`` is added for ``initial``). Used to check a policy's induced chain."""
    _stormpy()
    from stormpy import datastructures as ds, models as md

    import scipy.sparse as sp

    P = sp.csr_matrix(P)
    n = P.shape[0]
    coo = P.tocoo()
    builder = ds.SparseMatrixBuilder[float](rows=n, columns=n, entries=int(P.nnz),
                                            force_dimensions=True)
    order = np.lexsort((coo.col, coo.row))
    builder.add_next_values(coo.row[order].tolist(), coo.col[order].tolist(),
                            coo.data[order].tolist())
    labelling = md.StateLabeling(n)
    labelling.add_label("init")
    labelling.add_label_to_state("init", int(initial))
    for name, mask in labels.items():
        labelling.add_label(name)
        labelling.set_states(name, ds.BitVector(n, np.flatnonzero(mask).tolist()))
    components = md.SparseModelComponents[float](transition_matrix=builder.build(),
                                                 state_labeling=labelling)
    return md.SparseDtmc[float](components)


def storm_probability(model: Any, text: str, *, precision: float = 1e-12) -> float:
    """Storm's value of the property ``text`` (e.g. ``'P=? [ G F "acc" ]'``) at the initial
    state of ``model``."""
    stormpy = _stormpy()
    prop = stormpy.parse_properties(text)[0]
    result = stormpy.model_checking(model, prop, only_initial_states=True,
                                    environment=storm_environment(precision))
    return float(result.get_value(next(iter(model.initial_states))))


#: Storm's engines for :func:`storm_environment` / :func:`storm_pmax`.
STORM_ENGINES = ("topological", "sound", "exact")


def storm_environment(precision: float = 1e-12, engine: str = "topological") -> Any:
    """Storm environment. ``engine``: ``"topological"`` (topological min-max solver, absolute
    precision ``precision``), ``"sound"`` (Storm's sound value iteration, ``force_soundness``,
    absolute precision ``precision``) or ``"exact"`` (rational arithmetic, ``force_exact``;
    the model must be built with ``stormpy.Rational`` numbers, e.g.
    ``stormpy.build_model[stormpy.Rational](program)``)."""
    if engine not in STORM_ENGINES:
        raise ValueError(f"Expected engine to be one of {STORM_ENGINES}, got {engine!r}")
    stormpy = _stormpy()
    from stormpy import environments as en

    env = en.Environment()
    if engine == "exact":
        env.solver().force_exact = True
        return env
    mm = env.solver().min_max()
    if engine == "sound":
        env.solver().force_soundness = True
    else:
        mm.method = en.MinMaxMethod.TOPOLOGICAL
    mm.precision = stormpy.Rational(precision) if hasattr(stormpy, "Rational") else precision
    mm.relative_termination_criterion = False
    return env


def storm_pmax(model: Any, formula: Any, *, precision: float = 1e-12,
               all_states: bool = False, engine: str = "topological") -> Any:
    """Storm's ``Pmax=? [ formula ]`` on ``model`` (a stormpy MDP, or anything
    :func:`to_stormpy` takes) from the initial state (``all_states``: the array over states),
    with the ``engine`` of :func:`storm_environment`."""
    stormpy = _stormpy()
    if not hasattr(model, "transition_matrix"):
        model = to_stormpy(model)
    if engine == "exact" and not any(k in type(model).__name__ for k in ("Exact", "Rational")):
        # (Storm's exact engine on a floating-point model crashes the process)
        raise ValueError(f"engine='exact' needs a model with rational numbers "
                         f"(stormpy.build_model[stormpy.Rational]), got {type(model).__name__}")
    text = formula if isinstance(formula, str) and formula.startswith("Pmax") else (
        f"Pmax=? [ {storm_formula(formula)} ]")
    prop = stormpy.parse_properties(text)[0]
    result = stormpy.model_checking(model, prop, only_initial_states=not all_states,
                                    environment=storm_environment(precision, engine))
    if all_states:
        return np.array([result.get_value(s) for s in range(model.nr_states)])
    init = next(iter(model.initial_states))
    return float(result.get_value(init))
