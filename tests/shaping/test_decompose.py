"""decompose: reach-avoid subtasks read off automata (sequence, disjunction, safety, Büchi,
parity, the chapter-4 task), checked semantically against the automaton itself."""

from __future__ import annotations

import importlib

import itertools

import networkx as nx
import numpy as np
import pytest

ltl = importlib.import_module("ltlrl.ltl")
if not hasattr(ltl, "translate"):  # pragma: no cover - only while ltl is being written
    pytest.skip("ltlrl.ltl.translate not available yet", allow_module_level=True)

from ltlrl.ltl import parse, translate  # noqa: E402
from ltlrl.shaping import (ReachAvoid, decompose, distance_to_acceptance,  # noqa: E402
                           minimal_dnf, recurrent_targets)

TASK = "(F(r1 & F r3) | F(r2 & F r3)) & G !o"


def labels_over(atoms):
    atoms = sorted(atoms)
    return [frozenset(c) for r in range(len(atoms) + 1) for c in itertools.combinations(atoms, r)]


def equivalent(f, g, atoms) -> bool:
    return all(f.evaluate(set(lab)) == g.evaluate(set(lab)) for lab in labels_over(atoms))


def goal_set(tasks, atoms):
    return {frozenset(lab for lab in labels_over(atoms) if t.goal.evaluate(set(lab)))
            for t in tasks}


def brute_force_distance(aut):
    """Event-counting distance by Bellman iteration over every letter of 2^atoms."""
    labels = labels_over(aut.atoms)
    d = np.full(aut.n_states, np.inf)
    for q in recurrent_targets(aut):
        d[q] = 0.0
    for _ in range(aut.n_states * (len(aut.atoms) + 1) + 1):
        for q in range(aut.n_states):
            if d[q] == 0.0:
                continue
            d[q] = min(d[q], min(max(1, len(lab)) + d[aut.step(q, lab)] for lab in labels))
    return d


def check_sound_and_complete(aut):
    """Every letter satisfying a goal moves strictly closer to acceptance, every such letter
    satisfies some goal; the avoid guard is exactly the set of letters into a rejecting sink."""
    d = brute_force_distance(aut)
    assert np.array_equal(d, distance_to_acceptance(aut))
    sub = decompose(aut)
    sinks = set(aut.accepting_sinks()) | set(aut.rejecting_sinks())
    assert set(sub) == set(range(aut.n_states)) - sinks
    labels = labels_over(aut.atoms)
    rej = set(aut.rejecting_sinks())
    for q, tasks in sub.items():
        nxt = [aut.step(q, lab) for lab in labels]
        h = min(max(1, len(lab)) + d[v] for lab, v in zip(labels, nxt))
        for t in tasks:
            assert isinstance(t, ReachAvoid) and t.source == q
            assert d[t.target] < h
            hits = [lab for lab in labels if t.goal.evaluate(set(lab))]
            assert hits, f"goal {t.goal} of state {q} is unsatisfiable"
            assert all(d[aut.step(q, lab)] < h for lab in hits)
            assert "|" not in str(t.goal)  # a conjunction of literals
        covered = {lab for t in tasks for lab in labels if t.goal.evaluate(set(lab))}
        assert covered == {lab for lab, v in zip(labels, nxt) if d[v] < h}
        into_rej = {lab for lab, v in zip(labels, nxt) if v in rej}
        for t in tasks:
            assert {lab for lab in labels if t.avoid.evaluate(set(lab))} == into_rej
    return sub


def test_recurrent_targets_are_accepting_states_on_cycles():
    for spec, semantics in [("G F a & G F b", "infinite"), ("F a & G !o", "infinite"),
                            (TASK, "finite"), ("F a", "finite")]:
        aut = translate(spec, semantics=semantics)
        acc = {q for q, a in aut.graph.nodes(data="accepting") if a}
        cycles = list(nx.simple_cycles(aut.graph))
        if semantics == "finite":
            assert recurrent_targets(aut) == acc
        elif aut.acceptance == "buchi":  # Spot
            on_cycle = {q for q in acc if any(q in c for c in cycles)}
            assert recurrent_targets(aut) == on_cycle
        else:  # the builtin translator's parity (min even): an even state on a cycle of
            # states of priority >= its own
            prio = dict(aut.graph.nodes(data="priority"))
            good = {q for q in aut.graph if prio[q] % 2 == 0
                    and any(q in c and min(prio[x] for x in c) >= prio[q] for c in cycles)}
            assert recurrent_targets(aut) == good
            assert good


@pytest.mark.parametrize("semantics", ["finite", "infinite"])
def test_chapter4_task(semantics):
    aut = translate(TASK, semantics=semantics)
    sub = check_sound_and_complete(aut)
    atoms = aut.atoms
    q0 = aut.initial
    assert len(sub[q0]) == 2
    assert goal_set(sub[q0], atoms) == goal_set(
        [ReachAvoid(q0, 0, parse("r1 & !o"), None), ReachAvoid(q0, 0, parse("r2 & !o"), None)],
        atoms)
    q1 = aut.step(q0, {"r1"})
    assert q1 != q0 and aut.step(q0, {"r2"}) == q1
    assert {t.target for t in sub[q0]} == {q1}
    assert len(sub[q1]) == 1
    (t,) = sub[q1]
    assert equivalent(t.goal, parse("r3 & !o"), atoms)
    acc = t.target
    assert aut.graph.nodes[acc]["accepting"]
    assert acc in recurrent_targets(aut)
    for q in (q0, q1):
        for task in sub[q]:
            assert equivalent(task.avoid, parse("o"), atoms)


def test_sequence():
    aut = translate("F(a & F(b & F c))", semantics="infinite")
    sub = check_sound_and_complete(aut)
    q, chain = aut.initial, []
    while q in sub:
        (t,) = sub[q]
        chain.append(t)
        q = t.target
    assert [sorted(t.goal.atoms) for t in chain] == [["a"], ["b"], ["c"]]
    assert all(str(t.avoid) in ("false", "0") for t in chain)
    assert q in aut.accepting_sinks()


def test_disjunction_gives_one_subtask_per_disjunct():
    aut = translate("F a | F b", semantics="finite")
    sub = check_sound_and_complete(aut)
    tasks = sub[aut.initial]
    assert goal_set(tasks, aut.atoms) == goal_set(
        [ReachAvoid(0, 0, parse("a"), None), ReachAvoid(0, 0, parse("b"), None)], aut.atoms)


def test_guarded_disjunction_with_avoid():
    aut = translate("((F r1) | (F r2)) & G !o", semantics="finite")
    sub = check_sound_and_complete(aut)
    tasks = sub[aut.initial]
    assert len(tasks) == 2
    assert all(equivalent(t.avoid, parse("o"), aut.atoms) for t in tasks)


def test_safety_keeps_out_of_the_bad_letter():
    aut = translate("G !o", semantics="infinite")
    sub = check_sound_and_complete(aut)
    (t,) = sub[aut.initial]
    assert t.target == aut.initial
    assert equivalent(t.goal, parse("!o"), aut.atoms)
    assert equivalent(t.avoid, parse("o"), aut.atoms)


@pytest.mark.parametrize("spec", ["G F a", "G F a & G F b", "G(a -> F b)", "G F a & G !o"])
def test_buchi(spec):
    aut = translate(spec, semantics="infinite")
    # Spot gives a (state-based) Buchi automaton, the builtin translator a parity one
    assert aut.acceptance == ("buchi" if aut.backend == "spot" else "parity")
    sub = check_sound_and_complete(aut)
    assert all(sub[q] for q in sub)  # every live state has somewhere to go


def test_buchi_gf_a_b_alternates():
    aut = translate("G F a & G F b", semantics="infinite")
    sub = decompose(aut)
    # from the initial state, following subtasks reaches an accepting (recurrent) state
    seen, q = set(), aut.initial
    target = recurrent_targets(aut)
    for _ in range(aut.n_states + 1):
        if q in target and seen:
            break
        seen.add(q)
        q = sub[q][0].target
    assert q in target


def test_parity_fg():
    aut = translate("F G a", semantics="infinite")
    sub = check_sound_and_complete(aut)
    d = distance_to_acceptance(aut)
    assert np.isfinite(d[aut.initial])
    assert recurrent_targets(aut)
    assert sub


@pytest.mark.parametrize("spec", ["a U b", "F(a & X b)", "!a U (b & F c)", "G(a -> X b)",
                                  "(a U b) & F c", "F a & F b & G !o"])
@pytest.mark.parametrize("semantics", ["finite", "infinite"])
def test_sound_and_complete_on_more_automata(spec, semantics):
    check_sound_and_complete(translate(spec, semantics=semantics))


def test_event_distance_of_the_chapter4_task():
    aut = translate(TASK, semantics="finite")
    d = distance_to_acceptance(aut)
    q0 = aut.initial
    q1 = aut.step(q0, {"r1"})
    acc = aut.step(q1, {"r3"})
    assert (d[q0], d[q1], d[acc]) == (2.0, 1.0, 0.0)
    assert d[aut.step(q0, {"o"})] == np.inf
    # a plain step count would be 1 at q0 (the letter {r1, r3} jumps to acceptance)
    assert aut.step(q0, {"r1", "r3"}) == acc


# ------------------------------------------------------------------ minimal DNF (no automata)
def table(fn, k):
    return np.array([fn(*[(m >> i) & 1 for i in range(k)]) for m in range(1 << k)], dtype=bool)


def test_minimal_dnf_small_functions():
    atoms = ["o", "r1", "r2"]
    cubes = minimal_dnf(table(lambda o, r1, r2: (r1 or r2) and not o, 3), atoms)
    assert sorted(cubes) == ["!o & r1", "!o & r2"]
    assert minimal_dnf(table(lambda a, b: a != b, 2), ["a", "b"]) in (
        ["a & !b", "!a & b"], ["!a & b", "a & !b"])
    assert minimal_dnf(np.ones(4, bool), ["a", "b"]) == ["true"]
    assert minimal_dnf(np.zeros(4, bool), ["a", "b"]) == []
    with pytest.raises(ValueError, match="Expected a truth table"):
        minimal_dnf(np.ones(3, bool), ["a", "b"])


def test_minimal_dnf_is_equivalent_on_random_functions():
    rng = np.random.default_rng(0)
    atoms = ["a", "b", "c", "d"]
    for _ in range(50):
        truth = rng.random(16) < 0.4
        cubes = minimal_dnf(truth, atoms)
        f = parse(" | ".join(f"({c})" for c in cubes) if cubes else "false")
        got = np.array([f.evaluate({a for i, a in enumerate(atoms) if m >> i & 1})
                        for m in range(16)])
        assert np.array_equal(got, truth)
        # never more cubes than minterms, each cube a prime (no literal can be dropped)
        assert len(cubes) <= max(1, int(truth.sum()))


def test_quoted_atom_names_round_trip():
    cubes = minimal_dnf(np.array([False, True]), ["door open"])
    assert cubes == ['"door open"']
    assert parse(cubes[0]).atoms == frozenset({"door open"})


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=200, deadline=None)
@given(st.integers(min_value=1, max_value=4).flatmap(
    lambda k: st.tuples(st.just(k), st.lists(st.booleans(), min_size=1 << k,
                                             max_size=1 << k))))
def test_minimal_dnf_is_a_cover_by_prime_implicants(case):
    k, bits = case
    atoms = [f"p{i}" for i in range(k)]
    truth = np.array(bits, dtype=bool)
    cubes = minimal_dnf(truth, atoms)

    def holds(cube, m):
        if cube == "true":
            return True
        for lit in cube.split(" & "):
            neg = lit.startswith("!")
            i = int(lit.lstrip("!")[1:])
            if bool(m >> i & 1) == neg:
                return False
        return True

    got = np.array([any(holds(c, m) for c in cubes) for m in range(1 << k)])
    assert np.array_equal(got, truth)
    for c in cubes:  # prime: dropping any literal covers a false point
        lits = [] if c == "true" else c.split(" & ")
        for j in range(len(lits)):
            wider = " & ".join(lits[:j] + lits[j + 1:]) or "true"
            assert any(holds(wider, m) and not truth[m] for m in range(1 << k))
