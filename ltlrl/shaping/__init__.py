"""ltlrl.shaping: reach-avoid decomposition, critic initialisation and potential shaping.

The chapter-4 shaping of the thesis, made automatic:

- :func:`decompose` reads reach-avoid subtasks (:class:`ReachAvoid`) off a task automaton
  (section 4.3; the thesis decomposed by hand);
- :func:`critic_init` turns them into the heuristic critic of Eq. 4.33 (or a product-graph
  variant);
- :func:`potential_shaping` / :class:`PotentialShapingWrapper` apply a potential as reward
  shaping (Eq. 4.1).
"""

from ltlrl.shaping.critic import (cell_distances, critic_init, goal_cells, product_distances,
                                  transition_graph)
from ltlrl.shaping.decompose import (ReachAvoid, decompose, distance_to_acceptance,
                                     minimal_dnf, recurrent_targets)
from ltlrl.shaping.potential import PotentialShapingWrapper, potential_shaping, shaped_reward

__all__ = [
    "ReachAvoid", "decompose", "distance_to_acceptance", "recurrent_targets", "minimal_dnf",
    "critic_init", "goal_cells", "cell_distances", "transition_graph", "product_distances",
    "potential_shaping", "shaped_reward", "PotentialShapingWrapper",
]
from ltlrl.shaping.distance import DistancePotential, DistanceShapingWrapper  # noqa: E402

__all__ += ["DistancePotential", "DistanceShapingWrapper"]
