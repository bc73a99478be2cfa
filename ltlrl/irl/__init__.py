"""ltlrl.irl: inverse reinforcement learning under task constraints (thesis Ch. 3, App. A).

- :class:`Trajectory`, :func:`load_demonstrations`, :func:`save_demonstrations`, :func:`lift`
- :func:`visitation_from_demonstrations` (Algorithm 1), :func:`visitation_from_policy`
  (Algorithm 2), :func:`feature_expectation`, :func:`trajectory_log_likelihood`
- :func:`maxent_irl` (Eqs. 3.4-3.11) -> :class:`IRLResult`
- :func:`bcirl` (Algorithm 3, EM) and :func:`nonparametric_bcirl` (Algorithm 4, CRP)
  -> :class:`ClusteringResult`; :func:`adjusted_rand_index`
- metrics (:mod:`ltlrl.irl.metrics`): :func:`normalized_mutual_information`,
  :func:`expected_value_difference` (EVD, Choi and Kim 2012), :func:`optimal_policies`,
  :func:`mixture_log_likelihood`
- :func:`apprenticeship` (Abbeel and Ng, Sec. 2.4) -> :class:`ApprenticeshipResult`

Features are ``(S, A, d)`` or ``(S, d)`` arrays (broadcast over actions), or scipy.sparse
``(S*A, d)`` / ``(S, d)`` matrices for large one-hot features.
"""

from ltlrl.irl.apprenticeship import ApprenticeshipResult, apprenticeship
from ltlrl.irl.clustering import (ClusteringResult, adjusted_rand_index, bcirl,
                                  nonparametric_bcirl)
from ltlrl.irl.maxent import IRLResult, maxent_irl
from ltlrl.irl.metrics import (expected_value_difference, mixture_log_likelihood,
                               normalized_mutual_information, optimal_policies)
from ltlrl.irl.trajectories import Trajectory, lift, load_demonstrations, save_demonstrations
from ltlrl.product.contract import MDPLike
from ltlrl.irl.visitation import (feature_expectation, trajectory_log_likelihood,
                                  visitation_from_demonstrations, visitation_from_policy)

__all__ = ["Trajectory", "load_demonstrations", "save_demonstrations", "lift",
           "visitation_from_demonstrations", "visitation_from_policy", "feature_expectation",
           "trajectory_log_likelihood", "IRLResult", "maxent_irl", "ClusteringResult", "bcirl",
           "nonparametric_bcirl", "adjusted_rand_index", "ApprenticeshipResult",
           "apprenticeship", "normalized_mutual_information", "expected_value_difference",
           "optimal_policies", "mixture_log_likelihood", "MDPLike"]
