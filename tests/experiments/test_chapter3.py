"""Tiny end-to-end runs of ``ltlrl reproduce chapter3`` and ``ltlrl cluster``."""

import json

import numpy as np
import pytest

from ltlrl import irl
from ltlrl.cli import main
from ltlrl.envs import driving, experts
from ltlrl.experiments import chapter3
from ltlrl.experiments.sweep import job_seeds


# The smoke runs of the default test run take one sweep with one split proposal per split
# move (every code path of the parts, a few seconds); the runs with three sweeps and the
# algorithms' own split proposals (about 40 s each) are marked slow.
@pytest.mark.parametrize("knobs", [
    pytest.param({"max_iter": 1, "split_proposals": 1}, id="one-sweep"),
    pytest.param({"max_iter": 3}, id="three-sweeps", marks=pytest.mark.slow)])
def test_reproduce_chapter3_tiny(tmp_path, knobs):
    out = tmp_path / "c3"
    res = chapter3.reproduce_chapter3(out, runs=1, executor="serial", progress=False,
                                      small=True, **knobs,
                                      parts=("gridworld", "gridworld-maxent", "driving",
                                             "highway"))
    data = json.loads((out / "chapter3.json").read_text())
    assert data["gridworld"]["summary"]["parametric"]["runs"] == 1
    assert data["gridworld"]["summary"]["nonparametric"]["runs"] == 1
    run = data["gridworld"]["runs"]["nonparametric"][0]
    assert 0 <= run["ari"] <= 1 and run["n_clusters"] >= 1
    for part in ("driving", "highway"):
        assert data[part]["likelihood_maxent"] > 0 and data[part]["likelihood_bcirl"] > 0
        assert sum(data[part]["sizes"]) == 10
        assert set(data[part]["variants"]) >= {"MaxEnt IRL, indicators",
                                               "nonparametric BCIRL, indicators+x"}
    for name in ("fig3_1_responsibilities.png", "gridworld_recovery.png",
                 "gridworld_policies.png", "fig3_2_driving.png", "fig3_4_3_5_highway.png",
                 "driving_responsibilities.png", "highway_responsibilities.png"):
        assert (out / name).stat().st_size > 1000, name
    assert chapter3.summary_lines(res)


@pytest.mark.parametrize("knobs", [
    pytest.param({"n_per_style": 3, "length": 10, "max_iter": 1, "split_proposals": 1},
                 id="one-sweep"),
    pytest.param({"n_per_style": 4, "length": 12, "max_iter": 3}, id="three-sweeps",
                 marks=pytest.mark.slow)])
def test_styles_study_tiny_and_its_diagnosis(knobs):
    res = chapter3.styles_study(runs=1, seed=2, executor="serial", progress=False, **knobs)
    assert set(res["summary"]) == {f"{t}, {f}, {p}" for t in ("driving", "highway")
                                   for f in chapter3.FEATURE_SETS
                                   for p in ("split-merge", "prior")}
    for rs in res["runs"].values():
        (r,) = rs
        assert sum(r["sizes"]) == 2 * knobs["n_per_style"] and 0 < r["purity"] <= 1
        d = r["diagnosis"]
        # the styles' partition refitted: new demonstrations have finite, negative
        # log-likelihoods under both partitions
        assert np.isfinite(d["score_styles"]) and d["held_out_styles"] < 0
        assert np.isfinite(d["score_found"]) and d["held_out_found"] < 0
    # the same config gives the same run: a split-merge job of the study, run again on its own
    (seed,) = job_seeds(2, 1)
    cfg = {"task": "driving", "features": "indicators", "proposal": "split-merge",
           "seed": seed, "alpha": 3.0, **knobs}
    (again,) = res["runs"]["driving, indicators, split-merge"]
    assert chapter3.styles_job(cfg) | {"seconds": 0} == again | {"seconds": 0}
    with pytest.raises(ValueError, match="task"):
        chapter3.styles_job({**cfg, "task": "racing"})


def test_gridworld_job_is_a_pure_function_of_its_config():
    cfg = {"algorithm": "nonparametric", "seed": 5, "max_iter": 2, "n_per_expert": 4,
           "length": 10}
    a, b = chapter3.gridworld_job(cfg), chapter3.gridworld_job(cfg)
    assert a["responsibilities"] == b["responsibilities"] and a["ari"] == b["ari"]
    with pytest.raises(ValueError, match="algorithm"):
        chapter3.gridworld_job({"algorithm": "kmeans", "seed": 0})


def test_demonstration_likelihood_by_hand():
    mdp = experts.grid_mdp(3)
    uniform = np.full((9, 4), 0.25)
    d = experts.generate_demonstrations(seed=0, mdp=mdp, n_per_expert=2, length=5)
    demos = [irl.Trajectory(s, a) for s, a in d.pairs()]
    assert chapter3.demonstration_likelihood(mdp, uniform, np.ones(1), demos) == \
        pytest.approx(0.25)
    # a mixture of the true experts: each demo's likelihood is 1/4 * 0.5**5 summed over the
    # experts that could have produced it
    pols = experts.expert_policy_table(9)
    lik = chapter3.demonstration_likelihood(mdp, pols, np.full(4, 0.25), demos)
    assert 0.5 * 0.25 ** (1 / 5) <= lik <= 0.5


@pytest.mark.parametrize("seed", [0, 1])
def test_driving_rewards_learned_per_style_classify_new_demonstrations(seed):
    # the learning claim behind the driving experiment: with the situation x action
    # indicators, MaxEnt IRL on each style's demonstrations gives rewards whose policies
    # tell the styles apart on *new* demonstrations (held out, fresh traffic)
    task = driving.driving_task()
    phi = task.features[:, :, :-1]
    rolls, style = driving.generate_driving_demonstrations(task, n_per_style=15, seed=seed)
    demos = [irl.Trajectory(r.states, r.actions) for r in rolls]
    fits = [irl.maxent_irl(task.mdp, phi, [d for d, s in zip(demos, style) if s == k],
                           gamma=0.9, seed=seed, progress=False, max_iter=150)
            for k in (0, 1)]
    test, test_style = driving.generate_driving_demonstrations(task, n_per_style=20,
                                                               seed=100 + seed)
    test = [irl.Trajectory(r.states, r.actions) for r in test]
    L = irl.trajectory_log_likelihood(task.mdp, np.stack([f.policy for f in fits]), test,
                                      include_dynamics=False)
    predicted = (L[:, 1] > L[:, 0]).astype(int)
    assert np.mean(predicted == test_style) >= 0.9


def test_cluster_command(tmp_path, capsys):
    grid_map = "\n".join(["S....", ".....", "..1..", ".....", "....2"])
    (tmp_path / "map.txt").write_text(grid_map)
    from ltlrl.envs import GridWorld

    mdp = GridWorld.from_ascii(grid_map).to_mdp()
    d = experts.generate_demonstrations(seed=0, mdp=mdp, policies=experts.EXPERT_POLICIES[[0, 2]],
                                        n_per_expert=6, length=12, start=12)
    demos = [irl.Trajectory(s, a) for s, a in d.pairs()]
    irl.save_demonstrations(tmp_path / "demos.jsonl", demos)
    out = tmp_path / "out"
    code = main(["cluster", str(tmp_path / "demos.jsonl"), "--map", str(tmp_path / "map.txt"),
                 "--out", str(out), "--quiet", "--seed", "1"])
    assert code == 0
    data = json.loads((out / "clusters.json").read_text())
    assert len(data["labels"]) == 12 and sum(data["sizes"]) == 12
    assert irl.adjusted_rand_index(d.expert, data["labels"]) == pytest.approx(1.0)
    with np.load(out / "policies.npz", allow_pickle=False) as z:
        assert z["policies"].shape == (data["n_clusters"], 25, 4)
    assert (out / "responsibilities.png").exists()
    # on the product of a task (with Algorithm 4 as printed: the split-merge path ran above)
    code = main(["cluster", str(tmp_path / "demos.jsonl"), "--map", str(tmp_path / "map.txt"),
                 "--spec", "F r1", "--backend", "builtin", "--proposal", "prior", "--quiet",
                 "--out", str(tmp_path / "prod")])
    assert code == 0
    prod = json.loads((tmp_path / "prod" / "clusters.json").read_text())
    assert prod["on_product"] and prod["proposal"] == "prior" and sum(prod["sizes"]) == 12
    # bad input: one line, exit code 2
    code = main(["cluster", str(tmp_path / "demos.jsonl"), "--map", str(tmp_path / "map.txt"),
                 "--features", "colours", "--quiet"])
    assert code == 2
    assert "features" in capsys.readouterr().err


def test_reproduce_cli_rejects_bad_runs(capsys):
    assert main(["reproduce", "chapter3", "--runs", "0", "--quiet"]) == 2
    assert "--runs" in capsys.readouterr().err


def test_split_proposals_reach_every_split_merge_clustering(tmp_path):
    # the smoke tests' knob is passed on (nonparametric_bcirl rejects 0 split proposals)
    with pytest.raises(ValueError, match="split_proposals"):
        chapter3.styles_job({"task": "driving", "features": "indicators", "seed": 0,
                             "n_per_style": 2, "length": 5, "split_proposals": 0})
    # ... and only to the split-merge ones
    assert chapter3.styles_job({"task": "driving", "features": "indicators", "seed": 0,
                                "proposal": "prior", "n_per_style": 2, "length": 5,
                                "max_iter": 1, "split_proposals": 0})["n_clusters"] >= 1
    with pytest.raises(ValueError, match="split_proposals"):
        chapter3.gridworld_job({"algorithm": chapter3.GRID_SPLIT_MERGE, "seed": 0,
                                "n_per_expert": 2, "length": 5, "split_proposals": 0})
    with pytest.raises(ValueError, match="split_proposals"):
        chapter3.reproduce_chapter3(tmp_path, small=True, max_iter=1, progress=False,
                                    parts=("driving",), split_proposals=0)
