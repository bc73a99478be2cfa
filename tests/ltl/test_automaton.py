"""The Automaton object: step / transition_table / sinks / HOA / dot, checked against
Spot's reading of our HOA."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from ltlrl.ltl import Automaton, parse, translate
from ltlrl.ltl.formula import TRUE

from .helpers import THESIS_TASK, all_labels

BACKENDS = ["builtin", "spot"]


def _spot_successor(spot, aut, q, label, aps):
    """Successor of q on label in a Spot automaton, following its HOA edges."""
    import buddy  # importable once spot is imported (Spot's BDD library)

    bdict = aut.get_dict()
    val = buddy.bddtrue
    for name in aps:
        v = bdict.varnum(spot.formula.ap(name))
        if v < 0:
            continue
        lit = buddy.bdd_ithvar(v) if name in label else buddy.bdd_nithvar(v)
        val = val & lit
    targets = [e.dst for e in aut.out(q) if (e.cond & val) != buddy.bddfalse]
    return targets


@pytest.mark.requires_spot
@pytest.mark.parametrize("spec,semantics", [
    (THESIS_TASK, "infinite"), (THESIS_TASK, "finite"), ("G F a & G(b -> X c)", "infinite"),
    ("F G a | G F b", "infinite"), ("a U (b & X c)", "finite"),
])
def test_step_follows_the_hoa_edges_read_by_spot(spec, semantics):
    import spot
    backend = "spot" if spec.startswith(("G F", "F G")) else "builtin"
    aut = translate(spec, semantics=semantics, backend=backend)
    sp = spot.automaton(aut.to_hoa())
    assert sp.num_states() == aut.n_states
    assert sp.get_init_state_number() == aut.initial
    assert sp.is_deterministic() and spot.is_complete(sp)
    labels = all_labels(aut.atoms)
    table = aut.transition_table(labels)
    assert table.shape == (aut.n_states, len(labels))
    for q in range(aut.n_states):
        for j, label in enumerate(labels):
            targets = _spot_successor(spot, sp, q, label, aut.atom_order)
            assert targets == [aut.step(q, label)] == [table[q, j]]
        if aut.acceptance == "parity":
            assert list(sp.state_acc_sets(q).sets()) == [aut.priority(q)]
        else:
            assert sp.state_is_accepting(q) == aut.is_accepting(q)


def test_step_ignores_unknown_atoms_and_accepts_any_iterable():
    aut = translate("F(a & X b)", backend="builtin")
    q = aut.step(aut.initial, ["a", "zz"])
    assert q == aut.step(aut.initial, {"a"}) == aut.step(aut.initial, iter(("a",)))
    assert aut.step(q, frozenset({"b", "other"})) in aut.accepting_sinks()
    with pytest.raises(TypeError, match="Expected an iterable of atom names"):
        aut.step(aut.initial, "a")
    with pytest.raises(ValueError, match="Expected a state in 0.."):
        aut.step(aut.n_states, {"a"})


def test_transition_table_matches_step_on_random_labels():
    aut = translate(THESIS_TASK, backend="builtin")
    rng = np.random.default_rng(0)
    names = ["r1", "r2", "r3", "o", "x"]
    labels = [{n for n in names if rng.random() < 0.4} for _ in range(50)]
    table = aut.transition_table(labels)
    assert table.dtype.kind == "i"
    for q in range(aut.n_states):
        assert [aut.step(q, lab) for lab in labels] == table[q].tolist()


def _spot_from_state(spot, aut_hoa, q):
    a = spot.automaton(aut_hoa)
    a.set_init_state(q)
    return a


@pytest.mark.requires_spot
@pytest.mark.parametrize("spec,semantics,backend", [
    (THESIS_TASK, "infinite", "builtin"), (THESIS_TASK, "infinite", "spot"),
    ("G F a | F b", "infinite", "spot"), ("F G a & F b", "infinite", "spot"),
    ("(G F a & F G b) | X X c", "infinite", "spot"), ("a W b & F c", "infinite", "builtin"),
])
def test_sinks_match_spot_universality_and_emptiness(spec, semantics, backend):
    import spot
    aut = translate(spec, semantics=semantics, backend=backend)
    hoa = aut.to_hoa()
    for q in range(aut.n_states):
        a = _spot_from_state(spot, hoa, q)
        assert (q in aut.rejecting_sinks()) == a.is_empty()
        assert (q in aut.accepting_sinks()) == spot.complement(a).is_empty()


def test_sinks_finite_semantics():
    aut = translate(THESIS_TASK, semantics="finite", backend="builtin")
    # After r1 then r3 without o: accepted now, but o later would falsify: not a sink.
    q = aut.run([{"r1"}, {"r3"}])[-1]
    assert aut.is_accepting(q) and q not in aut.accepting_sinks()
    dead = aut.step(aut.initial, {"o"})
    assert dead in aut.rejecting_sinks()
    done = translate("F(a & X[!] b)", semantics="finite", backend="builtin")
    q = done.run([{"a"}, {"b"}])[-1]
    assert q in done.accepting_sinks()


def test_hoa_round_trip_keeps_everything():
    for spec, sem, backend in [(THESIS_TASK, "finite", "builtin"),
                               (THESIS_TASK, "infinite", "builtin"),
                               ("F G a | G F b", "infinite", "spot")]:
        if backend == "spot":
            pytest.importorskip("spot", exc_type=ImportError)
        aut = translate(spec, semantics=sem, backend=backend)
        back = Automaton.from_hoa(aut.to_hoa())
        assert back.acceptance == aut.acceptance
        assert back.n_states == aut.n_states and back.initial == aut.initial
        assert back.atoms == aut.atoms
        assert back.formula == parse(spec)
        assert np.array_equal(back.valuation_table(), aut.valuation_table())
        assert np.array_equal(back.accepting_mask, aut.accepting_mask)


def test_from_hoa_completes_with_a_rejecting_sink_and_rejects_bad_input():
    text = """HOA: v1
States: 1
Start: 0
AP: 1 "a"
Acceptance: 1 Inf(0)
--BODY--
State: 0 {0}
[0] 0
--END--
"""
    aut = Automaton.from_hoa(text)
    assert aut.n_states == 2 and aut.acceptance == "buchi"
    assert aut.step(0, set()) == 1 and 1 in aut.rejecting_sinks()
    with pytest.raises(ValueError, match="Expected a deterministic automaton"):
        Automaton.from_hoa(text.replace("[0] 0", "[0] 0\n[t] 0"))
    with pytest.raises(ValueError, match="Expected state-based acceptance"):
        Automaton.from_hoa(text.replace("[0] 0", "[0] 0 {0}"))
    with pytest.raises(ValueError, match="Expected Büchi"):
        Automaton.from_hoa(text.replace("Acceptance: 1 Inf(0)", "Acceptance: 1 Fin(0)"))


def test_constructor_validates_graph():
    g = nx.MultiDiGraph()
    g.add_node(0, accepting=True)
    g.add_node(1, accepting=False)
    g.add_edge(0, 1, guard=parse("a"))
    g.add_edge(1, 1, guard=TRUE)
    with pytest.raises(ValueError, match="Expected a complete automaton, got state 0"):
        Automaton(g, initial=0, atoms={"a"}, acceptance="buchi")
    g.add_edge(0, 0, guard=parse("!a"))
    aut = Automaton(g, initial=0, atoms={"a"}, acceptance="buchi")
    assert aut.step(0, {"a"}) == 1 and aut.step(0, set()) == 0
    g.add_edge(0, 0, guard=parse("a & b"))
    with pytest.raises(ValueError, match="Expected a deterministic automaton, got state 0"):
        Automaton(g, initial=0, atoms={"a", "b"}, acceptance="buchi")
    h = nx.MultiDiGraph()
    h.add_node(0)
    h.add_edge(0, 0, guard=TRUE)
    with pytest.raises(ValueError, match="Expected a bool 'accepting' on state 0"):
        Automaton(h, initial=0, atoms=(), acceptance="buchi")
    with pytest.raises(ValueError, match="Expected an int priority"):
        Automaton(h, initial=0, atoms=(), acceptance="parity")
    with pytest.raises(ValueError, match="Expected acceptance among"):
        Automaton(h, initial=0, atoms=(), acceptance="rabin")


def test_graph_attributes_and_dot():
    aut = translate(THESIS_TASK, backend="builtin")
    for q, data in aut.graph.nodes(data=True):
        assert isinstance(data["accepting"], bool)
        assert data["residual"] is not None
    for _, _, data in aut.graph.edges(data=True):
        assert data["guard"].is_propositional() and data["guard"].atoms <= aut.atoms
    assert aut.residual(aut.initial) == parse(THESIS_TASK)
    dot = aut.to_dot()
    assert dot.startswith("digraph") and "doublecircle" in dot and "->" in dot
    assert aut.to_text().count("state ") == aut.n_states


def _spot_case(*values):
    return pytest.param(*values, marks=pytest.mark.requires_spot)


@pytest.mark.parametrize("spec,semantics,backend", [
    (THESIS_TASK, "infinite", "builtin"), (THESIS_TASK, "finite", "builtin"),
    _spot_case(THESIS_TASK, "infinite", "spot"), _spot_case(THESIS_TASK, "finite", "spot"),
    _spot_case("F G a | G F (b <-> X c)", "infinite", "spot"),
    _spot_case("G(a -> X[!] b) | F c", "finite", "spot"),
    _spot_case("F p1 & F p2 & F p3 & F p4 & F p5", "infinite", "spot"),
])
def test_backend_guards_agree_with_their_successor_table(spec, semantics, backend):
    """Backends give the table and build guards lazily: rebuild the table from the guards
    (after other translations have churned Spot's BDD variables) and compare."""
    import gc

    aut = translate(spec, semantics=semantics, backend=backend)
    gc.collect()
    for other in ["G F x & F y", "z U (w & X v)"]:
        translate(other, backend="spot" if backend == "spot" else "auto")
    gc.collect()
    rebuilt = Automaton(aut.graph, initial=aut.initial, atoms=aut.atoms,
                        acceptance=aut.acceptance)
    assert np.array_equal(rebuilt.valuation_table(), aut.valuation_table())
    assert rebuilt.n_edges == aut.n_edges == aut.graph.number_of_edges()


@pytest.mark.requires_spot
def test_more_than_16_atoms_steps_by_guards():
    import spot
    spec = " & ".join(f"F a{i}" for i in range(3)) + " & G(" + " | ".join(
        f"b{i}" for i in range(15)) + ")"
    aut = translate(spec, backend="spot")
    assert len(aut.atoms) == 18
    sp = spot.automaton(aut.to_hoa())
    rng = np.random.default_rng(1)
    names = sorted(aut.atoms)
    labels = [{n for n in names if rng.random() < 0.15} for _ in range(40)]
    table = aut.transition_table(labels)
    for q in range(aut.n_states):
        for j, label in enumerate(labels):
            assert _spot_successor(spot, sp, q, label, aut.atom_order) == [table[q, j]]
    assert spot.are_equivalent(sp, spot.translate(spec))


@pytest.mark.parametrize("backend", [
    "builtin", pytest.param("spot", marks=pytest.mark.requires_spot)])
def test_automata_pickle_for_process_pools(backend):
    import pickle

    aut = translate(THESIS_TASK, semantics="finite", backend=backend)
    back = pickle.loads(pickle.dumps(aut))
    assert np.array_equal(back.valuation_table(), aut.valuation_table())
    assert back.graph.number_of_edges() == aut.n_edges
    assert back.accepting_sinks() == aut.accepting_sinks()
    assert back.formula == aut.formula and back.acceptance == "finite"
