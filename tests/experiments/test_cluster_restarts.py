"""`ltlrl cluster --restarts N --executor ...`: independent chains, the most likely one kept."""

from __future__ import annotations

import json

import pytest

from ltlrl import irl
from ltlrl.cli import main
from ltlrl.envs import GridWorld, experts
from ltlrl.experiments.clustering import cluster_demonstrations
from ltlrl.experiments.sweep import job_seeds

GRID_MAP = "\n".join(["S....", ".....", "..1..", ".....", "....2"])


@pytest.fixture
def demo_files(tmp_path):
    (tmp_path / "map.txt").write_text(GRID_MAP)
    mdp = GridWorld.from_ascii(GRID_MAP).to_mdp()
    d = experts.generate_demonstrations(seed=3, mdp=mdp,
                                        policies=experts.EXPERT_POLICIES[[0, 2]],
                                        n_per_expert=5, length=10, start=12)
    irl.save_demonstrations(tmp_path / "demos.jsonl", [irl.Trajectory(s, a) for s, a in d.pairs()])
    return tmp_path / "demos.jsonl", tmp_path / "map.txt"


def test_restarts_keep_the_most_likely_chain_whatever_the_executor(demo_files, tmp_path):
    demos, grid_map = demo_files
    singles = [cluster_demonstrations(demos, grid_map, seed=s, proposal="prior", progress=False)
               for s in job_seeds(7, 3)]
    best = max(r.log_likelihood for r in singles)
    by_executor = {}
    for executor in ("serial", "threads:2"):
        rep = cluster_demonstrations(demos, grid_map, seed=7, restarts=3, executor=executor,
                                     proposal="prior", progress=False,
                                     out=tmp_path / executor.replace(":", "_"))
        by_executor[executor] = rep
        assert rep.log_likelihood == pytest.approx(best, abs=1e-9)
    assert by_executor["serial"].labels == by_executor["threads:2"].labels


def test_cli_restarts_and_bad_value(demo_files, tmp_path, capsys):
    demos, grid_map = demo_files
    out = tmp_path / "cli"
    # the chains of Algorithm 4 as printed (1 s; the CLI's default split-merge chains take 5 s,
    # and the split-merge path is run just below)
    code = main(["cluster", str(demos), "--map", str(grid_map), "--restarts", "2",
                 "--executor", "serial", "--proposal", "prior", "--quiet", "--out", str(out)])
    assert code == 0
    data = json.loads((out / "clusters.json").read_text())
    assert data["restarts"] == 2 and data["proposal"] == "prior"
    out = tmp_path / "split-merge"
    code = main(["cluster", str(demos), "--map", str(grid_map), "--proposal", "split-merge",
                 "--quiet", "--out", str(out)])
    assert code == 0
    data = json.loads((out / "clusters.json").read_text())
    assert data["proposal"] == "split-merge" and sorted(data["sizes"]) == [5, 5]
    code = main(["cluster", str(demos), "--map", str(grid_map), "--restarts", "0", "--quiet"])
    assert code == 2
    assert "restarts" in capsys.readouterr().err
