"""The generated suite: instances are reproducible from their seed, carry the exact Pmax of
their task, and the task families read as documented."""

from __future__ import annotations

import numpy as np
import pytest

from ltlrl.experiments.suite import (HELD_OUT_SEEDS, TASK_FAMILIES, TUNE_SEEDS, make_instance,
                                     task_spec)
from ltlrl.ltl import parse, translate
from ltlrl.product import max_satisfaction


def test_task_families_read_as_documented():
    assert task_spec("sequence", 3) == "F(a & F(b & F c)) & G !o"
    assert task_spec("conjunction", 2) == "F a & F b & G !o"
    assert task_spec("disjunction", 2) == "(F(a & F c) | F(b & F c)) & G !o"
    assert task_spec("until", 3) == "(!b U a) & F b & F c & G !o"
    assert task_spec("avoid", 2) == "F(a & F b) & G !o & G !h"
    for fam in TASK_FAMILIES:
        for k in (2, 3, 4):
            parse(task_spec(fam, k))  # every task parses
    with pytest.raises(ValueError, match="task family"):
        task_spec("loop", 2)
    with pytest.raises(ValueError, match="2 to 4"):
        task_spec("sequence", 5)


@pytest.mark.parametrize("seed", [3, 9, 1001])
def test_instance_is_reproducible_and_its_pmax_exact(seed):
    a = make_instance(seed, max_size=20)
    b = make_instance(seed, max_size=20)
    assert a.name == b.name and a.spec == b.spec
    assert a.grid.to_ascii() == b.grid.to_ascii() and a.pmax == b.pmax
    assert a.pmax >= 0.2 and max(a.width, a.height) <= 20
    sat = max_satisfaction(a.grid.to_mdp(), translate(a.spec, semantics="finite"),
                           semantics="finite")
    assert sat.probability == pytest.approx(a.pmax, abs=1e-12)
    assert 0 < a.distance < np.inf


def test_tuning_and_held_out_seeds_are_disjoint():
    assert not set(TUNE_SEEDS) & set(HELD_OUT_SEEDS)
    assert len(TUNE_SEEDS) >= 40 and len(HELD_OUT_SEEDS) >= 40
