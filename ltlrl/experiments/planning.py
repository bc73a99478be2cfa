"""Exact planning on a grid-world map: ``ltlrl plan``.

Reads an ASCII map (:meth:`ltlrl.envs.GridWorld.from_ascii`), computes the maximal probability
of satisfying an LTL task with :func:`ltlrl.product.max_satisfaction` and an optimal
finite-memory policy, and writes

- ``plan.png``: one panel per automaton state ``q`` reached in the product that does not
  already decide the task (accepting / rejecting sink states are listed, not drawn): the map
  with the maximal satisfaction probability of each product state ``(s, q)`` as a heat map and the
  optimal action as arrows (``(s, q)`` means the agent is in ``s`` and the automaton has read
  ``L(s)``, see :func:`ltlrl.product.compose`);
- ``plan.json``: the task, the semantics, ``Pmax``, the product size and, per automaton state,
  the value and policy grids (rows top to bottom as in the map; ``null`` where ``(s, q)`` is
  not reachable, policy ``-1`` where no action matters: accepting states (sinks) and
  rejecting sinks).

Map commands default to finite semantics (the task read over the episode); the library
function :func:`ltlrl.product.max_satisfaction` defaults to infinite words.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ltlrl.envs import CHAPTER4_MAP, CHAPTER4_TASK, GridWorld, plot_gridworld
from ltlrl.product import max_satisfaction

__all__ = ["PlanResult", "plan", "load_map", "SEMANTICS_TEXT", "BUILTIN_MAPS"]

#: How each semantics is described in outputs.
SEMANTICS_TEXT = {
    "finite": "finite semantics (LTLf: the task read over the episode)",
    "infinite": "infinite semantics (LTL over infinite words, as Storm/PRISM check)",
}

#: Map names accepted instead of a file.
BUILTIN_MAPS = {"chapter4": CHAPTER4_MAP}


@dataclass(frozen=True, eq=False)
class PlanResult:
    """Result of :func:`plan`.

    Attributes:
        probability: ``Pmax`` from the start cell.
        semantics: ``"finite"`` or ``"infinite"``.
        spec: the task.
        grid: the :class:`~ltlrl.envs.GridWorld`.
        satisfaction: the :class:`~ltlrl.product.Satisfaction` (values/policy per product
            state, the product).
        automaton_states: automaton states reached in the product (sorted).
        values: float ``(Q, S)``: value of ``(s, q)``; NaN where not reachable.
        policy: int ``(Q, S)``: optimal action of ``(s, q)``; -1 where not reachable or
            where no action matters (accepting states/sinks, rejecting sinks).
        files: paths written (empty when no output directory was given).
    """

    probability: float
    semantics: str
    spec: str
    grid: GridWorld
    satisfaction: Any
    automaton_states: tuple[int, ...]
    values: np.ndarray
    policy: np.ndarray
    files: tuple[Path, ...] = field(default=())

    def summary(self) -> str:
        """One line: ``Pmax = ... (semantics ...)``."""
        return (f"Pmax = {self.probability:.6f} for {self.spec!r} under "
                f"{SEMANTICS_TEXT[self.semantics]}")


def load_map(map_source: str | Path) -> str:
    """The text of a map: a built-in name (``chapter4``) or a file path."""
    name = str(map_source)
    path = Path(map_source)
    if path.is_file():
        try:
            return path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{path}: Expected an ASCII map (UTF-8 text), got {exc.reason} "
                             f"at byte {exc.start}") from None
    if name in BUILTIN_MAPS:
        return BUILTIN_MAPS[name]
    what = "a folder" if path.is_dir() else "no such file"
    raise FileNotFoundError(f"Expected a map file or one of {sorted(BUILTIN_MAPS)}, got {name!r} "
                            f"({what})")


def _grid_rows(arr: np.ndarray, grid: GridWorld) -> list:
    """``(S,)`` array -> list of rows, top row first (as in the map); NaN -> None."""
    img = arr.reshape(grid.height, grid.width)[::-1]
    if img.dtype.kind == "f":
        return [[None if not math.isfinite(v) else round(float(v), 12) for v in row]
                for row in img]
    return [[int(v) for v in row] for row in img]


def plan(map_text: str | GridWorld, spec: str = CHAPTER4_TASK, *, semantics: str = "finite",
         slip: float = 0.1, legend: dict | None = None, out: str | Path | None = None,
         backend: str = "auto") -> PlanResult:
    """Maximal satisfaction probability and optimal policy of ``spec`` on a map.

    Args:
        map_text: an ASCII map or a :class:`~ltlrl.envs.GridWorld`.
        spec: LTL task (Spot syntax); its atoms must label some cell of the map.
        semantics: ``"finite"`` (default here) or ``"infinite"``.
        slip, legend: passed to :meth:`GridWorld.from_ascii`.
        out: directory for ``plan.png`` and ``plan.json`` (created; checked before any
            work); nothing is written if ``None``. Both files are written atomically.
    Raises ValueError on a bad map, a malformed (or empty) task, or a task atom the map never
    labels; FileExistsError / NotADirectoryError / PermissionError on an ``out`` that cannot
    be a folder (:func:`ltlrl.experiments.files.check_output_folder`).
    """
    if semantics not in SEMANTICS_TEXT:
        raise ValueError(f"Expected semantics='finite' or 'infinite', got {semantics!r}")
    if out is not None:
        from ltlrl.experiments.files import check_output_folder

        out = check_output_folder(out)  # before any work
    grid = map_text if isinstance(map_text, GridWorld) else GridWorld.from_ascii(
        map_text, legend=legend, slip=slip)
    from ltlrl.ltl import translate

    automaton = translate(spec, semantics=semantics, backend=backend)
    unknown = sorted(set(automaton.atoms) - set(grid.atoms))
    if unknown:
        raise ValueError(f"Unknown atom {unknown[0]!r} in the task {spec!r}: the map labels only "
                         f"{sorted(grid.atoms)}")
    mdp = grid.to_mdp()
    sat = max_satisfaction(mdp, automaton, semantics=semantics)
    prod = sat.product
    Q, S = int(automaton.n_states), mdp.n_states
    values = np.full((Q, S), np.nan)
    policy = np.full((Q, S), -1, dtype=np.int64)
    values[prod.automaton_state, prod.mdp_state] = sat.values
    # no action matters in rejecting sinks and in accepting (sink) states: the task is decided
    no_action = np.asarray(prod.rejecting, dtype=bool) | np.asarray(prod.accepting, dtype=bool)
    pol = np.where(no_action, -1, np.asarray(sat.policy, dtype=np.int64))
    policy[prod.automaton_state, prod.mdp_state] = pol
    qs = tuple(int(q) for q in np.unique(prod.automaton_state))
    values.flags.writeable = False
    policy.flags.writeable = False
    files: list[Path] = []
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        files.append(_draw(grid, automaton, qs, values, policy, sat, spec, semantics,
                           out / "plan.png"))
        files.append(_write_json(grid, automaton, qs, values, policy, sat, spec, semantics,
                                 out / "plan.json"))
    return PlanResult(probability=float(sat.probability), semantics=semantics, spec=spec,
                      grid=grid, satisfaction=sat, automaton_states=qs, values=values,
                      policy=policy, files=tuple(files))


def _state_title(automaton: Any, q: int, accepting: bool, rejecting: bool) -> str:
    node = automaton.graph.nodes[q]
    kind = []
    if q == automaton.initial:
        kind.append("initial")
    if accepting:
        kind.append("accepting")
    if rejecting:
        kind.append("rejecting sink")
    residual = node.get("residual")
    text = f"q = {q}" + (f" ({', '.join(kind)})" if kind else "")
    if residual is not None:
        r = str(residual)
        text += "\nstill to do: " + (r if len(r) <= 60 else r[:57] + "...")
    return text


def _draw(grid, automaton, qs, values, policy, sat, spec, semantics, path: Path) -> Path:
    """Write ``plan.png`` (atomically) from :func:`_plan_figure`."""
    from ltlrl.experiments.files import atomic_path

    fig = _plan_figure(grid, automaton, qs, values, policy, sat, spec, semantics)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, bbox_inches="tight")
    return path


def _plan_figure(grid, automaton, qs, values, policy, sat, spec, semantics):
    """The figure of ``plan.png``: one panel per undecided automaton state (module
    docstring), every panel on the same colour scale [0, 1]."""
    from matplotlib.figure import Figure

    prod = sat.product
    accepting = np.asarray(prod.accepting, dtype=bool)
    rejecting = np.asarray(prod.rejecting, dtype=bool)
    drawn, decided = [], []
    for q in qs:
        mask = prod.automaton_state == q
        if accepting[mask].all():
            decided.append(f"q = {q} accepting (Pmax 1)")
        elif rejecting[mask].all():
            decided.append(f"q = {q} rejecting sink (Pmax 0)")
        else:
            drawn.append(q)
    if not drawn:  # every reachable automaton state decides the task: draw the initial one
        drawn = [int(prod.automaton_state[prod.initial])]
    n = len(drawn)
    cols = min(n, 2)
    rows = int(math.ceil(n / cols))
    w = max(4.0, 0.45 * grid.width + 2.5)
    h = max(3.0, 0.45 * grid.height + 1.3)
    fig = Figure(figsize=(w * cols, h * rows + 0.8))
    for k, q in enumerate(drawn):
        ax = fig.add_subplot(rows, cols, k + 1)
        mask = prod.automaton_state == q
        plot_gridworld(grid, values=values[q], policy=policy[q], ax=ax,
                       title=_state_title(automaton, q, bool(accepting[mask].any()),
                                          bool(rejecting[mask].any())),
                       value_label="Pmax (scale 0-1 in every panel)")
    note = ("\nnot drawn: " + "; ".join(decided)) if decided else ""
    for ax in fig.axes:
        _readable_panel(ax)
    fig.subplots_adjust(top=0.97)
    fig.suptitle(f"{spec}\nPmax = {sat.probability:.6f} from the start, "
                 f"{SEMANTICS_TEXT[semantics]}{note}", fontsize=11, y=1.0, va="bottom")
    return fig


#: Font sizes of the plan picture's tick labels and legend (plot_gridworld draws 7 pt).
PLAN_FONT_SIZE = 9


def _readable_panel(ax: Any) -> None:
    """One panel of ``plan.png``: the Pmax heat map on the fixed scale [0, 1] (so that the
    panels of different automaton states compare), both axes labelled, readable ticks and
    legend."""
    for image in ax.images:  # the value heat map (its colour bar follows the mappable)
        image.set_clim(0.0, 1.0)
    if ax.get_label() == "<colorbar>":
        ax.tick_params(labelsize=PLAN_FONT_SIZE)
        ax.yaxis.label.set_fontsize(PLAN_FONT_SIZE)
        return
    ax.set_xlabel("x", fontsize=PLAN_FONT_SIZE)
    ax.set_ylabel("y", fontsize=PLAN_FONT_SIZE)
    ax.tick_params(which="both", labelsize=PLAN_FONT_SIZE)
    legend = ax.get_legend()
    if legend is not None:
        for text in legend.get_texts():
            text.set_fontsize(PLAN_FONT_SIZE)
        legend.set_bbox_to_anchor((0.5, -0.12))
    ax.title.set_fontsize(PLAN_FONT_SIZE + 1)


def _write_json(grid, automaton, qs, values, policy, sat, spec, semantics, path: Path) -> Path:
    prod = sat.product
    states = []
    for q in qs:
        mask = prod.automaton_state == q
        node = automaton.graph.nodes[q]
        states.append({
            "q": q,
            "initial": q == int(automaton.initial),
            "accepting": bool(np.asarray(prod.accepting)[mask].any()),
            "rejecting": bool(np.asarray(prod.rejecting)[mask].any()),
            "residual": None if node.get("residual") is None else str(node["residual"]),
            "values": _grid_rows(values[q], grid),
            "policy": _grid_rows(policy[q], grid),
        })
    doc = {
        "spec": spec,
        "semantics": semantics,
        "semantics_text": SEMANTICS_TEXT[semantics],
        "probability": float(sat.probability),
        "map": grid.to_ascii(),
        "slip": grid.slip,
        "start": list(grid.position(grid.start)),
        "actions": ["right", "up", "left", "down"],
        "mdp_states": grid.n_states,
        "automaton_states": int(automaton.n_states),
        "product_states": int(prod.n_states),
        "grids": "rows top to bottom as in the map; values null where (s, q) is not "
                 "reachable; policy -1 where not reachable or no action matters",
        "per_automaton_state": states,
    }
    from ltlrl.experiments.files import write_text_atomic

    return write_text_atomic(path, json.dumps(doc, indent=1))
