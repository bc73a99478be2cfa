"""``ltlrl reproduce chapter3``: the experiments of thesis Sec. 3.7.

1. Grid world (15 x 15, four state-independent experts, :mod:`ltlrl.envs.experts`):
   Fig. 3.1 (responsibilities ``P(c_j | tau^i)`` against the demonstration index), and
   ``runs`` runs each of parametric BCIRL (``K = 4``, Algorithm 3) and non-parametric BCIRL
   (``alpha = 3``, Algorithm 4, as printed and with split-merge moves), every run on freshly
   generated data (the same data for the three), reporting how often each
   recovers the four behaviours (thesis: parametric about 25%, non-parametric always) and the
   learned policies with their spread over runs (thesis: ``[0.5, 0, 0, 0.5]`` with variance
   ``[0.05, 0, 0, 0.05]``).
2. Grid-world driving task (:mod:`ltlrl.envs.driving`, Fig. 3.2): 25 aggressive and 25
   evasive demonstrations, non-parametric BCIRL (Algorithm 4 as printed, and with the
   split-merge moves of :mod:`ltlrl.irl.proposals`, ``proposal="split-merge"``, which the
   headline numbers use) against one MaxEnt IRL over all of them,
   clusters found and their sizes, the demonstration likelihood of both, and the learned
   behaviours rolled out on new traffic.
3. Highway simulator (:mod:`ltlrl.envs.highway`, in place of Gazebo, Figs. 3.3-3.5): 25
   potential-field demonstrations of each style, discretised into 4.6 m x 4 m cells, then
   clustered (thesis: five clusters of 21, 19, 5, 4 and 1 demonstrations; likelihood 0.28
   for BCIRL against 0.09 for MaxEnt IRL).
4. Driving styles (``styles``): non-parametric BCIRL with both proposals on 10 fresh data sets
   of each driving task and feature set, how often the two styles are recovered, and for
   every miss whether the clustering's own score or the likelihood of new demonstrations
   prefers the partition found to the styles' (a search failure or the score's).

A run "recovers the four behaviours" when it ends with exactly four occupied clusters, the
adjusted Rand index of its assignment against the true experts is at least 0.9, and the
four clusters' average policies are closest to four *different* experts.

"Demonstration likelihood" is the per-step geometric mean of the demonstrated actions'
probabilities, ``exp(sum_i log p(tau^i) / sum_i T_i)``, with ``p(tau^i) = sum_j Psi_j
prod_t pi_j(a_t | s_t)`` for BCIRL (the mixture) and ``prod_t pi(a_t | s_t)`` for MaxEnt IRL
(the transition probabilities are the same for every model and left out). The thesis does
not define its figures of 0.28 and 0.09 precisely, so only the comparison carries over.

Everything is written to ``out``: ``chapter3.json`` and PNG figures.

The parts live in :mod:`~ltlrl.experiments.chapter3.gridworld`,
:mod:`~ltlrl.experiments.chapter3.driving` (driving and highway),
:mod:`~ltlrl.experiments.chapter3.styles` and :mod:`~ltlrl.experiments.chapter3.reproduce`
(the entry point and ``chapter3.json``); :mod:`~ltlrl.experiments.chapter3.common` holds what
they share and :mod:`ltlrl.experiments.plots` the shared figures.
"""

from ltlrl.experiments.chapter3.common import GAMMA, demonstration_likelihood
from ltlrl.experiments.chapter3.driving import (FEATURE_SETS, RESTARTS, SPLIT_MERGE,
                                                driving_study, highway_study)
from ltlrl.experiments.chapter3.gridworld import (GRID_ALGORITHMS, GRID_SPLIT_MERGE,
                                                  gridworld_job, gridworld_maxent_baseline,
                                                  gridworld_study)
from ltlrl.experiments.chapter3.reproduce import PARTS, reproduce_chapter3, summary_lines
from ltlrl.experiments.chapter3.styles import styles_job, styles_study
# the shared plot helper's former (private) path
from ltlrl.experiments.plots import plot_responsibilities as _plot_responsibilities  # noqa: F401

__all__ = ["PARTS", "GRID_ALGORITHMS", "GRID_SPLIT_MERGE", "FEATURE_SETS", "SPLIT_MERGE",
           "RESTARTS", "GAMMA", "styles_job", "styles_study", "gridworld_job",
           "gridworld_study", "gridworld_maxent_baseline", "driving_study", "highway_study",
           "demonstration_likelihood", "reproduce_chapter3", "summary_lines"]
