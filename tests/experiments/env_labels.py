"""Labeller and distance of FrozenLake 8x8 for the ``compare --env`` tests
(``--labeller tests.experiments.env_labels:frozenlake_label``)."""

from __future__ import annotations

from gymnasium.envs.toy_text.frozen_lake import MAPS

_DESC = "".join(MAPS["8x8"])


def frozenlake_label(obs):
    c = _DESC[int(obs)]
    return {"goal"} if c == "G" else {"hole"} if c == "H" else set()


def frozenlake_distance(obs, atom):
    r, c = divmod(int(obs), 8)
    return float(abs(7 - r) + abs(7 - c)) if atom == "goal" else 0.0


def misspelt_label(obs):
    return {"gaol"} if _DESC[int(obs)] == "G" else set()


def nan_distance(obs, atom):
    return float("nan")
