"""The compiled product construction (numba kernels) gives bit-identical products to the
numpy path: same numbering, same CSR arrays (values and dtypes), same masks and keys."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

pytest.importorskip("numba")
if os.environ.get("LTLRL_NO_NUMBA", "") not in ("", "0"):
    pytest.skip("compiled kernels switched off (LTLRL_NO_NUMBA)", allow_module_level=True)

from ltlrl import _compiled  # noqa: E402
from ltlrl.ltl import translate  # noqa: E402
from ltlrl.product import LabelledMDP, compose  # noqa: E402
from ltlrl.product import _compose_kernels as ck  # noqa: E402

from .helpers import random_mdp  # noqa: E402

compose_module = sys.modules["ltlrl.product.compose"]

_ARRAYS = ("mdp_state", "automaton_state", "accepting", "rejecting", "violating",
           "_sorted_keys", "_sorted_ids")


@pytest.fixture(autouse=True)
def _numba_on(monkeypatch):
    """Every test starts with the compiled path on, for products of any size."""
    monkeypatch.setitem(_compiled._STATE, "ok", True)
    monkeypatch.setattr(_compiled, "MIN_ENTRIES", 0)


def build_both(monkeypatch, mdp, aut, violation):
    """``(numpy product, compiled product)``; checks the compiled path ran only when on."""
    calls = []
    real = compose_module._reachable_compiled

    def spy(*args, **kwargs):
        calls.append(kwargs["full"])
        return real(*args, **kwargs)

    monkeypatch.setattr(compose_module, "_reachable_compiled", spy)
    monkeypatch.setitem(_compiled._STATE, "ok", False)
    ref = compose(mdp, aut, violation=violation)
    assert calls == []
    monkeypatch.setitem(_compiled._STATE, "ok", True)
    out = compose(mdp, aut, violation=violation)
    assert len(calls) == 1
    return ref, out


def assert_identical(ref, out):
    for name in ("n_states", "n_actions", "initial", "violation"):
        assert getattr(out, name) == getattr(ref, name), name
    assert out.automaton is ref.automaton and out.mdp is ref.mdp
    for name in _ARRAYS:
        a, b = getattr(ref, name), getattr(out, name)
        assert b.dtype == a.dtype and b.shape == a.shape, name
        assert np.array_equal(a, b), name
        assert not b.flags.writeable, name
    P, R = out.transitions, ref.transitions
    assert P.format == R.format == "csr" and P.shape == R.shape
    for name in ("indptr", "indices", "data"):
        a, b = getattr(R, name), getattr(P, name)
        assert b.dtype == a.dtype, name
        assert np.array_equal(a, b), name
        assert not b.flags.writeable, name
    assert P.has_sorted_indices and R.has_sorted_indices
    if ref.enabled is None:
        assert out.enabled is None
    else:
        assert np.array_equal(ref.enabled, out.enabled)
    # the lookup by (s, q) agrees too
    S, Q = ref.mdp.n_states, ref.automaton.n_states
    for i in range(0, ref.n_states, max(1, ref.n_states // 7)):
        s, q = int(ref.mdp_state[i]), int(ref.automaton_state[i])
        v = bool(ref.violating[i]) and ref.violation == "stay"
        assert out.index(s, q, violated=v) == ref.index(s, q, violated=v) == i
    assert out.index(S - 1, Q - 1) == ref.index(S - 1, Q - 1)


def random_formula(rng: np.random.Generator, depth: int) -> str:
    """A random LTL formula over ``a b c`` (unary ``! X F G``, binary ``& | U``)."""
    if depth == 0 or rng.random() < 0.25:
        return str(rng.choice(["a", "b", "c"]))
    kind = rng.integers(7)
    if kind < 4:
        op = ["!", "X ", "F ", "G "][kind]
        return f"{op}({random_formula(rng, depth - 1)})"
    op = ["&", "|", "U"][kind - 4]
    return f"({random_formula(rng, depth - 1)}) {op} ({random_formula(rng, depth - 1)})"


FORMULAS = [("F(a & F b)", "infinite"), ("G F a & G F b", "infinite"),
            ("F G a", "infinite"), ("a U b", "infinite"), ("G(a -> X !a)", "infinite"),
            ("F G !c | G F a", "infinite"), ("F(a & F b) & G !c", "finite"),
            ("(F(a & F c) | F(b & F c)) & G !c", "finite"), ("G a", "finite"),
            ("X[!] b", "finite")]


@pytest.mark.parametrize("method", ["full", "frontier"])
@pytest.mark.parametrize("kernels", ["short", "long"])
@pytest.mark.parametrize("formula,semantics", FORMULAS)
def test_compiled_equals_numpy_on_random_mdps(formula, semantics, method, kernels,
                                              monkeypatch):
    monkeypatch.setattr(compose_module, "FULL_PRODUCT_LIMIT", 10**9 if method == "full" else 0)
    if kernels == "long":
        monkeypatch.setattr(ck, "SHORT", 0)
    aut = translate(formula, semantics=semantics)
    rng = np.random.default_rng(sum(map(ord, formula + method + kernels)))
    for _ in range(6):
        mdp = random_mdp(rng, int(rng.integers(1, 15)), int(rng.integers(1, 5)), atoms="abc")
        if rng.random() < 0.5:
            mask = rng.random((mdp.n_states, mdp.n_actions)) < 0.6
            mask[np.arange(mdp.n_states), rng.integers(mdp.n_actions, size=mdp.n_states)] = True
            mdp = mdp.with_enabled(mask)
        for violation in ("sink", "stay"):
            assert_identical(*build_both(monkeypatch, mdp, aut, violation))


@pytest.mark.parametrize("seed", range(6))
def test_compiled_equals_numpy_on_random_formulas(seed, monkeypatch):
    rng = np.random.default_rng(1000 + seed)
    for method in ("full", "frontier"):
        monkeypatch.setattr(compose_module, "FULL_PRODUCT_LIMIT",
                            10**9 if method == "full" else 0)
        for semantics in ("infinite", "finite"):
            aut = translate(random_formula(rng, 3), semantics=semantics)
            mdp = random_mdp(rng, int(rng.integers(5, 40)), int(rng.integers(1, 5)),
                             atoms="abc")
            for violation in ("sink", "stay"):
                assert_identical(*build_both(monkeypatch, mdp, aut, violation))


def _dense_mdp(rng, n_states, n_actions, p_edge):
    P = rng.random((n_states, n_actions, n_states)) * (rng.random(
        (n_states, n_actions, n_states)) < p_edge)
    P[:, :, 0] += 1e-3                                   # every row has an entry
    P /= P.sum(axis=2, keepdims=True)
    labels = [{x for x in "abc" if rng.random() < 0.3} for _ in range(n_states)]
    return LabelledMDP.from_dense(P, labels, int(rng.integers(n_states)), atoms=set("abc"))


@pytest.mark.parametrize("method", ["full", "frontier"])
def test_compiled_equals_numpy_on_dense_mdps(method, monkeypatch):
    """Rows with more than ``SHORT`` entries per state take the argsort kernels."""
    monkeypatch.setattr(compose_module, "FULL_PRODUCT_LIMIT", 10**9 if method == "full" else 0)
    rng = np.random.default_rng(7)
    aut = translate("F(a & F b) & G !c", semantics="finite")
    for n_states, n_actions in ((60, 1), (45, 3)):
        mdp = _dense_mdp(rng, n_states, n_actions, 0.7)
        assert np.diff(mdp.transitions.indptr[::n_actions]).max() > ck.SHORT
        for violation in ("sink", "stay"):
            assert_identical(*build_both(monkeypatch, mdp, aut, violation))


@pytest.mark.parametrize("method", ["full", "frontier"])
def test_compiled_equals_numpy_on_a_grid(method, monkeypatch):
    """A gridworld with obstacles and regions, the benchmark's tasks (large enough that the
    breadth-first layers and the key order differ from the state order)."""
    from ltlrl.envs.families import generate_map

    monkeypatch.setattr(compose_module, "FULL_PRODUCT_LIMIT", 10**9 if method == "full" else 0)
    mdp = generate_map("rooms", 24, seed=3).to_mdp()
    for spec, semantics in (("(F(a & F c) | F(b & F c)) & G !o", "finite"),
                            ("!o U (b & X !o)", "infinite"), ("G F a & G F b", "infinite")):
        aut = translate(spec, semantics=semantics)
        for violation in ("sink", "stay"):
            ref, out = build_both(monkeypatch, mdp, aut, violation)
            assert ref.n_states > mdp.n_states // 2
            assert_identical(ref, out)


def test_compiled_path_follows_available(monkeypatch):
    """Off (``LTLRL_NO_NUMBA=1`` or no numba): the numpy path; on: the kernels."""
    mdp = random_mdp(np.random.default_rng(3), 10, 2)
    aut = translate("F(a & F b)")
    ref, out = build_both(monkeypatch, mdp, aut, "sink")     # asserts which path ran
    assert_identical(ref, out)
