"""State-dependent actions: an enabled-action mask honoured by planners, learners and IRL.

A disabled action here is *attractive* (it would reach the goal more often), so any code that
ignored the mask would give a different, checkable answer. Random masked models are checked
against Storm on the same model written with only the enabled choices (DRN).
"""

from __future__ import annotations

import numpy as np
import pytest

from ltlrl.learners import (max_reachability_probability, policy_iteration, q_learning,
                            reinforce, rollout, soft_value_iteration, value_iteration)
from ltlrl.learners.actor_critic import ActorCritic
from ltlrl.product import LabelledMDP, compose, evaluate_policy, max_satisfaction
from ltlrl.ltl import translate


def attractive_mdp() -> LabelledMDP:
    """s0: a0 -> goal 0.3 / trap 0.7; a1 (disabled) -> goal 0.9 / trap 0.1; a2 -> goal 0.5 /
    trap 0.5. s1 = goal (absorbing, only a0 enabled), s2 = trap (absorbing)."""
    P = np.zeros((3, 3, 3))
    P[0, 0, [1, 2]] = [0.3, 0.7]
    P[0, 1, [1, 2]] = [0.9, 0.1]
    P[0, 2, [1, 2]] = [0.5, 0.5]
    P[1, :, 1] = P[2, :, 2] = 1.0
    enabled = np.array([[True, False, True], [True, False, False], [True, True, True]])
    return LabelledMDP.from_dense(P, [set(), {"g"}, set()], 0).with_enabled(enabled)


def test_mask_is_checked_and_kept():
    mdp = attractive_mdp()
    assert mdp.enabled.tolist() == [[True, False, True], [True, False, False], [True] * 3]
    with pytest.raises(ValueError, match="at least one enabled action in every state, got "
                                         "none at state 1"):
        mdp.with_enabled(np.array([[True, False, True], [False] * 3, [True] * 3]))
    with pytest.raises(ValueError, match=r"shape \(3, 3\)"):
        mdp.with_enabled(np.ones((3, 2), dtype=bool))
    assert mdp.with_enabled(np.ones((3, 3), dtype=bool)).enabled is None
    assert mdp.relabel([set(), {"g"}, {"h"}]).enabled is not None
    prod = compose(mdp, translate("F g"))
    np.testing.assert_array_equal(prod.enabled, mdp.enabled[prod.mdp_state])


@pytest.mark.parametrize("semantics", ["infinite", "finite"])
def test_planners_use_enabled_actions_only(semantics):
    mdp = attractive_mdp()
    sat = max_satisfaction(mdp, "F g", semantics=semantics)
    assert sat.probability == pytest.approx(0.5, abs=1e-12)      # 0.9 if a1 were allowed
    assert sat.policy[sat.product.initial] == 2
    assert np.all(sat.product.enabled[np.arange(sat.product.n_states), sat.policy])
    bounded = max_satisfaction(mdp, "F g", semantics=semantics, horizon=3)
    assert bounded.probability == pytest.approx(0.5, abs=1e-12)
    bad = np.array(sat.policy)
    bad[sat.product.initial] = 1
    with pytest.raises(ValueError, match="disabled action at product state"):
        evaluate_policy(sat.product, bad)
    unmasked = max_satisfaction(mdp.with_enabled(None), "F g", semantics=semantics)
    assert unmasked.probability == pytest.approx(0.9, abs=1e-12)


def test_dp_and_reachability_use_enabled_actions_only():
    mdp = attractive_mdp()
    goal = np.array([False, True, False])
    x, pol = max_reachability_probability(mdp, goal)
    assert x[0] == pytest.approx(0.5) and pol[0] == 2
    r = np.zeros((3, 3))
    r[0] = [0.3, 0.9, 0.5]                   # immediate reward: the disabled action pays most
    for res in (value_iteration(mdp, r, gamma=0.9, terminal=[1, 2]),
                policy_iteration(mdp, r, gamma=0.9, terminal=[1, 2])):
        assert res.v[0] == pytest.approx(0.5) and res.policy[0] == 2
    soft = soft_value_iteration(mdp, r, gamma=0.9, terminal=[1, 2])
    assert soft.policy[0, 1] == 0.0
    assert soft.v[0] == pytest.approx(np.log(np.exp(0.3) + np.exp(0.5)), abs=1e-9)
    with pytest.raises(ValueError, match="disabled action 1 at state 0"):
        rollout(mdp, np.array([1, 0, 0]), n=2, horizon=2, seed=0)


def test_learners_never_sample_a_disabled_action():
    mdp = attractive_mdp()
    prod = compose(mdp, translate("F g", semantics="finite"))
    en = prod.enabled
    # actor-critic and REINFORCE: their softmax policies cover all actions, the sampler not
    ac = ActorCritic(prod, horizon=5, rollouts=20, seed=0)
    hist = ac.train(30, progress=False)
    assert hist is not None
    from ltlrl.learners import sampling

    ro = sampling._run(sampling.TransitionSampler(prod), np.cumsum(np.full((prod.n_states, 3),
                                                                           1 / 3), axis=1),
                       np.zeros(200, dtype=np.int64), 3, np.asarray(prod.accepting),
                       np.random.default_rng(1))
    taken = ro.actions[ro.active]
    states = ro.states[:, :-1][ro.active]
    assert taken.size and np.all(en[states, taken])
    pg = reinforce(prod, gamma=0.95, iterations=20, rollouts=10, horizon=5, seed=0,
                   progress=False)
    assert np.all(pg.policy[~en] == 0.0)
    ql = q_learning(prod, gamma=0.95, episodes=200, horizon=5, seed=0, epsilon=0.5)
    assert np.all(ql.policy[~en] == 0.0)
    # the learned greedy action at the start is the best enabled one
    assert ql.policy[prod.initial].argmax() == 2


def random_masked(rng: np.random.Generator, S: int, A: int):
    P = np.zeros((S, A, S))
    for s in range(S):
        for a in range(A):
            k = int(rng.integers(1, 4))
            P[s, a, rng.choice(S, k, replace=False)] = rng.dirichlet(np.ones(k))
    enabled = rng.random((S, A)) < 0.6
    enabled[np.arange(S), rng.integers(0, A, S)] = True
    labels = [{x for x in "ab" if rng.random() < 0.3} for _ in range(S)]
    return LabelledMDP.from_dense(P, labels, 0, atoms={"a", "b"}).with_enabled(enabled), P


def drn_of_enabled(P: np.ndarray, enabled: np.ndarray, labels) -> str:
    S, A, _ = P.shape
    lines = ["@type: MDP", "@parameters", "", "@reward_models", "", "@nr_states", str(S),
             "@nr_choices", str(int(enabled.sum())), "@model"]
    for s in range(S):
        lines.append(f"state {s}" + (" init" if s == 0 else "") +
                     "".join(f" {x}" for x in sorted(labels[s])))
        for a in np.flatnonzero(enabled[s]):
            lines.append(f"\taction {a}")
            for t in np.flatnonzero(P[s, a]):
                lines.append(f"\t\t{t} : {float(P[s, a, t])!r}")
    return "\n".join(lines) + "\n"


@pytest.mark.requires_storm
@pytest.mark.requires_spot
@pytest.mark.parametrize("seed", range(3))
def test_random_masked_models_match_storm_on_the_enabled_choices(seed, tmp_path):
    import stormpy
    from tests.product.test_io import storm_sound_pmax

    rng = np.random.default_rng(100 + seed)
    mdp, P = random_masked(rng, int(rng.integers(8, 40)), int(rng.integers(2, 5)))
    path = tmp_path / "m.drn"
    path.write_text(drn_of_enabled(P, mdp.enabled, mdp.labels))
    model = stormpy.build_model_from_drn(str(path))
    for formula in ('F "a"', '"a" U "b"', 'G F "a"', 'F G !"b"', 'G !"b"'):
        sat = max_satisfaction(mdp, formula.replace('"', ""))
        assert sat.probability == pytest.approx(storm_sound_pmax(model, formula), abs=1e-9)
        assert evaluate_policy(sat.product, sat.policy)[sat.product.initial] == \
            pytest.approx(sat.probability, abs=1e-9)


def test_maxent_irl_learns_a_policy_over_enabled_actions_only():
    """MaxEnt IRL's inner soft VI reads the mask: the learned policy puts no mass on a
    disabled action even where the features would favour it."""
    from ltlrl import irl

    rng = np.random.default_rng(3)
    mdp, _ = random_masked(rng, 12, 3)
    expert = np.where(mdp.enabled, 1.0, 0.0)
    expert /= expert.sum(axis=1, keepdims=True)
    ro = rollout(mdp, expert, n=20, horizon=8, seed=0)
    demos = [irl.Trajectory(s[:n + 1], a[:n]) for s, a, n in
             zip(ro.states, ro.actions, ro.lengths)]
    F = rng.normal(size=(12, 3, 4))
    res = irl.maxent_irl(mdp, F, demos, gamma=0.95, max_iter=20, seed=0, progress=False)
    assert np.all(res.policy[~mdp.enabled] == 0.0)
    np.testing.assert_allclose(res.policy.sum(axis=1), 1.0)


def test_compare_workers_keep_the_mask_and_never_sample_a_disabled_action():
    """``compare`` hands its workers the product's arrays; they must carry the mask (before
    the fix they did not, and the actor-critic's policy put mass on the disabled action)."""
    from ltlrl.learners import TaskReward, Variant, compare
    from ltlrl.learners.compare import _product_arrays
    from ltlrl.learners.registry import learner_names, learner_spec

    prod = compose(attractive_mdp(), translate("F g", semantics="finite"))
    en = prod.enabled
    arrays = _product_arrays(prod)
    np.testing.assert_array_equal(arrays.enabled, en)
    live = ~(np.asarray(prod.accepting) | np.asarray(prod.rejecting))
    for name in learner_names():   # the agents exactly as compare's worker builds them
        agent = learner_spec(name).build(arrays, TaskReward(), None, None,
                                         np.random.default_rng(0), {"horizon": 10})
        policy = agent.train(50, progress=False).policy
        if name == "actor_critic":
            # its softmax covers all actions, its sampler not (see
            # test_learners_never_sample_a_disabled_action): the mask must reach its model
            np.testing.assert_array_equal(agent.task.model.enabled, en)
        else:
            assert np.all(policy[live][~en[live]] == 0.0), name
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as ex:
        res = compare(prod, [Variant("ac", hyperparameters={"horizon": 10})], runs=2,
                      iterations=20, seed=0, executor=ex, progress=False)
    assert res.pmax == pytest.approx(0.5, abs=1e-12)          # 0.9 if a1 were allowed
    assert np.all(res.variants["ac"].final_success_probability <= 0.5 + 1e-12)


def test_irl_refuses_demonstrations_with_a_disabled_action():
    from ltlrl import irl

    mdp = attractive_mdp()
    F = np.eye(9).reshape(3, 3, 9)
    good = [irl.Trajectory([0, 1], [2]), irl.Trajectory([0, 2, 2], [0, 1])]
    bad = good + [irl.Trajectory([0, 1, 1], [2, 1])]     # action 1 is disabled in state 1
    msg = ("demonstration 2, step 1: expected an enabled action, got action 1 in state 1, "
           "where it is disabled")
    with pytest.raises(ValueError, match=msg):
        irl.maxent_irl(mdp, F, bad, gamma=0.9, max_iter=2, seed=0, progress=False)
    with pytest.raises(ValueError, match=msg):
        irl.bcirl(mdp, F, bad, n_clusters=2, gamma=0.9, max_iter=2, seed=0, progress=False)
    with pytest.raises(ValueError, match=msg):
        irl.nonparametric_bcirl(mdp, F, bad, gamma=0.9, max_iter=2, seed=0, progress=False)
    first = [irl.Trajectory([0, 2], [1])]                 # disabled at the start state
    with pytest.raises(ValueError, match="demonstration 0, step 0: expected an enabled action, "
                                         "got action 1 in state 0"):
        irl.maxent_irl(mdp, F, first, gamma=0.9, max_iter=2, seed=0, progress=False)
    # lifting onto a product checks the MDP's mask too
    prod = compose(mdp, translate("F g", semantics="finite"))
    with pytest.raises(ValueError, match="demonstration 0, step 0: expected an enabled action, "
                                         "got action 1 in MDP state 0"):
        irl.lift(first, prod)
    res = irl.maxent_irl(mdp, F, good, gamma=0.9, max_iter=2, seed=0, progress=False)
    assert np.all(res.policy[~mdp.enabled] == 0.0)
