"""Propositional guards from truth tables.

:func:`guard_from_truth` turns the set of label valuations taking an edge (a bool truth
table indexed by valuation mask, bit ``i`` = ``order[i]``) into a small sum-of-products
:class:`Formula` with the Minato-Morreale irredundant-sum-of-products algorithm.
"""

from __future__ import annotations

import numpy as np

from .formula import FALSE, TRUE, And, Formula, Not, Or, ap

__all__ = ["guard_from_truth"]


def _isop(lower: np.ndarray, upper: np.ndarray, nvars: int):
    """Irredundant cover of any function between ``lower`` and ``upper`` (bool arrays of
    length ``2**nvars``). Returns (cubes, cover) with cubes tuples of (var, value)."""
    if not lower.any():
        return [], np.zeros_like(lower)
    if upper.all():
        return [()], np.ones_like(lower)
    half = len(lower) // 2
    var = nvars - 1
    l0, l1, u0, u1 = lower[:half], lower[half:], upper[:half], upper[half:]
    c0, r0 = _isop(l0 & ~u1, u0, nvars - 1)
    c1, r1 = _isop(l1 & ~u0, u1, nvars - 1)
    ln = (l0 & ~r0) | (l1 & ~r1)
    cs, rs = _isop(ln, u0 & u1, nvars - 1)
    cubes = ([c + ((var, False),) for c in c0] + [c + ((var, True),) for c in c1] + cs)
    return cubes, np.concatenate([r0 | rs, r1 | rs])


def guard_from_truth(order: tuple[str, ...], truth: np.ndarray) -> Formula:
    """A sum-of-products formula over ``order`` true exactly on the masks where ``truth``
    (bool, length ``2**len(order)``) is true."""
    truth = np.asarray(truth, dtype=bool)
    if truth.shape != (1 << len(order),):
        raise ValueError(f"Expected a truth table of length {1 << len(order)}, got shape "
                         f"{truth.shape}")
    if truth.all():
        return TRUE
    if not truth.any():
        return FALSE
    cubes, _ = _isop(truth, truth, len(order))
    terms = []
    for cube in sorted(cubes, key=lambda c: sorted(c)):
        lits = [ap(order[v]) if val else Not(ap(order[v])) for v, val in sorted(cube)]
        terms.append(And(*lits))
    return Or(*terms)
