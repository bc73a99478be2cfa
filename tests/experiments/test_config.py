"""Tests of experiment files (ltlrl.experiments.config)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlrl.envs import CHAPTER4_MAP, CHAPTER4_TASK
from ltlrl.experiments.config import (ExperimentConfigError, dump_toml, load_experiment,
                                      parse_experiment)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

MINIMAL = """
runs = 3
iterations = 5
seed = 11
[world]
map = "maps/small.txt"
slip = 0.2
[world.legend]
k = ["key"]
X = "wall"
[task]
spec = "F key & F r1 & G !o"
[variants.a]
critic_init = "thesis"
"""

SMALL_MAP = """\
S..#
.X.k
1...
"""


def _write(tmp_path: Path, text: str, map_text: str | None = SMALL_MAP) -> Path:
    if map_text is not None:
        (tmp_path / "maps").mkdir(exist_ok=True)
        (tmp_path / "maps" / "small.txt").write_text(map_text)
    path = tmp_path / "exp.toml"
    path.write_text(text)
    return path


def test_the_chapter4_example_loads_with_its_values():
    config = load_experiment(EXAMPLES / "chapter4.toml")
    assert config.name == "chapter4"
    assert (config.runs, config.iterations, config.seed) == (20, 200, 2026)
    assert config.spec == CHAPTER4_TASK and config.semantics == "finite"
    assert config.world.ascii == CHAPTER4_MAP and config.world.source == "builtin:chapter4"
    grid = config.world.build()
    assert (grid.width, grid.height, grid.slip) == (15, 10, 0.1)
    assert set(config.variants) == {"shaped", "unshaped"}
    shaped, unshaped = config.variants["shaped"], config.variants["unshaped"]
    assert (shaped["learner"], shaped["critic_init"], shaped["gamma"]) == (
        "actor_critic", "thesis", 0.95)
    assert unshaped["critic_init"] == "zero" and unshaped["potential"] == "zero"
    # Every learner default is spelled out (read from the learner's signature).
    from ltlrl.learners import ActorCritic
    import inspect
    params = inspect.signature(ActorCritic.__init__).parameters
    for key in ("alpha", "beta", "rollouts", "horizon"):
        assert shaped[key] == params[key].default
    assert config.reward == {"accept": 10.0, "violation": "terminate", "penalty": 0.0,
                             "step": 0.0}


def test_map_path_is_relative_to_the_toml_file_and_defaults_apply(tmp_path, monkeypatch):
    path = _write(tmp_path, MINIMAL)
    monkeypatch.chdir(tmp_path.parent)  # the map must not be looked up in the cwd
    config = load_experiment(path)
    assert config.world.source == str((tmp_path / "maps" / "small.txt").resolve())
    grid = config.world.build()
    assert (grid.width, grid.height, grid.slip) == (4, 3, 0.2)
    assert grid.cells("key") == [(3, 1)] and bool(grid.walls[grid.state(1, 1)])
    assert config.name == "exp" and config.semantics == "finite"
    assert config.reward["violation"] == "terminate" and config.reward["accept"] == 10.0


def test_builtin_world_gives_the_default_task_and_presets_apply():
    config = parse_experiment({"variants": ["shaped", "unshaped", "q-learning"]})
    assert config.spec == CHAPTER4_TASK and config.world.ascii == CHAPTER4_MAP
    assert [v["critic_init"] for v in config.variants.values()] == ["thesis", "zero", "zero"]
    assert config.variants["q-learning"]["learner"] == "q_learning"
    assert "epsilon" in config.variants["q-learning"]
    assert "epsilon" not in config.variants["shaped"]


def test_learner_defaults_are_merged_into_variants_and_variants_win():
    config = parse_experiment({"learner": {"gamma": 0.9, "alpha": 0.5, "epsilon": 0.2},
                               "variants": {"a": {"alpha": 2.0}, "b": {"critic_init": "product"},
                                            "q": {"learner": "q_learning"}}})
    a, b, q = (config.variants[k] for k in "abq")
    assert (a["gamma"], a["alpha"], a["critic_init"]) == (0.9, 2.0, "zero")
    assert (b["gamma"], b["alpha"], b["critic_init"]) == (0.9, 0.5, "product")
    # [learner] keys a learner does not take are left out for it (epsilon: Q-learning only)
    assert "epsilon" not in a and q["epsilon"] == 0.2 and "beta" not in q


def test_resolved_configuration_round_trips_through_toml_and_json(tmp_path):
    import json

    config = load_experiment(_write(tmp_path, MINIMAL))
    text = config.to_toml()
    again = parse_experiment(tomllib.loads(text))
    assert again == config  # the map is inlined: no file needed any more
    assert again.world.ascii == SMALL_MAP
    data = json.loads(json.dumps(config.to_dict()))
    data.pop("source")
    assert parse_experiment(data) == config


@pytest.mark.parametrize("text, message", [
    ("runs = 0\nvariants = ['shaped']", r"exp.toml: runs: Expected an integer >= 1, got an integer 0"),
    ("runs = 2.5\nvariants = ['shaped']", r"runs: Expected an integer >= 1, got a float 2.5"),
    ("iteratons = 3\nvariants = ['shaped']", r"Unknown key\(s\) 'iteratons'.*did you mean 'iterations'"),
    ("variants = ['shaped']\n[task]\nsemantics = 'finte'",
     r'\[task\] semantics: Expected "finite" or "infinite", got a string \'finte\''),
    ("variants = ['shaped']\n[task]\nspec = 'F (r1 &'", r"\[task\] spec: Expected a formula after '&', got the end of the formula at position 7 of the formula 'F \(r1 &'$"),
    ("variants = ['shaped']\n[world]\nbuiltin = 'chapter5'", r"\[world\] builtin: Expected \"chapter4\""),
    ("variants = ['shaped']\n[world]\nbuiltin = 'chapter4'\nascii = 'S.'",
     r"\[world\]: Expected exactly one of builtin, map or ascii, got builtin, ascii"),
    ("variants = ['shaped']\n[world]\nmap = 'nowhere.txt'",
     r"\[world\] map: Expected an ASCII map file, got 'nowhere.txt' \(resolved to .*nowhere.txt"),
    ("variants = ['shaped']\n[world]\nascii = '''\nS.?\n'''",
     r"\[world\] ascii: Unknown map character '\?' at line 1, column 3"),
    ("variants = ['shaped']\n[world]\nslip = 1.5", r"\[world\] slip: Expected a probability in \[0, 1\], got 1.5"),
    ("variants = ['shaped']\n[reward]\nviolation = 'soft'", r'\[reward\] violation: Expected "terminate" or "penalty"'),
    ("variants = ['shaped']\n[reward]\naccept = 'ten'", r"\[reward\] accept: Expected a finite number, got a string 'ten'"),
    ("variants = ['shaped']\n[reward]\naccept = nan", r"\[reward\] accept: Expected a finite number"),
    ("runs = 2", r"variants: Expected at least one learner variant"),
    ("variants = []", r"variants: Expected a non-empty list"),
    ("[variants.'my variant']\ngamma = 0.9", r"\[variants.my variant\]: Expected a variant name"),
    ("[variants.a]\nschedule = {x = 1}", r"\[variants.a\] schedule: Expected a string, number, boolean or flat array, got a table"),
    ("variants = ['shapd']", r"variants: Expected a \[variants.shapd\] table or one of the preset names"),
    ("[variants.a]\nlearner = 'sarsa'", r"\[variants.a\] learner: Expected \"actor_critic\" or \"q_learning\""),
    ("[variants.a]\ncritic_init = 'manhattan'", r"\[variants.a\] critic_init: Expected \"zero\" or \"thesis\" or \"product\""),
    ("[variants.a]\nlearner = 'q_learning'\nbeta = 0.1", r"\[variants.a\] beta: Expected a hyperparameter of q_learning"),
    ("[variants.a]\nlearner = 'reinforce'\ncritic_init = 'thesis'", r"\[variants.a\] critic_init: Expected \"zero\" for learner \"reinforce\""),
    ("variants = ['shaped']\n[learner]\ngamme = 0.9", r"\[learner\] gamme: Expected a hyperparameter of some learner .*did you mean 'gamma'"),
    ("variants = ['shaped']\nworld = 3", r"world: Expected a table \[world\], got an integer 3"),
    ("variants = ['shaped']\nruns = = 3", r"exp.toml: invalid TOML: .*line 2, column 8"),
])
def test_bad_files_give_errors_naming_the_file_and_key(tmp_path, text, message):
    path = _write(tmp_path, text, map_text=None)
    with pytest.raises(ExperimentConfigError, match=message):
        load_experiment(path)


def test_bad_map_file_error_names_the_map_and_the_position(tmp_path):
    path = _write(tmp_path, MINIMAL, map_text="S..\n.Q.\n")
    with pytest.raises(ExperimentConfigError, match=r"map file .*small.txt: Unknown map character 'Q' at line 2, column 2"):
        load_experiment(path)


def test_missing_file_and_unknown_atom_warning(tmp_path):
    with pytest.raises(FileNotFoundError, match="Expected an experiment TOML file"):
        load_experiment(tmp_path / "missing.toml")
    path = _write(tmp_path, "variants = ['shaped']\n[task]\nspec = 'F r9 & G !o'", map_text=None)
    with pytest.warns(UserWarning, match=r"atom\(s\) r9 label no cell"):
        load_experiment(path)


_scalars = (st.integers(-10**6, 10**6) | st.booleans() | st.text(max_size=20)
            | st.floats(allow_nan=False))
_values = _scalars | st.lists(st.integers(-5, 5) | st.text(max_size=5), max_size=4)
_keys = st.text(min_size=1, max_size=8)


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(_keys, _values | st.dictionaries(_keys, _values | st.dictionaries(
    _keys, _values, max_size=3), max_size=3), max_size=5))
def test_dump_toml_round_trips(data):
    assert tomllib.loads(dump_toml(data)) == data


def test_dump_toml_writes_maps_as_readable_blocks():
    text = dump_toml({"world": {"ascii": "S.\n.1\n", "slip": math.inf}})
    assert "ascii = '''\nS.\n.1\n'''" in text
    assert tomllib.loads(text) == {"world": {"ascii": "S.\n.1\n", "slip": math.inf}}
