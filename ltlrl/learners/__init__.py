"""ltlrl.learners: tabular planning and learning on MDP-like objects (thesis Ch. 2, Sec. 3.4, Ch. 4).

Every algorithm takes an object with ``n_states``, ``n_actions``, ``transitions`` (CSR
``(S*A, S)``, row ``s*A + a``) and ``initial`` -- a ``LabelledMDP``, a ``ProductMDP`` or any
namespace -- and rewards as arrays ``(S, A)`` or ``(S,)`` (or a :class:`TaskReward` on a
product). Terminal states are a boolean mask ``(S,)``: no reward and no value after entering
them.

- exact DP (Sec. 2.2): :func:`value_iteration`, :func:`policy_iteration`,
  :func:`policy_evaluation`, :func:`soft_value_iteration` (Eq. 3.1-3.3),
  :func:`reachability_probability`, :func:`max_reachability_probability`;
- sampling (Sec. 2.3): :func:`monte_carlo_evaluation`, :func:`td0`, :func:`q_learning`,
  :func:`reinforce`, :class:`ActorCritic` (Sec. 4.4), all on batched numpy rollouts
  (:class:`TransitionSampler`, :func:`rollout`);
- experiments: :class:`TaskReward`, :class:`Variant`, :func:`compare`;
- gymnasium: :func:`tabular_model`, :func:`gym_q_learning`.
"""

from ltlrl.learners.actor_critic import ActorCritic, softmax
from ltlrl.learners.compare import (LEARNERS, ComparisonError, ComparisonResult, RunFailure, Variant,
                                    VariantResult, compare)
from ltlrl.learners.dp import (ConvergenceError, MaxReachability, PolicyValue, SoftValueResult,
                               ValueResult,
                               max_reachability_probability, policy_evaluation, policy_iteration,
                               q_from_v, reachability_probability, soft_value_iteration,
                               value_iteration)
from ltlrl.learners.evaluation import monte_carlo_evaluation, td0
from ltlrl.learners.gym_adapter import TabularModel, gym_q_learning, tabular_model
from ltlrl.learners.history import TrainingHistory
from ltlrl.learners.policy_gradient import BASELINES, reinforce
from ltlrl.learners.q_learning import QLearning, greedy_policy, q_learning
from ltlrl.learners.reward import TaskReward, TaskRewardArrays
from ltlrl.learners.sampling import Rollouts, TransitionSampler, rollout
from ltlrl.product.contract import MDPLike, ProductLike

__all__ = [
    "ActorCritic", "BASELINES", "ComparisonResult", "LEARNERS", "Variant", "VariantResult",
    "compare", "ConvergenceError", "MaxReachability", "MDPLike", "PolicyValue", "ProductLike",
    "QLearning", "Rollouts", "ComparisonError", "RunFailure",
    "SoftValueResult", "TabularModel", "TaskReward", "TaskRewardArrays", "TrainingHistory", "TransitionSampler",
    "ValueResult", "greedy_policy", "gym_q_learning", "max_reachability_probability", "monte_carlo_evaluation",
    "policy_evaluation", "policy_iteration", "q_from_v", "q_learning",
    "reachability_probability", "reinforce", "rollout", "soft_value_iteration", "softmax",
    "tabular_model", "td0", "value_iteration",
]
from ltlrl.learners.env_learning import (  # noqa: E402
    ENV_ALGORITHMS, EnvLearningResult, EnvPolicy, RBFFeatures, compare_env, evaluate_env,
    learn_env)

__all__ += ["ENV_ALGORITHMS", "EnvLearningResult", "EnvPolicy", "RBFFeatures", "compare_env",
            "evaluate_env", "learn_env"]

from ltlrl.learners.tiles import TileCoding  # noqa: E402

__all__ += ["TileCoding"]
