"""The learner registry: one entry makes a learner usable by compare() and experiment files."""

from __future__ import annotations

import numpy as np
import pytest

from ltlrl.learners import TaskReward, Variant, compare
from ltlrl.learners.actor_critic import ActorCritic
from ltlrl.learners.registry import (LEARNER_REGISTRY, LearnerSpec, learner_spec,
                                     register_learner)
from tests.learners.conftest import Chapter4DFA


class _Greedy(ActorCritic):
    """A test learner: the actor-critic that ends every train() call greedy."""

    @property
    def policy(self):
        pi = np.zeros_like(self.theta)
        pi[np.arange(pi.shape[0]), self.theta.argmax(axis=1)] = 1.0
        return pi


@pytest.fixture
def greedy_learner():
    spec = register_learner(LearnerSpec(
        name="test_greedy", hyperparameters=frozenset({"gamma", "alpha", "horizon"}),
        build=lambda model, reward, critic, potential, rng, hyper: _Greedy(
            model, reward, critic_init=critic, seed=rng, **hyper),
        signature=ActorCritic.__init__))
    yield spec
    del LEARNER_REGISTRY[spec.name]


def test_one_registry_entry_is_enough_for_compare(greedy_learner):
    from ltlrl.envs import chapter4_world
    from ltlrl.product import compose

    p = compose(chapter4_world().to_mdp(), Chapter4DFA(), violation="sink")
    v = Variant("g", learner="test_greedy", hyperparameters={"horizon": 30})
    r = compare(p, [v], runs=1, iterations=2, seed=0, executor=None, progress=False,
                reward=TaskReward())
    res = r.variants["g"]
    assert res.success_probability_curve.shape == (1, 2)  # incremental: a point at 0 and 2
    assert res.description["learner"] == "test_greedy"
    assert greedy_learner.defaults()["alpha"] == 3.0  # from the signature
    with pytest.raises(ValueError, match="among"):
        Variant("g", learner="test_greedy", hyperparameters={"epsilon": 0.1})


def test_registry_errors():
    with pytest.raises(ValueError, match="registered"):
        register_learner(LEARNER_REGISTRY["actor_critic"])
    with pytest.raises(ValueError, match="Expected learner in"):
        learner_spec("sarsa")
    assert not learner_spec("reinforce").takes_critic
    assert learner_spec("actor_critic").defaults()["beta"] == 0.05
