"""`ltlrl translate` through ltlrl.cli.main (argument parsing only) and translate_command."""

from __future__ import annotations

import pytest

from ltlrl.cli import main
from ltlrl.experiments.commands import THESIS_TASK, translate_command
from ltlrl.ltl import Automaton, parse


def test_default_is_the_thesis_task(capsys):
    assert main(["translate", "--backend", "builtin"]) == 0
    out = capsys.readouterr().out
    assert "semantics:  infinite" in out and parse(THESIS_TASK) == parse(
        out.split("formula:", 1)[1].splitlines()[0].strip())
    assert "states:     4" in out and "rejecting sink" in out


@pytest.mark.parametrize("fmt", ["text", "hoa", "dot"])
@pytest.mark.parametrize("semantics", ["infinite", "finite"])
def test_formats_and_semantics(capsys, fmt, semantics):
    assert main(["translate", "F(a & X b) & G !c", "--semantics", semantics,
                 "--backend", "builtin", "--format", fmt]) == 0
    out = capsys.readouterr().out
    if fmt == "hoa":
        aut = Automaton.from_hoa(out)
        assert aut.acceptance == ("finite" if semantics == "finite" else "buchi")
    elif fmt == "dot":
        assert out.startswith("digraph")
    else:
        assert f"semantics:  {semantics}" in out


def test_bad_formula_prints_caret_and_exits_2(capsys):
    assert main(["translate", "F (a & b"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err.splitlines()
    assert err[0].startswith("ltlrl translate: error: Expected ')'")
    assert err[-2] == "  F (a & b" and err[-1] == "  " + " " * 8 + "^"
    assert "Traceback" not in captured.err


def test_unsupported_formula_exits_2(capsys):
    spec = "G(a -> b U (c U (b U (c U (b U (c U (b U (c U (b U (c U (b U G c)))))))))))"
    assert main(["translate", spec, "--backend", "builtin"]) == 2
    assert "backend='spot'" in capsys.readouterr().err


@pytest.mark.requires_spot
def test_translate_command_spot_backend():
    text = translate_command("F G a", semantics="infinite", backend="spot", fmt="text")
    assert "acceptance: parity" in text and "backend:    spot" in text
    with pytest.raises(ValueError, match="Expected format"):
        translate_command(None, semantics="infinite", backend="auto", fmt="json")
