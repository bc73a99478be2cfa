"""The learner registry: one entry makes a learner usable by compare() and experiment files."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from ltlrl.learners import TaskReward, TrainingHistory, Variant, compare, rollout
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


# ----------------------------------------------- a learner added from outside the package
class UniformRandom:
    """A learner defined outside ltlrl: the uniform random policy (training only samples
    ``rollouts`` episodes of at most ``horizon`` steps per iteration and records them)."""

    def __init__(self, model, reward, *, rollouts: int = 10, horizon: int = 100, seed=None):
        self.model, self.rollouts, self.horizon = model, rollouts, horizon
        self.task = reward.arrays(model)
        self.rng = np.random.default_rng(seed)
        self.policy = np.full((model.n_states, model.n_actions), 1.0 / model.n_actions)
        self.records: list[dict[str, float]] = []
        self.steps = 0

    def train(self, iterations: int, *, progress: bool = True) -> TrainingHistory:
        for _ in range(iterations):
            ro = rollout(self.model, self.policy, n=self.rollouts, horizon=self.horizon,
                         terminal=self.task.terminal, seed=self.rng)
            rewards = np.where(ro.active, self.task.enter[ro.states[:, 1:]] + self.task.step, 0.0)
            last = ro.states[np.arange(self.rollouts), ro.lengths]
            self.records.append({
                "mean_return": rewards.sum(axis=1).mean(), "discounted_return": np.nan,
                "success_rate": np.mean(self.task.success[last] & ro.terminated),
                "violation_rate": np.mean(self.task.failure[last]),
                "mean_length": ro.lengths.mean()})
            self.steps += int(ro.lengths.sum())
        return self.history()

    def history(self) -> TrainingHistory:
        return TrainingHistory.from_records(self.records, episodes_per_iteration=self.rollouts,
                                            policy=self.policy.copy(), value=None,
                                            steps=self.steps)


def _build_uniform(model, reward, critic, potential, rng, hyper):
    return UniformRandom(model, reward, seed=rng, **hyper)


@pytest.fixture
def uniform_learner():
    spec = register_learner(LearnerSpec(
        name="uniform_random", hyperparameters=frozenset({"rollouts", "horizon"}),
        build=_build_uniform, takes_critic=False, signature=UniformRandom.__init__,
        description="the uniform random policy (a baseline)"))
    yield spec
    del LEARNER_REGISTRY[spec.name]


#: One row: an obstacle (atom o) left of the start, the goal (atom a) right of it; no slip.
#: The uniform policy moves right (to a) or left (to o) with probability 1/4 each and stays
#: (up/down bump into the border) with 1/2, so it succeeds with probability 1/2, and within
#: T steps with sum_{k<T} (1/2)^k / 4 = (1 - 2^-T) / 2: 7/16 for T = 3. Its greedy version
#: takes action 0 (right) everywhere: success 1; Pmax = 1.
TOY_MAP = "#Sa"
TOY_TASK = "F a & G !o"


def test_a_learner_registered_from_outside_runs_through_compare(uniform_learner):
    from ltlrl.envs import GridWorld
    from ltlrl.ltl import translate
    from ltlrl.product import compose

    product = compose(GridWorld.from_ascii(TOY_MAP, slip=0.0).to_mdp(),
                      translate(TOY_TASK, semantics="finite"))
    v = Variant("random", learner="uniform_random",
                hyperparameters={"rollouts": 400, "horizon": 3})
    with ThreadPoolExecutor(2) as ex:
        r = compare(product, [v], runs=2, iterations=4, seed=1, executor=ex, progress=False,
                    eval_every=2)
    res = r.variants["random"]
    assert r.pmax == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(res.final_success_probability, [0.5, 0.5], atol=1e-12)
    np.testing.assert_allclose(res.final_greedy_success_probability, [1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(res.final_bounded_success_probability, [7 / 16] * 2, atol=1e-12)
    np.testing.assert_array_equal(res.curve_iterations, [0, 2, 4])  # incremental learner
    np.testing.assert_allclose(res.success_probability_curve, np.full((2, 3), 7 / 16),
                               atol=1e-12)
    # the sampled episodes agree with the exact value: 1,600 episodes per run, sd 0.0124
    assert abs(res.success_rate.mean(axis=1) - 7 / 16).max() < 0.05
    assert abs(res.violation_rate.mean(axis=1) - 7 / 16).max() < 0.05  # o is as near as a
    np.testing.assert_allclose(res.mean_return, 10.0 * res.success_rate)  # accept = 10
    assert res.final_value is None and res.description["learner"] == "uniform_random"
    assert not np.array_equal(res.success_rate[0], res.success_rate[1])  # independent runs
    with pytest.raises(ValueError, match="no critic_init for the uniform_random variant"):
        Variant("x", learner="uniform_random", critic_init="thesis")


def test_a_learner_registered_from_outside_runs_from_an_experiment_file(uniform_learner,
                                                                       tmp_path):
    import json

    from ltlrl.experiments.config import ExperimentConfigError, load_experiment
    from ltlrl.experiments.runner import run_experiment

    path = tmp_path / "toy.toml"
    path.write_text(f'runs = 2\niterations = 3\nseed = 5\n[world]\nascii = "{TOY_MAP}"\n'
                    f'slip = 0.0\n[task]\nspec = "{TOY_TASK}"\n'
                    '[variants.random]\nlearner = "uniform_random"\nhorizon = 3\n')
    config = load_experiment(path)
    # every default made explicit, from the registered signature
    assert config.variants["random"] == {"learner": "uniform_random", "critic_init": "zero",
                                         "potential": "zero", "horizon": 3, "rollouts": 10}
    out = run_experiment(config, out=tmp_path / "out", executor="threads", progress=False)
    results = json.loads((out.out / "results.json").read_text())
    assert results["pmax"] == pytest.approx(1.0, abs=1e-12)
    assert results["variants"]["random"]["final_success_probability"] == pytest.approx(
        [0.5, 0.5], abs=1e-12)
    details = json.loads((out.out / "details.json").read_text())
    assert details["variants"]["random"]["final_bounded_success_probability"] == pytest.approx(
        [7 / 16] * 2, abs=1e-12)
    bad = tmp_path / "bad.toml"
    bad.write_text(path.read_text().replace('horizon = 3', 'critic_init = "thesis"'))
    with pytest.raises(ExperimentConfigError,
                       match=r'critic_init: Expected "zero" for learner "uniform_random"'):
        load_experiment(bad)
