"""Faults a new user meets on the command line, the experiments and the IRL inputs (issue 15).

One test (or a few) per item of the issue's list, each written so that it fails on the code
before the fix: a traceback instead of one message, a wrong exit code, work done before a
bad ``--out`` is noticed, a silently wrong answer. CLI calls go through ``ltlrl.cli.main``
in-process (fast) except where a real signal or a real closed pipe is the point.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import types
import warnings
from pathlib import Path

import numpy as np
import pytest

from ltlrl.cli import main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
TUTORIAL = ROOT / "docs" / "tutorial.md"
UNWRITABLE = "/proc/1/ltlrl-out"  # even root may not create anything there

SMALL_MAP = "S..1\n.#..\n...3\n"


def _one_error_line(err: str, command: str) -> str:
    """The stderr of a failed command: exactly one line, ``ltlrl COMMAND: error: ...``."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"ltlrl {command}: error: "), err
    assert "Traceback" not in err
    return lines[0]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


@pytest.fixture
def demos_file(tmp_path):
    """Four demonstrations on SMALL_MAP (states of the 4 x 3 grid) and the map."""
    from ltlrl import irl

    mp = tmp_path / "map.txt"
    mp.write_text(SMALL_MAP)
    path = tmp_path / "demos.jsonl"
    # the map's first line is the top row: S is cell (0, 2) = state 8; action 0 = right
    irl.save_demonstrations(path, [irl.Trajectory([8, 9, 10], [0, 0]),
                                   irl.Trajectory([8, 9, 10], [0, 0]),
                                   irl.Trajectory([8, 4, 0], [3, 3]),
                                   irl.Trajectory([8, 4, 0], [3, 3])])
    return path, mp


# --------------------------------------------------------------------------- item 14
def test_a_user_error_of_the_os_family_is_one_message_and_exit_2(tmp_path, capsys,
                                                                 demos_file):
    _, mp = demos_file
    folder = tmp_path / "a_folder.jsonl"
    folder.mkdir()
    assert main(["cluster", str(folder), "--map", str(mp), "--quiet"]) == 2
    line = _one_error_line(capsys.readouterr().err, "cluster")
    assert "a_folder.jsonl" in line and "folder" in line
    # a missing file: the library's message, not a raw "[Errno 2] No such file or directory"
    assert main(["cluster", str(tmp_path / "nope.jsonl"), "--map", str(mp)]) == 2
    line = _one_error_line(capsys.readouterr().err, "cluster")
    assert "[Errno" not in line and "Expected a demonstrations file" in line
    assert "nope.jsonl" in line and "no such file" in line


def test_a_raw_os_error_is_reworded_without_its_errno(monkeypatch, capsys):
    import ltlrl.experiments.commands as commands

    def denied(*a, **k):
        raise PermissionError(13, "Permission denied", "/some/file")

    monkeypatch.setattr(commands, "translate_command", denied)
    assert main(["translate", "F a"]) == 2
    assert _one_error_line(capsys.readouterr().err, "translate") == (
        "ltlrl translate: error: /some/file: permission denied")


def test_an_internal_error_is_one_line_exit_1_and_debug_shows_the_traceback(monkeypatch,
                                                                             capsys):
    import ltlrl.experiments.commands as commands

    def bug(*a, **k):
        raise TypeError("unsupported operand type(s) for +: 'int' and 'str'\nsecond line")

    monkeypatch.setattr(commands, "translate_command", bug)
    assert main(["translate", "F a"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("ltlrl translate: internal error: TypeError: unsupported operand")
    assert "second line" not in err and "report" in err and "--debug" in err
    for argv in (["--debug", "translate", "F a"], ["translate", "F a", "--debug"]):
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert "Traceback (most recent call last)" in err and "in bug" in err
        assert err.rstrip().splitlines()[-1].startswith("ltlrl translate: internal error:")


def test_library_errors_are_user_errors(monkeypatch, capsys):
    import ltlrl.experiments.commands as commands
    from ltlrl.learners.dp import ConvergenceError

    def diverges(*a, **k):
        raise ConvergenceError("value iteration did not converge in 100000 sweeps")

    monkeypatch.setattr(commands, "translate_command", diverges)
    assert main(["translate", "F a"]) == 2
    assert "did not converge" in _one_error_line(capsys.readouterr().err, "translate")


def test_a_sweep_error_is_a_user_error_only_when_every_job_raised_one():
    from ltlrl.cli import _is_user_error
    from ltlrl.experiments.sweep import SweepError, sweep

    def job(x):
        if x == 1:
            raise ValueError("Expected a positive number, got -1")
        if x == 2:
            raise KeyError("internal")
        return x

    with pytest.raises(SweepError) as only_bad_input:
        sweep(job, [0, 1], executor="serial", progress=False, raise_on_error=True)
    assert _is_user_error(only_bad_input.value)
    with pytest.raises(SweepError) as with_a_bug:
        sweep(job, [1, 2], executor="serial", progress=False, raise_on_error=True)
    assert not _is_user_error(with_a_bug.value)


def test_every_option_of_every_command_has_help_text():
    from ltlrl.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in sub.choices.items():
        for action in p._actions:
            if action.option_strings and action.dest != "help":
                assert action.help, f"ltlrl {name} {action.option_strings[0]} has no help"


# --------------------------------------------------------------------------- item 12
def test_the_serial_executor_stops_at_ctrl_c_instead_of_running_the_other_jobs():
    from ltlrl.experiments.sweep import SerialExecutor, sweep

    ran = []

    def job(i):
        ran.append(i)
        if i == 3:
            raise KeyboardInterrupt
        return i

    with pytest.raises(KeyboardInterrupt):
        sweep(job, range(40), executor="serial", progress=False)
    assert ran == [0, 1, 2, 3]
    # learners.compare submits every run first: submit itself must not swallow the interrupt
    ran.clear()
    with pytest.raises(KeyboardInterrupt):
        ex = SerialExecutor()
        for i in range(40):
            ex.submit(job, i)
    assert ran == [0, 1, 2, 3]


def test_ctrl_c_during_a_run_is_one_line_exit_130_and_leaves_no_partial_file(tmp_path):
    """A real SIGINT to the process group (what a terminal sends), local:2 workers."""
    exp = tmp_path / "long.toml"
    exp.write_text("runs = 2\niterations = 100000\nvariants = ['shaped']\n")
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "ltlrl.cli", "run", str(exp), "--out", str(out),
         "--executor", "local:2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        env=_env(), start_new_session=True)
    err = b""
    deadline = time.monotonic() + 120
    try:
        os.set_blocking(proc.stderr.fileno(), False)
        while b"compare" not in err:  # the runs' progress bar: training has started
            assert proc.poll() is None and time.monotonic() < deadline, (
                proc.returncode, err + (proc.stderr.read() or b""))
            time.sleep(0.05)
            err += proc.stderr.read() or b""
        time.sleep(0.5)
        sent = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        os.set_blocking(proc.stderr.fileno(), True)
        _, rest = proc.communicate(timeout=30)
        stopped = time.monotonic() - sent
    finally:
        if proc.poll() is None:  # pragma: no cover - only when the test fails
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    full = (err + rest).decode()
    assert proc.returncode == 130, full
    lines = [ln for ln in re.split(r"[\r\n]", full) if ln.strip() and "compare" not in ln]
    assert lines == ["ltlrl run: interrupted"], full
    assert stopped < 10, (stopped, full)  # at once, not after the remaining runs
    assert not (out / "results.json").exists()
    assert not [p.name for p in out.iterdir() if ".tmp" in p.name], list(out.iterdir())


def test_result_files_are_written_atomically(tmp_path):
    from ltlrl.experiments.files import atomic_path, write_text_atomic

    path = tmp_path / "results.json"
    write_text_atomic(path, '{"complete": true}\n')
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(path) as tmp:
            tmp.write_text('{"trunc')
            raise KeyboardInterrupt
    assert json.loads(path.read_text()) == {"complete": True}
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]


def test_plan_writes_its_files_through_temporary_files(tmp_path, monkeypatch):
    """An interrupt while plan.json is written leaves the previous plan.json intact."""
    import ltlrl.experiments.files as files
    from ltlrl.experiments.planning import plan

    out = tmp_path / "plan"
    first = plan(SMALL_MAP, "F r1", out=out)
    before = (out / "plan.json").read_text()
    real = files.atomic_path

    def interrupted(path):
        if Path(path).name == "plan.json":
            raise KeyboardInterrupt
        return real(path)

    monkeypatch.setattr(files, "atomic_path", interrupted)
    with pytest.raises(KeyboardInterrupt):
        plan(SMALL_MAP, "F r3", out=out)
    assert (out / "plan.json").read_text() == before
    assert json.loads(before)["spec"] == first.spec == "F r1"
    assert sorted(p.name for p in out.iterdir()) == ["plan.json", "plan.png"]


# --------------------------------------------------------------------------- item 5
def _bad_outs(tmp_path) -> dict[str, str]:
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    return {"is a file": str(a_file), "under a file": str(a_file / "sub"),
            "not writable": UNWRITABLE}


@pytest.fixture
def no_training(monkeypatch):
    """Any learning or clustering raises: a command must refuse a bad --out before it."""
    import ltlrl.irl
    import ltlrl.learners

    def trained(*a, **k):
        raise AssertionError("the command started working before checking --out")

    # ltlrl.learners.compare is the function; its module is only in sys.modules
    monkeypatch.setattr(sys.modules["ltlrl.learners.compare"], "compare", trained)
    monkeypatch.setattr(ltlrl.learners, "compare", trained)
    monkeypatch.setattr(ltlrl.irl, "nonparametric_bcirl", trained)


@pytest.mark.skipif(not os.path.isdir("/proc/1"), reason="needs Linux /proc")
@pytest.mark.parametrize("command", ["plan", "compare", "cluster", "run", "reproduce4",
                                     "reproduce3"])
def test_a_bad_out_is_refused_at_once_by_every_command(command, tmp_path, capsys,
                                                       demos_file, no_training):
    demos, mp = demos_file
    exp = tmp_path / "e.toml"
    exp.write_text("runs = 1\niterations = 1\nvariants = ['shaped']\n")
    argv = {"plan": ["plan", "--map", str(mp), "--spec", "F r1"],
            "compare": ["compare", "--runs", "1", "--iterations", "1", "--quiet"],
            "cluster": ["cluster", str(demos), "--map", str(mp), "--quiet"],
            "run": ["run", str(exp), "--quiet"],
            "reproduce4": ["reproduce", "chapter4", "--runs", "1", "--quiet"],
            "reproduce3": ["reproduce", "chapter3", "--runs", "1", "--quiet"]}[command]
    name = argv[0]
    for kind, out in _bad_outs(tmp_path).items():
        t0 = time.perf_counter()
        assert main(argv + ["--out", out]) == 2, kind
        line = _one_error_line(capsys.readouterr().err, name)
        assert "Expected" in line and out in line, (kind, line)
        assert {"is a file": "existing file", "under a file": "is a file, not a folder",
                "not writable": "writable"}[kind] in line
        assert time.perf_counter() - t0 < 5
    assert not (tmp_path / "a_file").is_dir()


def test_library_functions_check_out_before_any_work(tmp_path):
    from ltlrl.experiments.clustering import cluster_demonstrations
    from ltlrl.experiments.planning import plan
    from ltlrl.experiments.runner import run_experiment

    a_file = tmp_path / "f"
    a_file.write_text("")
    # a malformed task would raise LTLSyntaxError: the folder is checked before it is read
    with pytest.raises(FileExistsError, match="existing file"):
        plan(SMALL_MAP, "F (r1", out=a_file)
    with pytest.raises(NotADirectoryError, match="not a folder"):
        cluster_demonstrations(tmp_path / "missing.jsonl", "chapter4", out=a_file / "x")
    with pytest.raises(NotADirectoryError):
        run_experiment(EXAMPLES / "chapter4.toml", out=a_file / "x", dry_run=True)


# --------------------------------------------------------------------------- item 6
@pytest.mark.parametrize("name", ["../../x", "/tmp/elsewhere", "a/b", "..", ".hidden", ""])
def test_an_experiment_name_cannot_leave_the_results_folder(name):
    from ltlrl.experiments.config import ExperimentConfigError, parse_experiment

    with pytest.raises(ExperimentConfigError, match="name"):
        parse_experiment({"name": name, "variants": ["shaped"]})


def test_experiment_names_that_are_folder_names_are_kept(tmp_path):
    from ltlrl.experiments.config import load_experiment, parse_experiment
    from ltlrl.experiments.runner import default_output_folder

    assert parse_experiment({"name": "ch4-v2.1", "variants": ["shaped"]}).name == "ch4-v2.1"
    odd = tmp_path / "my experiment (2).toml"
    odd.write_text("variants = ['shaped']\n")
    config = load_experiment(odd)
    assert config.name == "my_experiment__2_"
    assert default_output_folder(config) == Path("results/runs/my_experiment__2_")


def test_a_path_traversal_name_writes_nothing_outside(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "work").mkdir()
    exp = tmp_path / "work" / "evil.toml"
    exp.write_text('name = "../../../escaped"\nvariants = ["shaped"]\n')
    assert main(["run", str(exp), "--dry-run"]) == 2
    assert "name: Expected a name of letters" in _one_error_line(capsys.readouterr().err,
                                                                 "run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"]


# --------------------------------------------------------------------------- item 7
def test_a_tls_address_without_tls_settings_is_a_named_error():
    pytest.importorskip("dask.distributed")
    from ltlrl.experiments.sweep import DaskConnectionError, resolve_executor

    with pytest.raises(DaskConnectionError, match="tls:// address needs Dask's TLS"):
        resolve_executor("tls://127.0.0.1:1")


@pytest.mark.parametrize("spec", ["local:16", "threads:16", "local", "threads"])
def test_a_pool_never_has_more_workers_than_jobs(spec):
    from ltlrl.experiments.sweep import resolve_executor

    ex = resolve_executor(spec, n_jobs=2)
    try:
        assert ex._max_workers <= 2
    finally:
        ex.shutdown()
    ex = resolve_executor("local:3")  # without a job count the number is as given
    try:
        assert ex._max_workers == 3
    finally:
        ex.shutdown()


# --------------------------------------------------------------------------- item 9
def test_gamma_one_is_refused_before_the_clustering(demos_file, capsys, no_training):
    demos, mp = demos_file
    t0 = time.perf_counter()
    assert main(["cluster", str(demos), "--map", str(mp), "--gamma", "1.0", "--quiet"]) == 2
    assert "gamma" in _one_error_line(capsys.readouterr().err, "cluster")
    assert time.perf_counter() - t0 < 5


def test_irl_refuses_gamma_one_without_terminal_states():
    from ltlrl import irl
    from ltlrl.envs import GridWorld
    from ltlrl.irl.maxent import IRLProblem

    mdp = GridWorld.from_ascii(SMALL_MAP, slip=0.1).to_mdp()
    phi = np.eye(4)[None].repeat(mdp.n_states, axis=0)
    demos = [irl.Trajectory([8, 9], [0])]
    with pytest.raises(ValueError, match="Expected gamma < 1 for a model without terminal"):
        irl.maxent_irl(mdp, phi, demos, gamma=1.0, progress=False)
    terminal = np.zeros(mdp.n_states, dtype=bool)
    terminal[[3, 11]] = True
    assert IRLProblem(mdp, phi, demos, gamma=1.0, terminal=terminal).gamma == 1.0


# --------------------------------------------------------------------------- item 10
def test_deeply_nested_toml_is_a_config_error(tmp_path, capsys):
    exp = tmp_path / "deep.toml"
    exp.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    assert main(["run", str(exp), "--dry-run"]) == 2
    assert "nested too deeply" in _one_error_line(capsys.readouterr().err, "run")


def test_deeply_nested_json_lines_name_the_file_and_line(tmp_path, capsys, demos_file):
    from ltlrl import irl

    _, mp = demos_file
    path = tmp_path / "deep.jsonl"
    path.write_text('{"states": [0], "actions": []}\n'
                    '{"states": ' + "[" * 100_000 + "]" * 100_000 + ', "actions": []}\n')
    with pytest.raises(ValueError, match=r"deep.jsonl:2: .*nested too deeply"):
        irl.load_demonstrations(path)
    assert main(["cluster", str(path), "--map", str(mp), "--quiet"]) == 2
    _one_error_line(capsys.readouterr().err, "cluster")


def test_json_lines_that_are_not_utf8_name_the_line(tmp_path):
    from ltlrl import irl

    path = tmp_path / "latin1.jsonl"
    path.write_bytes(b'{"states": [0], "actions": []}\n' * 3000
                     + b'{"states": [0], "actions": [], "who": "J\xf6rg"}\n')
    with pytest.raises(ValueError, match=r"latin1.jsonl:3001: expected UTF-8 text"):
        irl.load_demonstrations(path)


# --------------------------------------------------------------------------- item 11
def _grid_mdp():
    from ltlrl.envs import GridWorld

    return GridWorld.from_ascii(SMALL_MAP, slip=0.1).to_mdp()


def test_feature_files_that_are_not_one_real_array_are_named_errors(tmp_path):
    from ltlrl.experiments.clustering import grid_features

    mdp = _grid_mdp()
    S, A = mdp.n_states, mdp.n_actions
    good = np.random.default_rng(0).normal(size=(S, A, 2))
    np.save(tmp_path / "ok.npy", good)
    assert np.array_equal(grid_features(mdp, str(tmp_path / "ok.npy")), good)
    with open(tmp_path / "archive.npy", "wb") as fh:  # an .npz under a .npy name
        np.savez(fh, features=good)
    with pytest.raises(ValueError, match=r"\.npz archive of 1 array\(s\) \['features'\]"):
        grid_features(mdp, str(tmp_path / "archive.npy"))
    np.save(tmp_path / "strings.npy", np.full((S, A, 1), "1.5"))
    with pytest.raises(ValueError, match="Expected numeric features .* dtype <U3 .strings"):
        grid_features(mdp, str(tmp_path / "strings.npy"))
    np.save(tmp_path / "complex.npy", good + 1j)
    with pytest.raises(ValueError, match="Expected real-valued features .* complex"):
        grid_features(mdp, str(tmp_path / "complex.npy"))
    np.save(tmp_path / "objects.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(ValueError, match="without unpickling"):
        grid_features(mdp, str(tmp_path / "objects.npy"))
    (tmp_path / "text.npy").write_text("1 2 3\n")
    with pytest.raises(ValueError, match="text.npy"):
        grid_features(mdp, str(tmp_path / "text.npy"))


def test_cluster_cli_reports_a_bad_features_file_in_one_line(tmp_path, capsys, demos_file):
    demos, mp = demos_file
    with open(tmp_path / "f.npy", "wb") as fh:
        np.savez(fh, a=np.zeros(3))
    assert main(["cluster", str(demos), "--map", str(mp), "--features",
                 str(tmp_path / "f.npy"), "--quiet"]) == 2
    assert ".npz archive" in _one_error_line(capsys.readouterr().err, "cluster")


def test_irl_features_refuse_complex_and_string_arrays():
    from ltlrl import irl

    mdp = _grid_mdp()
    demos = [irl.Trajectory([8, 9], [0])]
    phi = np.eye(4)[None].repeat(mdp.n_states, axis=0)
    for bad, what in ((phi + 0.5j, "complex"), (phi.astype(str), "strings")):
        with pytest.raises(ValueError, match=what):
            irl.maxent_irl(mdp, bad, demos, gamma=0.9, max_iter=1, progress=False)


# --------------------------------------------------------------------------- item 13
def test_plan_with_an_empty_spec_is_an_error_not_the_chapter4_task(capsys):
    assert main(["plan", "--map", "chapter4", "--spec", ""]) == 2
    err = capsys.readouterr().err  # a syntax error: its line, then the caret under it
    assert err.startswith("ltlrl plan: error: Expected a formula, got an empty text")
    assert "Traceback" not in err
    assert main(["plan", "--map", "chapter4"]) == 0  # no --spec at all: the chapter-4 task
    assert "(F(r1 & F r3) | F(r2 & F r3)) & G !o" in capsys.readouterr().out


def test_labelled_mdp_refuses_a_string_of_atoms():
    import scipy.sparse as sp

    from ltlrl.product import LabelledMDP

    P = sp.csr_matrix(np.eye(2))
    with pytest.raises(ValueError, match="got the string 'ab'"):
        LabelledMDP(P, [set(), set()], 0, atoms="ab")
    assert LabelledMDP(P, [set(), set()], 0, atoms=["ab"]).atoms == {"ab"}


def _toy_env(P):
    space = types.SimpleNamespace
    return types.SimpleNamespace(P=P, observation_space=space(n=2), action_space=space(n=1),
                                 initial_state_distrib=[1.0, 0.0])


@pytest.mark.parametrize("outcomes, message", [
    (None, "Expected a list of .* got NoneType None"),
    ([(None, 1, 0.0, False)], "Expected a probability .* got None"),
    ([(1.0, None, 0.0, False)], "next state"),
    ([(1.0, 1, 0.0, None)], "Expected done .* got None"),
])
def test_from_gymnasium_names_a_none_outcome(outcomes, message):
    from ltlrl.product import LabelledMDP

    env = _toy_env({0: {0: outcomes}, 1: {0: [(1.0, 1, 0.0, False)]}})
    with pytest.raises(ValueError, match=message):
        LabelledMDP.from_gymnasium(env, lambda s: set())
    env = _toy_env({0: {0: [(1.0, 1, 0.0, False)]}, 1: {0: [(1.0, 1, 0.0, False)]}})
    assert LabelledMDP.from_gymnasium(env, lambda s: set()).to_dense()[0, 0, 1] == 1.0


# --------------------------------------------------------------------------- item 16
def _expert_problem(n_per_expert: int = 2, length: int = 10):
    from ltlrl import irl
    from ltlrl.envs import experts

    mdp, phi = experts.grid_mdp(), experts.action_features(225)
    data = experts.generate_demonstrations(seed=0, n_per_expert=n_per_expert, length=length)
    return mdp, phi, [irl.Trajectory(s, a) for s, a in data.pairs()], data


def test_nonparametric_clustering_shows_one_progress_step_per_sweep(capsys):
    from ltlrl import irl

    mdp, phi, demos, _ = _expert_problem()
    irl.nonparametric_bcirl(mdp, phi, demos, gamma=0.9, seed=0, max_iter=3, min_iter=3,
                            final_m_steps=0, progress=True)
    err = capsys.readouterr().err
    assert "non-parametric BCIRL" in err
    assert re.search(r"\b0/3 ", err) and "clusters=" in err  # a bar over the 3 sweeps
    irl.nonparametric_bcirl(mdp, phi, demos, gamma=0.9, seed=0, max_iter=3, min_iter=3,
                            final_m_steps=0, progress=False)
    assert capsys.readouterr().err == ""


def test_nonparametric_clustering_reports_whether_it_converged():
    from ltlrl import irl

    mdp, phi, demos, _ = _expert_problem()
    cut = irl.nonparametric_bcirl(mdp, phi, demos, gamma=0.9, seed=0, max_iter=3,
                                  progress=False)
    assert cut.converged is False and len(cut.history["n_clusters"]) >= 3
    done = irl.nonparametric_bcirl(mdp, phi, demos, gamma=0.9, seed=0, max_iter=100,
                                   min_iter=2, patience=2, progress=False)
    assert done.converged is True
    assert len(done.history["n_clusters"]) < 100  # stopped by the test, not the budget
    em = irl.bcirl(mdp, phi, demos, gamma=0.9, n_clusters=2, seed=0, progress=False)
    assert em.converged is True
    assert irl.bcirl(mdp, phi, demos, gamma=0.9, n_clusters=2, seed=0, max_iter=1,
                     progress=False).converged is False


def test_irl_warns_about_badly_scaled_features():
    from ltlrl import irl
    from ltlrl.irl._common import FeatureScaleWarning

    mdp, phi, demos, _ = _expert_problem(n_per_expert=1, length=5)
    with pytest.warns(FeatureScaleWarning, match=r"\|phi\| = 1e\+06 .*normalise.*1e\+06"):
        irl.maxent_irl(mdp, phi * 1e6, demos, gamma=0.9, max_iter=1, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", FeatureScaleWarning)
        irl.maxent_irl(mdp, phi * 100, demos, gamma=0.9, max_iter=1, progress=False)


# --------------------------------------------------------------------------- rough edges
def test_plan_picture_has_comparable_labelled_panels():
    from ltlrl.experiments import planning
    from ltlrl.envs import CHAPTER4_MAP, GridWorld
    from ltlrl.ltl import translate

    res = planning.plan(CHAPTER4_MAP, "F r1 & F r3 & G !o")
    automaton = translate("F r1 & F r3 & G !o", semantics="finite")
    fig = planning._plan_figure(GridWorld.from_ascii(CHAPTER4_MAP), automaton,
                                res.automaton_states, res.values, res.policy,
                                res.satisfaction, res.spec, res.semantics)
    panels = [ax for ax in fig.axes if ax.images]
    assert len(panels) == 3  # three undecided automaton states
    assert {im.get_clim() for ax in panels for im in ax.images} == {(0.0, 1.0)}
    for ax in panels:
        assert ax.get_xlabel() == "x" and ax.get_ylabel() == "y"
        assert min(t.get_fontsize() for t in ax.get_xticklabels()) >= 9
        assert min(t.get_fontsize() for t in ax.get_legend().get_texts()) >= 9


def _example(name: str):
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"ltlrl_fault_example_{name[:2]}",
                                                  EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_pmax_picture_tells_the_door_from_the_obstacles(tmp_path):
    from matplotlib.colors import to_rgb

    out = _example("02_gridworld_pmax").main(["--out", str(tmp_path)])
    handles = out["figure"].axes[0].get_legend().legend_handles
    colours = {h.get_label(): np.array(to_rgb(h.get_facecolor())) for h in handles}
    assert {"d", "k", "o", "start"} <= set(colours)
    names = sorted(colours)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert np.abs(colours[a] - colours[b]).sum() > 0.5, (a, b)
    assert out["figure"].axes[0].get_xlabel() == "x"


def test_the_tutorials_map_is_shipped_and_is_the_one_of_example_02():
    text = TUTORIAL.read_text()
    assert "my_map.txt" not in text
    for name in set(re.findall(r"examples/[\w./-]+\.(?:txt|toml|py)", text)):
        assert (ROOT / name).is_file(), name
    assert "examples/key_and_door.txt" in text
    ex = _example("02_gridworld_pmax")
    assert ex.MAP == (EXAMPLES / "key_and_door.txt").read_text()
    from ltlrl.envs import GridWorld
    from ltlrl.product import max_satisfaction

    grid = GridWorld.from_ascii((EXAMPLES / "key_and_door.txt").read_text(), slip=0.1)
    sat = max_satisfaction(grid.to_mdp(), "F(k & F d) & G !o", semantics="finite")
    assert f"Pmax = {sat.probability:.3f}" in text  # the number the tutorial states


def test_example_01_tests_traces_of_the_given_task(tmp_path, capsys):
    out = _example("01_ltl_task").main(["--spec", "F(a & F b) & G !c", "--out",
                                        str(tmp_path)])
    atoms = set().union(*(set().union(*t) for t in out["traces"].values()))
    assert atoms <= {"a", "b", "c"} and atoms
    assert out["verdicts"] == {"shortest satisfying": True,
                               "shortest violating for good": False}
    assert out["traces"]["shortest satisfying"] == [{"a", "b"}]
    assert "r1" not in capsys.readouterr().out.split("trace", 1)[1]


def test_automaton_picture_labels_do_not_overlap():
    from ltlrl.ltl import translate

    ex = _example("01_ltl_task")
    for spec in (ex.TASK, "F(a & F b) & G !c", "(F(r1 & F r3) | F(r2 & F r3)) & G !(o | w)"):
        fig = ex.automaton_figure(translate(spec, semantics="finite"), spec)
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        ax = fig.axes[0]
        boxes = [t.get_window_extent(renderer) for t in ax.texts if t.get_text().strip()]
        boxes += [t.get_window_extent(renderer) for t in [ax.title]]
        for i, a in enumerate(boxes):
            for b in boxes[i + 1:]:
                assert not a.overlaps(b), (spec, a, b)
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_example_05_prints_what_the_tutorial_says(capsys):
    out = _example("05_cluster_demonstrations").main(["--quiet"])
    line = next(ln for ln in capsys.readouterr().out.splitlines()
                if ln.startswith("nonparametric:"))
    assert line == "nonparametric: 4 clusters, adjusted Rand index 1.000"
    assert out["result"].converged
    assert line in " ".join(TUTORIAL.read_text().split())


def test_dry_run_writes_nothing_and_a_run_never_overwrites_its_own_input(tmp_path, capsys,
                                                                         monkeypatch):
    from ltlrl.experiments.config import load_experiment
    from ltlrl.experiments.runner import default_output_folder, write_resolved_config

    monkeypatch.chdir(tmp_path)
    assert main(["run", str(EXAMPLES / "chapter4.toml"), "--dry-run"]) == 0
    printed = capsys.readouterr().out
    assert "nothing written" in printed and "results/runs/chapter4" in printed
    assert list(tmp_path.iterdir()) == []
    # a results folder written with the default output folder, then run again from it
    config = load_experiment(EXAMPLES / "chapter4.toml")
    folder = default_output_folder(config)
    write_resolved_config(config, folder)
    toml = folder / "config.toml"
    before = toml.read_text()
    for extra in ([], ["--out", str(folder)]):
        assert main(["run", str(toml), "--dry-run", *extra]) == 2
        line = _one_error_line(capsys.readouterr().err, "run")
        assert "overwrite config.toml" in line and "--out" in line
    assert toml.read_text() == before
    # ltlrl run and ltlrl reproduce chapter4 no longer share a default folder
    assert folder == Path("results/runs/chapter4")
    assert main(["reproduce", "chapter4", "--runs", "0"]) == 2  # (default: results/chapter4)
    capsys.readouterr()


def test_translate_into_a_closed_pipe_exits_quietly():
    read, write = os.pipe()
    os.close(read)  # the reader is gone before anything is written (`| head -0`)
    try:
        proc = subprocess.run([sys.executable, "-m", "ltlrl.cli", "translate",
                               "F(a & F b)", "--format", "dot", "--backend", "builtin"],
                              stdout=write, stderr=subprocess.PIPE, env=_env(), timeout=60)
    finally:
        os.close(write)
    assert proc.returncode == 141
    assert proc.stderr.decode() == ""


def test_compare_quiet_prints_the_one_line_result(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--quiet", "--runs", "1", "--iterations", "2", "--executor",
                 "serial", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1
    assert re.fullmatch(rf"Pmax 0\.9650; mean final success probability: shaped [\d.]+, "
                        rf"unshaped [\d.]+; results in {re.escape(str(out))}", lines[0])
    assert (out / "results.json").is_file()


def test_chapter4_summary_plurals_and_median_decimals():
    from ltlrl.experiments.chapter4 import Chapter4Result

    variant = {"mean": 0.5, "min": 0.4, "mean_fraction_of_pmax": 0.52,
               "runs_reaching_90pct_pmax": 0, "final_success_probability": [0.5],
               "median_first_success": 23.5, "runs_with_a_success": 1}
    data = {"spec": "F r1", "runs": 1, "iterations": 2, "episodes_per_iteration": 10,
            "settings": {"penalty": {"reward": {}, "pmax": 0.96, "variants": {"shaped": variant}}}}
    text = Chapter4Result(out=Path("."), data=data, files=(), runs={}).summary()
    assert "1 run x 2 iterations x 10 episodes" in text
    assert "first success median 23.5 (1 run)" in text


def test_unreadable_maps_and_experiment_files_are_named(tmp_path, capsys):
    binary = tmp_path / "map.bin"
    binary.write_bytes(b"\xff\xfeS..\n")
    folder = tmp_path / "folder"
    folder.mkdir()
    assert main(["plan", "--map", str(binary)]) == 2
    assert "map.bin: Expected an ASCII map (UTF-8 text)" in _one_error_line(
        capsys.readouterr().err, "plan")
    assert main(["plan", "--map", str(folder)]) == 2
    assert "(a folder)" in _one_error_line(capsys.readouterr().err, "plan")
    assert main(["run", str(folder)]) == 2
    assert "Expected an experiment TOML file" in _one_error_line(capsys.readouterr().err, "run")
    exp = tmp_path / "e.toml"
    exp.write_text('variants = ["shaped"]\n[world]\nmap = "map.bin"\n')
    assert main(["run", str(exp), "--dry-run"]) == 2
    assert "[world] map: Expected an ASCII map (UTF-8 text)" in _one_error_line(
        capsys.readouterr().err, "run")
