"""A gymnasium environment that runs a task automaton beside any environment (thesis Sec. 4.3:
the agent acts in the product of the MDP with the automaton of the LTL task).

``ProductEnv(env, spec, labeller)`` observes ``(obs, q)`` where ``q`` is the automaton state
after reading the labels of every observation so far, the initial one included (the same
convention as :func:`ltlrl.product.compose`: ``q_0' = step(q0, L(obs_0))`` and
``q_{t+1} = step(q_t, L(obs_{t+1}))``). The task reward is sparse: ``accept_reward`` when the
automaton enters an accepting sink -- or, with ``semantics="finite"`` (LTLf, the task read
over the episode), any accepting state -- and the episode terminates then. With
``violation="terminate"`` it also terminates, with reward 0, when the automaton enters a
rejecting sink (the task can no longer be satisfied). With ``violation="penalty"`` such a step
instead keeps the automaton state (it is not read) and gives reward ``penalty``: the soft
obstacles of thesis Sec. 4.5, where moving into an obstacle costs -5.

If the automaton state right after ``reset`` is already accepting (a task satisfied by the
initial observation), the episode still runs until the first step, which is then rewarded.
Termination of the wrapped environment terminates the product too; its own reward is not part
of the task reward and is reported as ``info["env_reward"]``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["ProductEnv"]

_SEMANTICS = ("finite", "infinite")
_VIOLATION = ("terminate", "penalty")


class ProductEnv(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Run the automaton of ``spec`` beside ``env`` (a gymnasium wrapper).

    Args:
        env: any gymnasium environment.
        spec: an LTL string or ``ltlrl.ltl.Formula`` (translated with ``semantics`` and
            ``backend``), or an ``ltlrl.ltl.Automaton`` (used as is; ``semantics`` is then
            taken from its acceptance: ``"finite"`` or infinite words).
        labeller: callable ``obs -> iterable of atom names``; default
            ``env.unwrapped.label`` when the environment has one (``ltlrl`` grid worlds).
        semantics: ``"finite"`` (default: episodic tasks) or ``"infinite"``.
        accept_reward: reward for entering an accepting (sink) state.
        violation: ``"terminate"`` or ``"penalty"`` (see the module docstring).
        penalty: reward of a violating step with ``violation="penalty"``.
        backend: passed to ``ltlrl.ltl.translate``.
        atoms: optional collection of the atom names the labeller may return; a label with
            any other atom then raises a ``ValueError`` (a misspelt atom would otherwise be
            silently false). Atoms must be strings in any case.

    Observation space ``Tuple(env.observation_space, Discrete(n_q))``. ``info`` holds
    ``"automaton_state"`` (the new ``q``), ``"label"`` (frozenset of the atoms of the
    observation), ``"accepting"``, ``"rejecting"``, ``"violation"`` (bool: the step violated
    the task) and ``"env_reward"``. Attributes for shaping wrappers: :attr:`automaton`,
    :attr:`q` (current automaton state), :attr:`accepting_states`,
    :attr:`rejecting_states` (bool masks over automaton states), :attr:`semantics`.

    ``check_env`` passes on it; it warns only that ``env.unwrapped`` differs from the
    wrapper (every gymnasium wrapper does).
    """

    def __init__(self, env: gym.Env, spec: Any, labeller: Callable[[Any], Iterable[str]] | None
                 = None, *, semantics: str = "finite", accept_reward: float = 1.0,
                 violation: str = "terminate", penalty: float = -5.0,
                 backend: str = "auto", atoms: Iterable[str] | None = None) -> None:
        if not isinstance(env, gym.Env):
            raise ValueError(f"Expected a gymnasium.Env, got {type(env).__name__}")
        if semantics not in _SEMANTICS:
            raise ValueError(f"Expected semantics='finite' or 'infinite', got {semantics!r}")
        if violation not in _VIOLATION:
            raise ValueError(f"Expected violation='terminate' or 'penalty', got {violation!r}")
        for name, v in (("accept_reward", accept_reward), ("penalty", penalty)):
            if not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v):
                raise ValueError(f"Expected a finite number for {name}, got {v!r}")
        gym.utils.RecordConstructorArgs.__init__(
            self, spec=spec, labeller=labeller, semantics=semantics, accept_reward=accept_reward,
            violation=violation, penalty=penalty, backend=backend, atoms=atoms)
        gym.Wrapper.__init__(self, env)
        if hasattr(spec, "transition_table") and hasattr(spec, "acceptance"):
            automaton = spec
            semantics = "finite" if automaton.acceptance == "finite" else "infinite"
        else:
            from ltlrl.ltl import translate

            automaton = translate(spec, semantics=semantics, backend=backend)
        if labeller is None:
            labeller = getattr(env.unwrapped, "label", None)
            if not callable(labeller):
                raise ValueError("Expected a labeller (obs -> atom names): the environment "
                                 f"{type(env.unwrapped).__name__} has no label method")
        elif not callable(labeller):
            raise ValueError(f"Expected a callable labeller, got {type(labeller).__name__}")
        self.automaton = automaton
        self.labeller = labeller
        self.atoms = None if atoms is None else frozenset(atoms)
        self.semantics = semantics
        self.violation = violation
        self.accept_reward = float(accept_reward)
        self.penalty = float(penalty)
        n_q = int(automaton.n_states)
        acc = np.zeros(n_q, dtype=bool)
        if automaton.acceptance == "finite":
            for q in range(n_q):
                acc[q] = bool(automaton.graph.nodes[q].get("accepting", False))
        else:
            acc[list(automaton.accepting_sinks())] = True
        rej = np.zeros(n_q, dtype=bool)
        rej[list(automaton.rejecting_sinks())] = True
        acc.flags.writeable = False
        rej.flags.writeable = False
        self.accepting_states = acc
        self.rejecting_states = rej
        self.observation_space = spaces.Tuple((env.observation_space, spaces.Discrete(n_q)))
        self.q = int(automaton.initial)

    # ------------------------------------------------------------------ helpers
    def label(self, obs: Any) -> frozenset[str]:
        """The labeller's atoms of ``obs`` as a frozenset (validated)."""
        lab = self.labeller(obs)
        if isinstance(lab, (str, bytes)):
            raise ValueError(f"Expected the labeller to return an iterable of atom names, got "
                             f"the string {lab!r} for observation {obs!r}")
        try:
            out = frozenset(lab)
        except TypeError:
            raise ValueError(f"Expected the labeller to return an iterable of atom names, got "
                             f"{type(lab).__name__} for observation {obs!r}") from None
        for a in out:
            if not isinstance(a, str):
                raise ValueError(f"Expected the labeller to return atom names (str), got "
                                 f"{a!r} ({type(a).__name__}) for observation {obs!r}")
        if self.atoms is not None and not out <= self.atoms:
            raise ValueError(f"Expected the labeller to return atoms among "
                             f"{sorted(self.atoms)}, got unknown {sorted(out - self.atoms)} "
                             f"for observation {obs!r}")
        return out

    def _advance(self, q: int, label: frozenset[str]) -> tuple[int, bool]:
        """Next automaton state and whether the step violated the task."""
        q2 = int(self.automaton.step(q, label))
        if self.rejecting_states[q2] and not self.rejecting_states[q]:
            if self.violation == "penalty":
                return q, True
            return q2, True
        return q2, False

    def _info(self, q: int, label: frozenset[str], violated: bool, env_info: dict,
              env_reward: float | None) -> dict:
        info = dict(env_info)
        info.update(automaton_state=q, label=label, accepting=bool(self.accepting_states[q]),
                    rejecting=bool(self.rejecting_states[q]), violation=violated)
        if env_reward is not None:
            info["env_reward"] = env_reward
        return info

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, env_info = self.env.reset(seed=seed, options=options)
        label = self.label(obs)
        self.q, violated = self._advance(int(self.automaton.initial), label)
        return (obs, self.q), self._info(self.q, label, violated, env_info, None)

    def step(self, action: Any):
        obs, env_reward, term, trunc, env_info = self.env.step(action)
        label = self.label(obs)
        q, violated = self._advance(self.q, label)
        reward = 0.0
        if violated and self.violation == "penalty":
            reward = self.penalty
        entered_accepting = bool(self.accepting_states[q])
        if entered_accepting:
            reward += self.accept_reward
        terminated = bool(term) or entered_accepting or bool(self.rejecting_states[q])
        self.q = q
        er = float(env_reward) if isinstance(env_reward, (int, float, np.number)) else env_reward
        return ((obs, q), reward, terminated, bool(trunc),
                self._info(q, label, violated, env_info, er))

    def __repr__(self) -> str:
        return (f"<ProductEnv {self.env} x automaton({self.automaton.n_states} states, "
                f"{self.semantics}), violation={self.violation!r}>")
