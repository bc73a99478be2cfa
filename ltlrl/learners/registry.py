"""One registry of the sample-based learners that :func:`ltlrl.learners.compare`, experiment
files and the CLI can run, with one interface.

A :class:`LearnerSpec` says what a learner is called, which hyperparameters it takes, whether it
takes a critic initialisation, and how to build it. Building gives an *agent*: an object with
``train(iterations, progress=False) -> TrainingHistory``, ``history()`` and ``policy``
(``(S, A)`` probabilities or one-hot rows), which training may call repeatedly (it continues).

Adding a learner is one :func:`register_learner` call next to its module (see the three
registrations at the end of this file)::

    register_learner(LearnerSpec(
        name="my_learner", hyperparameters=frozenset({"gamma", "alpha", "rollouts", "horizon"}),
        build=lambda model, reward, critic, potential, rng, hyper: MyLearner(
            model, reward, critic_init=critic, seed=rng, **hyper)))

after which ``Variant("x", learner="my_learner")``, ``ltlrl run`` files with
``learner = "my_learner"`` and their validation know it. Register at the import of a module
(not inside a function) so that process-pool and Dask workers, which import the modules
again, see the same registry.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ltlrl.learners.actor_critic import ActorCritic
from ltlrl.learners.history import TrainingHistory
from ltlrl.learners.policy_gradient import reinforce
from ltlrl.learners.q_learning import QLearning
from ltlrl.learners.reward import TaskReward
from ltlrl.product.contract import ProductLike

__all__ = ["Agent", "LearnerSpec", "LEARNER_REGISTRY", "DEFAULT_GAMMA", "DEFAULT_HORIZON",
           "register_learner", "learner_spec", "learner_names"]

#: The discount of a variant that sets none (and of REINFORCE, whose function requires one).
DEFAULT_GAMMA = 0.95

#: The episode length :func:`~ltlrl.learners.compare` scores a variant's policy with when it
#: sets no ``horizon`` (the built-in learners' own default).
DEFAULT_HORIZON = 100


class Agent(Protocol):
    """What a registered learner builds."""

    def train(self, iterations: int, *, progress: bool = True) -> TrainingHistory: ...

    def history(self) -> TrainingHistory: ...

    @property
    def policy(self) -> np.ndarray: ...


#: ``build(model, reward, critic, potential, rng, hyperparameters) -> Agent``: ``model`` is the
#: product (:func:`~ltlrl.learners.compare` passes its arrays with the masks ``accepting``,
#: ``rejecting``, ``violating``), ``reward`` a :class:`~ltlrl.learners.TaskReward`, ``critic``
#: and ``potential`` are ``(S,)`` arrays or ``None``, ``rng`` a numpy Generator.
Builder = Callable[[ProductLike, TaskReward, "np.ndarray | None", "np.ndarray | None",
                    np.random.Generator, Mapping[str, Any]], Agent]


@dataclass(frozen=True)
class LearnerSpec:
    """A registered learner.

    Attributes:
        name: what ``Variant(learner=...)`` and experiment files call it.
        hyperparameters: the keyword arguments a variant may set.
        build: see :data:`Builder`.
        takes_critic: whether a critic initialisation is meaningful (REINFORCE has no critic).
        incremental: whether ``train`` may be called repeatedly to continue (needed for the
            success-probability curve of :func:`~ltlrl.learners.compare`); otherwise the
            curve is left out.
        description: one line for help texts.
        signature: the callable whose keyword defaults are the hyperparameters' defaults
            (read by experiment files to spell every value out; ``None``: none known).
    """

    name: str
    hyperparameters: frozenset[str]
    build: Builder
    takes_critic: bool = True
    incremental: bool = True
    description: str = ""
    signature: Callable[..., Any] | None = None

    def defaults(self) -> dict[str, Any]:
        """Default values of the hyperparameters, from :attr:`signature` (``gamma``
        :data:`DEFAULT_GAMMA` if not given there, as :func:`~ltlrl.learners.compare` assumes;
        a ``None`` default,
        "the learner decides", is left out)."""
        import inspect

        out: dict[str, Any] = {}
        if self.signature is not None:
            out = {k: p.default for k, p in inspect.signature(self.signature).parameters.items()
                   if k in self.hyperparameters and p.default is not inspect.Parameter.empty
                   and p.default is not None}
        if "gamma" in self.hyperparameters:
            out.setdefault("gamma", DEFAULT_GAMMA)
        return out


#: The registered learners by name (in registration order).
LEARNER_REGISTRY: dict[str, LearnerSpec] = {}


def register_learner(spec: LearnerSpec) -> LearnerSpec:
    """Add ``spec`` to :data:`LEARNER_REGISTRY` (a name may be registered once)."""
    if not isinstance(spec, LearnerSpec):
        raise ValueError(f"Expected a LearnerSpec, got {type(spec).__name__}")
    if spec.name in LEARNER_REGISTRY:
        raise ValueError(f"Expected a new learner name, got {spec.name!r}, which is registered")
    LEARNER_REGISTRY[spec.name] = spec
    return spec


def learner_spec(name: str) -> LearnerSpec:
    """The :class:`LearnerSpec` of ``name``; a ``ValueError`` naming the known ones otherwise."""
    try:
        return LEARNER_REGISTRY[name]
    except (KeyError, TypeError):
        raise ValueError(f"Expected learner in {learner_names()}, got {name!r}") from None


def learner_names() -> tuple[str, ...]:
    """The registered learner names."""
    return tuple(LEARNER_REGISTRY)


# ----------------------------------------------------------------- the built-in learners
def _actor_critic(model, reward, critic, potential, rng, hyper):
    return ActorCritic(model, reward, critic_init=critic, potential=potential, seed=rng,
                       **hyper)


def _q_learning(model, reward, critic, potential, rng, hyper):
    q_init = None if critic is None else np.repeat(critic[:, None], model.n_actions, axis=1)
    return QLearning(model, reward, q_init=q_init, potential=potential, seed=rng, **hyper)


class _Reinforce:
    """REINFORCE as an agent: it trains in one call (not incremental)."""

    def __init__(self, model, reward, rng, hyper):
        self._args = (model, reward, rng, {"gamma": DEFAULT_GAMMA, **hyper})
        self._history: TrainingHistory | None = None

    def train(self, iterations: int, *, progress: bool = True) -> TrainingHistory:
        model, reward, rng, hyper = self._args
        self._history = reinforce(model, reward, iterations=iterations, seed=rng,
                                  progress=progress, **hyper)
        return self._history

    def history(self) -> TrainingHistory:
        if self._history is None:
            raise ValueError("Expected a trained REINFORCE agent, got one not trained yet")
        return self._history

    @property
    def policy(self) -> np.ndarray:
        return self.history().policy


register_learner(LearnerSpec(
    name="actor_critic",
    hyperparameters=frozenset({"gamma", "alpha", "beta", "rollouts", "horizon",
                               "critic_update", "critic", "advantage_scale"}),
    build=_actor_critic, signature=ActorCritic.__init__,
    description="tabular actor-critic (thesis Sec. 4.4; critic='action' is ours)"))
register_learner(LearnerSpec(
    name="q_learning", hyperparameters=frozenset({"gamma", "alpha", "epsilon", "rollouts",
                                                  "horizon"}),
    build=_q_learning, signature=QLearning.__init__,
    description="epsilon-greedy tabular Q-learning"))
register_learner(LearnerSpec(
    name="reinforce", hyperparameters=frozenset({"gamma", "alpha", "beta", "rollouts",
                                                 "horizon", "baseline"}),
    build=lambda model, reward, critic, potential, rng, hyper: _Reinforce(model, reward, rng,
                                                                          hyper),
    takes_critic=False, incremental=False, signature=reinforce,
    description="REINFORCE (Eqs. 2.40-2.50)"))
