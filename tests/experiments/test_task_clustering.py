"""The task-constrained clustering study (``ltlrl reproduce clustering``, issue 16): its
settings do what docs/task_clustering.md says, a tiny end-to-end run, and (slow) the goal on
fresh data."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ltlrl import irl
from ltlrl.cli import main
from ltlrl.envs import driving
from ltlrl.experiments import task_clustering as tc


def test_product_features_replicate_per_automaton_state():
    st = tc.build_setting("grid5", slip=0.1)
    prod = st.product
    phi = st.features["actions"]                               # (25, 4, 4)
    live = ~st.terminal
    F = tc.product_features(phi, prod, states=live)
    blocks = tc.describe_product_features(prod, 4, states=live)
    q = np.asarray(prod.automaton_state)
    assert [b["automaton_state"] for b in blocks] == sorted(set(q[live].tolist()))
    assert F.shape == (prod.n_states, 4, 4 * len(blocks))
    for k, b in enumerate(blocks):
        assert b["columns"] == [4 * k, 4 * k + 4] and not b["accepting"]
        sel = q == b["automaton_state"]
        # the block holds the MDP features there, zeros everywhere else
        np.testing.assert_array_equal(F[sel][:, :, 4 * k:4 * k + 4],
                                      phi[np.asarray(prod.mdp_state)[sel]])
        assert not F[~sel][:, :, 4 * k:4 * k + 4].any()
    with pytest.raises(ValueError, match="shape"):
        tc.product_features(phi[:, :, 0], prod)


def test_grid_experts_satisfy_the_task_in_their_own_way():
    for name, cells in (("grid5", ({20}, {4})), ("chapter4", (None, None))):
        st = tc.build_setting(name, slip=0.05)
        demos, experts, _ = tc.generate_demonstrations(st, noise=0.05, n_per_expert=10,
                                                       seed=3)
        prod = st.product
        assert all(prod.accepting[d.states[-1]] for d in demos)
        mdp_demos = tc._to_mdp(demos, prod)
        # what a user records lifts back to the same product runs
        for a, b in zip(irl.lift(mdp_demos, prod), demos):
            np.testing.assert_array_equal(a.states, b.states)
        labels = [[set().union(*(st.mdp.labels[s] for s in d.states)) for d in mdp_demos]]
        visited = labels[0]
        for e, region in enumerate(("r1", "r2")):
            own = [region in v for v, k in zip(visited, experts) if k == e]
            assert np.mean(own) >= 0.9, (name, e)
        if name == "grid5":
            # over a whole demonstration both experts move up about as often as right
            for e in (0, 1):
                acts = np.concatenate([d.actions for d, k in zip(demos, experts) if k == e])
                up, right = np.mean(acts == 1), np.mean(acts == 0)
                assert abs(up - right) < 0.15


def test_driving_styles_differ_only_given_the_automaton_state():
    """Both styles brake about as often when the next car is far (what the MDP's features
    see); given the automaton state (the side of the last overtake) they are opposite."""
    st = tc.build_setting("driving", slip=0.1)
    demos, experts, _ = tc.generate_demonstrations(st, noise=0.1, n_per_expert=150, seed=0)
    task = driving.driving_task(n_lanes=tc.DRIVING_LANES)
    prod = st.product
    far_state = task.situation()[np.asarray(prod.mdp_state)] == 0
    q = np.asarray(prod.automaton_state)
    q_left = prod.automaton.step(prod.automaton.initial, frozenset({"pass_left"}))
    rates = {}
    for e in (0, 1):
        s = np.concatenate([d.states[:-1] for d, k in zip(demos, experts) if k == e])
        a = np.concatenate([d.actions for d, k in zip(demos, experts) if k == e])
        far = far_state[s]
        rates[e] = (np.mean(a[far] == 5), np.mean(a[far & (q[s] == q_left)] == 5),
                    np.mean(a[far & (q[s] != q_left)] == 5))
    assert abs(rates[0][0] - rates[1][0]) < 0.05          # marginally the same
    assert rates[0][1] - rates[0][2] > 0.6                 # eases off after left overtakes
    assert rates[1][2] - rates[1][1] > 0.6                 # after right overtakes


def test_kmeans_recovers_separated_groups():
    rng = np.random.default_rng(0)
    X = np.concatenate([rng.normal(0, 0.1, (10, 2)), rng.normal(3, 0.1, (12, 2))])
    labels = tc.kmeans(X, 2, seed=1)
    assert irl.adjusted_rand_index(np.repeat([0, 1], [10, 12]), labels) == 1.0
    np.testing.assert_array_equal(labels, tc.kmeans(X, 2, seed=1))
    with pytest.raises(ValueError, match="1 <= k"):
        tc.kmeans(X, 0)


def test_study_tiny_end_to_end(tmp_path):
    out = tmp_path / "clustering"
    res = tc.task_clustering_study(out, runs=1, executor="serial", progress=False,
                                   feature_runs=1, small=True)
    data = json.loads((out / "task_clustering.json").read_text())
    assert data["failed_jobs"] == [] and set(data["summary"]) == set(tc.SETTINGS)
    for name in tc.SETTINGS:
        (run,) = data["runs"][name]
        keys = {f"{m}, {w}" for m in tc.METHODS for w in ("plain", "product")}
        keys |= {f"np, {v}" for v in tc.FEATURE_VARIANTS}
        assert set(run["results"]) == keys
        for key, r in run["results"].items():
            assert -1.0 <= r["ari"] <= 1.0 and 0.0 <= r["nmi"] <= 1.0, key
            assert r["evd"] >= -1e-6 and r["evd_soft"] >= -1e-6, key    # V* is optimal
            assert r["held_out_ll_per_step"] < 0, key
        assert run["results"]["maxent, product"]["n_clusters"] == 1
        assert set(data["goal"][name]) >= {"met", "plain_ari_max"}
        blocks = data["setup"]["settings"][name]["product_feature_blocks"]
        # the blocks of automaton states where no action is taken are dropped: accepting
        # (the grids' tasks end there) and rejecting sinks; the driving rule never ends
        assert len(blocks) == 2 and not any(b["rejecting"] for b in blocks)
        assert any(b["accepting"] for b in blocks) == (name == "driving")
    for fig in res["figures"]:
        assert (out / fig).stat().st_size > 1000, fig
    assert "task_clustering_features.png" in res["figures"]
    assert tc.summary_lines(res)


def test_reproduce_clustering_checks_its_arguments(tmp_path, capsys):
    assert main(["reproduce", "clustering", "--runs", "0", "--out", str(tmp_path)]) == 2
    assert "--runs >= 1" in capsys.readouterr().err
    with pytest.raises(ValueError, match="settings among"):
        tc.task_clustering_study(tmp_path, settings=("highway",))
    with pytest.raises(ValueError, match="feature_runs"):
        tc.task_clustering_study(tmp_path, feature_runs=-1)


def test_cluster_spec_lists_the_product_features(tmp_path):
    from ltlrl.envs import GridWorld, experts
    from ltlrl.experiments.clustering import cluster_demonstrations

    grid_map = "\n".join(["S...3", ".....", "1...2"])
    (tmp_path / "map.txt").write_text(grid_map)
    mdp = GridWorld.from_ascii(grid_map).to_mdp()
    d = experts.generate_demonstrations(seed=1, mdp=mdp, policies=experts.EXPERT_POLICIES[[0]],
                                        n_per_expert=4, length=8)
    irl.save_demonstrations(tmp_path / "demos.jsonl",
                            [irl.Trajectory(s, a) for s, a in d.pairs()])
    cluster_demonstrations(tmp_path / "demos.jsonl", tmp_path / "map.txt",
                           spec="F(r1 & F r3)", backend="builtin", proposal="prior",
                           out=tmp_path / "out", progress=False)
    data = json.loads((tmp_path / "out" / "clusters.json").read_text())
    blocks = data["product_feature_blocks"]
    # action features (4) replicated per automaton state: block q holds columns 4q..4q+3
    assert [b["columns"] for b in blocks] == [[4 * q, 4 * q + 4] for q in range(len(blocks))]
    assert sum(b["product_states"] for b in blocks) == data["n_states"]
    assert len(data["thetas"][0]) == 4 * len(blocks)
    assert any(b["accepting"] for b in blocks)


@pytest.mark.slow
def test_study_goal_on_fresh_data(tmp_path):
    """Issue 16's goal on 4 data sets per setting that neither the tuning (seed 1000) nor the
    report (seed 0) used: plain below 0.5 ARI everywhere, the product at ARI >= 0.9."""
    res = tc.task_clustering_study(tmp_path, runs=4, seed=7, executor="local:2",
                                   progress=False, feature_runs=0)
    for name in tc.SETTINGS:
        g = res["goal"][name]
        assert g["plain_ari_max"] < 0.5, name
        assert g["product_share_ari_at_least_0.9"] >= 0.75, name
