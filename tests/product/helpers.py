"""Shared test models: random labelled MDPs (for the Storm, Spot and hand-built references)."""

from __future__ import annotations

import numpy as np

from ltlrl.product import LabelledMDP


def random_mdp(rng: np.random.Generator, n_states: int, n_actions: int,
               atoms: str = "ab", p_label: float = 0.35) -> LabelledMDP:
    """A random MDP: every (s, a) has 1-3 successors with Dirichlet probabilities, every atom
    holds in a state with probability ``p_label``, a random initial state."""
    P = np.zeros((n_states, n_actions, n_states))
    for s in range(n_states):
        for a in range(n_actions):
            k = int(rng.integers(1, min(3, n_states) + 1))
            succ = rng.choice(n_states, k, replace=False)
            P[s, a, succ] = rng.dirichlet(np.ones(k))
    labels = [{x for x in atoms if rng.random() < p_label} for _ in range(n_states)]
    return LabelledMDP.from_dense(P, labels, int(rng.integers(n_states)), atoms=set(atoms))
