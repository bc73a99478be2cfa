"""ltlrl.product: labelled MDPs, product MDPs, exact maximal satisfaction, product envs, and the
MDP contract (:mod:`ltlrl.product.contract`) the downstream algorithms accept."""

from ltlrl.product.mdp import LabelledMDP
from ltlrl.product.compose import ProductMDP, compose
from ltlrl.product.contract import MDPLike, Model, ProductLike, check_mdp
from ltlrl.product.satisfaction import (Satisfaction, evaluate_policy, evaluate_time_policy,
                                       max_satisfaction)
from ltlrl.product.env import ProductEnv

__all__ = ["LabelledMDP", "ProductMDP", "compose", "Satisfaction", "max_satisfaction",
           "evaluate_policy", "evaluate_time_policy", "ProductEnv", "MDPLike", "ProductLike",
           "Model", "check_mdp"]
