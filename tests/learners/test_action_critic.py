"""The action-value actor-critic (``critic="action"``, ours) and the derived episode settings.

One iteration is checked against the update written out by hand; learning is checked on the
chapter-4 world (three seeds, against the exact step-bounded optimum); the derived settings
against hand-derived distances on corridors."""

from __future__ import annotations

import numpy as np
import pytest

from ltlrl.envs import GridWorld, chapter4_world
from ltlrl.learners import ActorCritic, TaskReward
from ltlrl.learners.compare import _product_arrays, bounded_success_probability
from ltlrl.learners.episode_settings import episode_settings
from ltlrl.ltl import translate
from ltlrl.product import compose, max_satisfaction
from ltlrl.shaping import critic_init
from tests.learners.conftest import chain_mdp


def test_initial_action_values_are_one_model_step_on_the_state_values():
    """Q0(z, a) = sum_z' P(z'|z, a) (r(z') + gamma V0(z') [z' not terminal]) on a chain."""
    mdp = chain_mdp(4, slip=0.2)
    term = np.array([False, False, False, True])
    r = np.zeros((4, 2))
    v0 = np.array([0.3, 0.5, 0.8, 7.0])  # the terminal entry is ignored (value 0 there)
    ac = ActorCritic(mdp, r, terminal=term, critic="action", critic_init=v0, gamma=0.9,
                     seed=0)
    # state 2, right: 0.8 to the terminal goal (value 0), 0.2 stay (0.8)
    assert ac.q[2, 1] == pytest.approx(0.9 * 0.2 * 0.8)
    # state 1, left: 0.8 to state 0 (0.3), 0.2 stay (0.5)
    assert ac.q[1, 0] == pytest.approx(0.9 * (0.8 * 0.3 + 0.2 * 0.5))
    assert np.all(ac.q[3] == 0.0)


def test_one_iteration_matches_the_update_by_hand():
    """theta[z] += alpha (Q(z, .) - V(z)) / scale at every visited z (V = pi . Q), then
    Q(z, a) += c_k mean(r + gamma V(z') - Q(z, a)) over the k samples of (z, a)."""
    mdp = chain_mdp(5, slip=0.2)
    term = np.zeros(5, dtype=bool)
    term[4] = True
    r = np.zeros((5, 2))
    r[3, 1] = 1.0
    q0 = np.array([[0.1, 0.2], [0.2, 0.4], [0.3, 0.6], [0.5, 0.9], [0.0, 0.0]])
    ac = ActorCritic(mdp, r, terminal=term, critic="action", critic_init=q0, gamma=0.9,
                     alpha=0.7, beta=0.25, rollouts=3, horizon=6, advantage_scale=0.5, seed=4)
    pi = ac.policy.copy()
    theta, q = ac.theta.copy(), ac.q.copy()
    # replay the iteration's rollouts with the same generator state
    from ltlrl.learners.sampling import _run, start_states
    rng = np.random.default_rng(4)
    ro = _run(ac.task.sampler, np.cumsum(pi, axis=1), start_states(ac.task.model, None, 3, rng),
              6, term, rng)
    ac.iterate()
    z = ro.states[:, :-1][ro.active]
    a = ro.actions[ro.active]
    z1 = ro.states[:, 1:][ro.active]
    v = (pi * q).sum(axis=1)
    want_theta = theta.copy()
    for s in np.unique(z):
        want_theta[s] += 0.7 * (q[s] - v[s]) / 0.5
    np.testing.assert_allclose(ac.theta, want_theta, atol=1e-12)
    want_q = q.copy()
    for s, b in set(zip(z.tolist(), a.tolist())):
        sel = (z == s) & (a == b)
        target = r[s, b] + 0.9 * v[z1[sel]] * ~term[z1[sel]]
        k = sel.sum()
        want_q[s, b] += (1 - 0.75 ** k) * np.mean(target - q[s, b])
    np.testing.assert_allclose(ac.q, want_q, atol=1e-12)


def _chapter4():
    grid = chapter4_world()
    mdp = grid.to_mdp()
    dfa = translate("(F(r1 & F r3) | F(r2 & F r3)) & G !o", semantics="finite")
    return mdp, dfa, compose(mdp, dfa, violation="sink")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_shaped_action_critic_learns_the_chapter4_task(seed):
    """From the risk-aware critic with the derived settings: within 90% of the step-bounded
    Pmax after 500 episodes; from a zero critic (same learner, same settings) far below."""
    mdp, dfa, p = _chapter4()
    st = episode_settings(p, accept=10.0)
    ref = max_satisfaction(mdp, dfa, semantics="finite", horizon=st.horizon).probability
    kw = dict(gamma=st.gamma, horizon=st.horizon, advantage_scale=st.advantage_scale,
              alpha=0.5, beta=0.001, critic="action", seed=seed)
    v0 = 10.0 * critic_init(p, gamma=st.gamma, method="risk")
    shaped = ActorCritic(p, TaskReward(), critic_init=v0, **kw)
    shaped.train(50, progress=False)
    zero = ActorCritic(p, TaskReward(), **kw)
    zero.train(50, progress=False)
    arrays = _product_arrays(p)
    ps = bounded_success_probability(arrays, shaped.policy, st.horizon)
    pz = bounded_success_probability(arrays, zero.policy, st.horizon)
    assert ps >= 0.9 * ref, (ps, ref)
    assert pz < 0.5 * ref, (pz, ref)


def test_episode_settings_from_corridor_distances():
    """D = slip-free steps to the goal: gamma = clip(1 - 1/(3D), 0.95, 0.999),
    horizon = max(100, ceil(3D)), advantage scale = accept (1 - gamma)."""
    for n, gamma, horizon in ((4, 0.95, 100), (41, 1 - 1 / 120, 120), (400, 0.999, 1197)):
        g = GridWorld.from_ascii("S" + "." * (n - 2) + "a", slip=0.1)
        p = compose(g.to_mdp(), translate("F a", semantics="finite"), violation="sink")
        st = episode_settings(p, accept=4.0)
        assert st.distance == n - 1
        assert st.gamma == pytest.approx(gamma) and st.horizon == horizon
        assert st.advantage_scale == pytest.approx(4.0 * (1 - gamma))


def test_episode_settings_refuse_decided_tasks():
    g = GridWorld.from_ascii("S.a", slip=0.1)
    for spec, what in (("true", "already holds"), ("F b", "no route"), ("false", "no route")):
        mdp = g.to_mdp()
        if spec == "F b":
            from ltlrl.product import LabelledMDP
            mdp = LabelledMDP.from_sparse(mdp.transitions, mdp.labels, mdp.initial,
                                          atoms=set(mdp.atoms) | {"b"})
        p = compose(mdp, translate(spec, semantics="finite"), violation="sink")
        with pytest.raises(ValueError, match=what):
            episode_settings(p)


def test_bad_critic_name():
    with pytest.raises(ValueError, match="critic"):
        ActorCritic(chain_mdp(), np.zeros((5, 2)), terminal=np.eye(5, dtype=bool)[4],
                    critic="advantage")


@pytest.mark.parametrize("field", ["accept", "penalty", "step"])
def test_huge_rewards_are_refused_by_name(field):
    """Issue 15 item 8: a reward of 1e308 gave NaN policies; now a named error."""
    with pytest.raises(ValueError, match=f"TaskReward.{field}"):
        TaskReward(**{field: 1e308})
    TaskReward(**{field: 1e6})  # large but fine


def test_non_finite_parameters_raise_a_named_error():
    mdp = chain_mdp(4, slip=0.2)
    term = np.array([False, False, False, True])
    r = np.zeros((4, 2))
    r[2, 1] = 1e99
    ac = ActorCritic(mdp, r, terminal=term, alpha=1e300, seed=0, horizon=20)
    with pytest.raises(FloatingPointError, match="finite actor-critic parameters"):
        with np.errstate(all="ignore"):
            ac.train(20, progress=False)
