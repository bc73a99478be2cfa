"""Input checks shared by the tabular learners: re-exports of :mod:`ltlrl.product.contract`.

The MDP contract (the :class:`~ltlrl.product.contract.MDPLike` protocol, the checked
:class:`~ltlrl.product.contract.Model` and the validators) lives in the lowest stage that owns
MDPs, :mod:`ltlrl.product.contract`, so that ``ltlrl.shaping``, ``ltlrl.learners`` and
``ltlrl.irl`` share one set of checks. This module keeps the names importable from here.
"""

from __future__ import annotations

from ltlrl.product.contract import (ROW_SUM_TOLERANCE, MDPLike, Model, ProductLike, SeedLike,
                                    _check_policy_enabled, _int_attr, as_float_array,
                                    as_generator, check_count, check_gamma, check_mdp,
                                    check_positive, first_invalid_row, initial_distribution,
                                    mask_reward, masked_probabilities, policy_matrix,
                                    policy_operator, reward_array, state_array, terminal_mask)

__all__ = ["ROW_SUM_TOLERANCE", "MDPLike", "Model", "ProductLike", "SeedLike", "as_float_array",
           "as_generator", "check_count", "check_gamma", "check_mdp", "check_positive",
           "first_invalid_row", "initial_distribution", "mask_reward", "masked_probabilities",
           "policy_matrix", "policy_operator", "reward_array", "state_array", "terminal_mask",
           "_check_policy_enabled", "_int_attr"]
