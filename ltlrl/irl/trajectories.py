"""Demonstrations: trajectories, JSON Lines files, and lifting onto a product MDP.

A demonstration is a :class:`Trajectory` ``tau = (s_0, a_0, s_1, a_1, ..., a_{T-1}, s_T)``
(thesis Sec. 3.4, "Notations"): ``T + 1`` states and ``T`` actions, the last state being the
one the last action led to. A data set ``D`` is a list of trajectories.

Files use JSON Lines, one ``{"states": [...], "actions": [...]}`` object per line (never
pickle). :func:`lift` runs the task automaton along MDP trajectories to give trajectories of
the product MDP (IRL under task constraints).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ltlrl.product.compose import ProductMDP

__all__ = ["Trajectory", "load_demonstrations", "save_demonstrations", "lift",
           "check_enabled_actions"]


def _int_vector(values: Any, what: str) -> np.ndarray:
    if isinstance(values, (str, bytes)):
        raise ValueError(f"Expected a sequence of integer {what}, got the string {values!r}")
    try:
        arr = np.asarray(values)
    except (TypeError, ValueError):
        raise ValueError(f"Expected a sequence of integer {what}, got {type(values).__name__}") from None
    if arr.ndim != 1:
        raise ValueError(f"Expected a 1-d sequence of integer {what}, got shape {arr.shape}")
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64)
    if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.integer)
                                 or np.issubdtype(arr.dtype, np.floating)):
        raise ValueError(f"Expected integer {what}, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.floating):
        bad = np.flatnonzero(~np.isfinite(arr) | (arr != np.round(arr)))
        if bad.size:
            raise ValueError(f"Expected integer {what}, got {arr[bad[0]]!r} at step {int(bad[0])}")
    out = arr.astype(np.int64)
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One demonstration ``(s_0, a_0, ..., a_{T-1}, s_T)`` (thesis Sec. 3.4).

    Attributes:
        states: read-only int array ``(T + 1,)``; ``states[t + 1]`` is where ``actions[t]``
            led from ``states[t]``.
        actions: read-only int array ``(T,)``.

    Raises ValueError unless ``len(states) == len(actions) + 1`` (naming both lengths) and
    both hold integers. Whether the indices fit an MDP is checked by the algorithms, which
    name the demonstration and the step.
    """

    states: np.ndarray
    actions: np.ndarray

    def __post_init__(self) -> None:
        states = _int_vector(self.states, "states")
        actions = _int_vector(self.actions, "actions")
        if len(states) != len(actions) + 1:
            raise ValueError(f"Expected len(states) == len(actions) + 1, got {len(states)} states "
                             f"and {len(actions)} actions")
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "actions", actions)

    def __len__(self) -> int:
        """The number of steps ``T`` (actions)."""
        return int(self.actions.size)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Trajectory):
            return NotImplemented
        return (np.array_equal(self.states, other.states)
                and np.array_equal(self.actions, other.actions))

    def __hash__(self) -> int:
        return hash((self.states.tobytes(), self.actions.tobytes()))

    def __repr__(self) -> str:
        return f"Trajectory(states={self.states.tolist()}, actions={self.actions.tolist()})"

    def to_dict(self) -> dict[str, list[int]]:
        """``{"states": [...], "actions": [...]}`` (the JSON Lines record)."""
        return {"states": self.states.tolist(), "actions": self.actions.tolist()}


def as_trajectories(demos: Any) -> list[Trajectory]:
    """A list of :class:`Trajectory` from trajectories or ``(states, actions)`` pairs/dicts.

    Raises ValueError for an empty list or an item that is not a trajectory (naming its index).
    """
    if isinstance(demos, Trajectory):
        demos = [demos]
    if isinstance(demos, (str, bytes)) or not isinstance(demos, Iterable):
        raise ValueError(f"Expected a list of Trajectory demonstrations, got {type(demos).__name__}")
    out: list[Trajectory] = []
    for i, d in enumerate(demos):
        if isinstance(d, Trajectory):
            out.append(d)
            continue
        try:
            if isinstance(d, dict):
                out.append(Trajectory(d["states"], d["actions"]))
            else:
                states, actions = d
                out.append(Trajectory(states, actions))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"demonstration {i}: expected a Trajectory (states, actions), "
                             f"got {type(d).__name__}: {exc}") from None
    if not out:
        raise ValueError("Expected at least one demonstration, got an empty list")
    return out


def save_demonstrations(path: str | os.PathLike, demos: Sequence[Trajectory]) -> None:
    """Write demonstrations as JSON Lines, one ``{"states": [...], "actions": [...]}`` a line."""
    trajs = as_trajectories(demos)
    p = Path(path)
    with p.open("w", encoding="utf-8") as fh:
        for t in trajs:
            fh.write(json.dumps(t.to_dict(), separators=(",", ":")) + "\n")


def load_demonstrations(path: str | os.PathLike) -> list[Trajectory]:
    """Read demonstrations written by :func:`save_demonstrations` (JSON Lines, no pickle).

    Blank lines are skipped. Raises ValueError naming the file and line of malformed JSON
    (nested too deeply to read included), text that is not UTF-8, a missing key or
    inconsistent lengths; FileNotFoundError if the file does not exist (IsADirectoryError
    for a folder).
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"Expected a demonstrations file (JSON Lines), got {str(p)!r} "
                                f"(no such file)")
    if p.is_dir():
        raise IsADirectoryError(f"Expected a demonstrations file (JSON Lines), got {str(p)!r}, "
                                f"which is a folder")
    out: list[Trajectory] = []
    with p.open("rb") as fh:
        for lineno, raw in enumerate(fh, start=1):
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                raise ValueError(f"{p}:{lineno}: expected UTF-8 text, got {exc.reason} at "
                                 f"column {exc.start + 1}") from None
            if not line.strip():
                continue
            rec = _json_record(line, p, lineno)
            if not isinstance(rec, dict) or "states" not in rec or "actions" not in rec:
                raise ValueError(f"{p}:{lineno}: expected an object with keys 'states' and "
                                 f"'actions', got {line.strip()[:80]!r}")
            try:
                out.append(Trajectory(rec["states"], rec["actions"]))
            except ValueError as exc:
                raise ValueError(f"{p}:{lineno}: {exc}") from None
    if not out:
        raise ValueError(f"{p}: expected at least one demonstration, got an empty file")
    return out


def _json_record(line: str, p: Path, lineno: int) -> Any:
    """One JSON Lines record, or a ValueError naming the file and line."""
    try:
        return json.loads(line)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{p}:{lineno}: expected a JSON object, got invalid JSON "
                         f"({exc.msg} at column {exc.colno})") from None
    except RecursionError:
        raise ValueError(f"{p}:{lineno}: expected a JSON object, got JSON nested too deeply "
                         f"to read (brackets inside brackets thousands of levels deep)") from None


def check_in_range(i: int, trajectory: Trajectory, n_states: int, n_actions: int, *,
                   state_kind: str = "a state") -> None:
    """``ValueError`` naming demonstration ``i`` and the step of its first state outside
    ``[0, n_states)`` or action outside ``[0, n_actions)``."""
    st, ac = trajectory.states, trajectory.actions
    bad = np.flatnonzero((st < 0) | (st >= n_states))
    if bad.size:
        raise ValueError(f"demonstration {i}, step {int(bad[0])}: expected {state_kind} in "
                         f"[0, {n_states}), got {int(st[bad[0]])}")
    bad = np.flatnonzero((ac < 0) | (ac >= n_actions))
    if bad.size:
        raise ValueError(f"demonstration {i}, step {int(bad[0])}: expected an action in "
                         f"[0, {n_actions}), got {int(ac[bad[0]])}")


def check_enabled_actions(i: int, trajectory: Trajectory, enabled: np.ndarray | None, *,
                          state_kind: str = "state") -> None:
    """``ValueError`` naming demonstration ``i``, the step, the state and the action of its
    first action that is disabled in that state (``enabled``: bool ``(S, A)`` mask of the
    MDP, ``None``: every action enabled). States and actions must be in range
    (:func:`check_in_range`)."""
    if enabled is None or not len(trajectory.actions):
        return
    st, ac = trajectory.states[:-1], trajectory.actions
    bad = np.flatnonzero(~np.asarray(enabled, dtype=bool)[st, ac])
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"demonstration {i}, step {k}: expected an enabled action, got action "
                         f"{int(ac[k])} in {state_kind} {int(st[k])}, where it is disabled "
                         "(the MDP's enabled-action mask)")


def lift(demos: Sequence[Trajectory], product: ProductMDP) -> list[Trajectory]:
    """Run the task automaton along MDP trajectories: trajectories of the product MDP.

    Follows the composition convention of :func:`ltlrl.product.compose`: the first product
    state is ``(s_0, q_0')`` with ``q_0' = step(q_0, L(s_0))``, and each step
    ``(s, q) --a--> (s', q')`` is the unique successor of product row ``(s, q)*A + a`` whose
    MDP state is ``s'`` (so ``q' = step(q, L(s'))``, or whatever ``violation="stay"`` keeps).
    Actions are unchanged.

    Args:
        demos: trajectories over the MDP states of ``product.mdp``.
        product: a ``ProductMDP`` (``mdp``, ``automaton``, ``index``, ``transitions``,
            ``mdp_state``, ``n_actions``).

    Raises ValueError naming the demonstration and step of a state or action out of range or
    of a move the MDP gives probability zero.
    """
    trajs = as_trajectories(demos)
    for attr in ("mdp", "automaton", "index", "transitions", "mdp_state", "n_actions"):
        if not hasattr(product, attr):
            raise ValueError(f"Expected a ProductMDP (with attribute {attr!r}), "
                             f"got {type(product).__name__}")
    mdp = product.mdp
    aut = product.automaton
    S, A = int(mdp.n_states), int(product.n_actions)
    P = product.transitions.tocsr()
    mdp_state = np.asarray(product.mdp_state)
    labels = mdp.labels
    out: list[Trajectory] = []
    for i, tr in enumerate(trajs):
        st, ac = tr.states, tr.actions
        check_in_range(i, tr, S, A, state_kind="an MDP state")
        check_enabled_actions(i, tr, getattr(mdp, "enabled", None), state_kind="MDP state")
        q0 = aut.step(aut.initial, labels[int(st[0])])
        p = int(product.index(int(st[0]), int(q0)))
        if p < 0:
            raise ValueError(f"demonstration {i}, step 0: expected a start state in the product, "
                             f"got MDP state {int(st[0])} with automaton state {int(q0)}, which "
                             f"is not reachable from the product's initial state (the product "
                             f"holds only the part reachable from mdp.initial)")
        ps = np.empty(st.size, dtype=np.int64)
        ps[0] = p
        for t in range(ac.size):
            row = p * A + int(ac[t])
            lo, hi = P.indptr[row], P.indptr[row + 1]
            succ = P.indices[lo:hi]
            match = succ[mdp_state[succ] == st[t + 1]]
            if match.size != 1:
                raise ValueError(f"demonstration {i}, step {t}: expected a possible move, got "
                                 f"state {int(st[t])} --action {int(ac[t])}--> state "
                                 f"{int(st[t + 1])}, which has probability 0")
            p = int(match[0])
            ps[t + 1] = p
        out.append(Trajectory(ps, ac))
    return out
