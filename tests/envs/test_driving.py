"""The grid-world driving task of thesis Sec. 3.7 (Fig. 3.2)."""

import numpy as np
import pytest
from scipy import stats

from ltlrl.envs import driving


@pytest.fixture(scope="module")
def task():
    return driving.driving_task()


def test_model_size_and_actions(task):
    mdp = task.mdp
    assert (mdp.n_states, mdp.n_actions) == (5 * 5 * 12, 6)
    assert mdp.action_names == driving.ACTIONS
    assert driving.ACTIONS == ("right", "left", "hard_right", "hard_left", "forward", "brake")


def test_hand_derived_transitions(task):
    P = task.mdp.transitions
    A = 6
    s = task.state(2, 3, 5)
    # forward: one cell gained on the traffic, same lanes
    assert P[s * A + 4, task.state(2, 3, 4)] == 1.0
    # brake: the agent drives at the traffic's speed, the gap stays
    assert P[s * A + 5, s] == 1.0
    # hard-left: two lanes to the left; hard-right from lane 4 is clipped at the edge
    assert P[s * A + 3, task.state(0, 3, 4)] == 1.0
    assert P[task.state(4, 0, 5) * A + 2, task.state(4, 0, 4)] == 1.0
    # leaving the car behind: a new car, lane uniform over 5, gap uniform over 4..9
    row = P[task.state(1, 1, -2) * A + 0].toarray().ravel()
    support = np.flatnonzero(row)
    assert support.size == 30
    np.testing.assert_allclose(row[support], 1 / 30)
    assert set(task.agent_lane[support]) == {2}
    assert set(task.gap[support]) == set(range(4, 10))
    assert set(task.car_lane[support]) == set(range(5))
    # braking while in front of it keeps the reference car
    assert P[task.state(1, 1, -2) * A + 5, task.state(1, 1, -2)] == 1.0


def test_labels(task):
    lab = task.mdp.labels
    assert "collision" in lab[task.state(3, 3, 0)]
    assert "ahead" in lab[task.state(3, 3, -1)] and "overtaking" in lab[task.state(3, 3, -1)]
    assert lab[task.state(1, 3, 2)] == frozenset({"near"})
    assert lab[task.state(1, 3, 7)] == frozenset({"far"})


def test_features_are_situation_action_indicators_plus_lateral_position(task):
    phi = task.features
    assert phi.shape == (300, 6, 43)
    assert np.all(phi[:, :, :42].sum(axis=2) == 1)
    s = task.state(1, 3, 2)            # near, car to the right
    assert phi[s, 4, 3 * 6 + 4] == 1   # situation near_right, action forward
    s = task.state(3, 1, -1)           # overtaking, car to the left
    assert phi[s, 0, 4 * 6 + 0] == 1
    np.testing.assert_allclose(phi[:, 0, 42], task.agent_lane / 4)


def test_experts_are_stochastic_policies_with_the_thesis_far_probability(task):
    agg, eva = driving.aggressive_policy(task), driving.evasive_policy(task)
    for pol in (agg, eva):
        assert pol.shape == (300, 6)
        np.testing.assert_allclose(pol.sum(axis=1), 1.0)
        assert np.all(pol >= 0)
    # "the aggressive driver, when far away from the next car, takes forward with 70%"
    assert agg[task.state(2, 2, 8), 4] == pytest.approx(0.7)
    # in front of the car one lane off: the aggressive driver cuts in, the evasive never
    s = task.state(2, 3, -1)
    assert agg[s, 0] == pytest.approx(0.8)
    assert eva[s, 0] == 0 and eva[s, 2] == 0
    # no lane change off the road
    assert np.all(agg[task.agent_lane == 4][:, [0, 2]] == 0)
    assert np.all(eva[task.agent_lane == 0][:, [1, 3]] == 0)


def test_simulator_is_exact_for_the_abstraction(task):
    P = task.mdp.transitions
    pol = driving.aggressive_policy(task)
    new_cars = []
    for seed in range(300):
        r = driving.simulate(task, pol, steps=30, seed=seed)
        s, a, s2 = r.states[:-1], r.actions, r.states[1:]
        assert np.all(np.asarray(P[s * 6 + a, s2]).ravel() > 0)
        switched = np.flatnonzero(np.diff(r.reference) > 0) + 1
        new_cars.extend(zip(task.car_lane[r.states[switched]], task.gap[r.states[switched]]))
        # the agent's absolute position advances 1 + PROGRESS cells per step
        assert np.array_equal(np.diff(r.agent_x), 1 + driving.PROGRESS[a])
    counts = np.zeros((5, 6))
    for lane, gap in new_cars:
        counts[lane, gap - 4] += 1
    # the next car's lane and gap are uniform, as the model says (chi-square)
    assert counts.sum() > 500
    assert stats.chisquare(counts.ravel()).pvalue > 1e-3


def test_simulator_reproducible(task):
    pol = driving.evasive_policy(task)
    a = driving.simulate(task, pol, seed=5)
    b = driving.simulate(task, pol, seed=5)
    assert np.array_equal(a.states, b.states) and np.array_equal(a.car_x0, b.car_x0)


def test_the_two_styles_differ_as_the_thesis_describes(task):
    rolls, style = driving.generate_driving_demonstrations(task, n_per_style=40, seed=0)
    assert style.tolist() == [0] * 40 + [1] * 40
    agg = driving.behaviour_statistics(task, rolls[:40])
    eva = driving.behaviour_statistics(task, rolls[40:])
    assert agg["cut_in"] > 0.05 and eva["cut_in"] == 0
    assert eva["mean_lateral_distance_near"] > agg["mean_lateral_distance_near"] + 0.8
    assert agg["collision"] < 0.01 and eva["collision"] == 0


def test_plot_rollout(task, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    r = driving.simulate(task, driving.aggressive_policy(task), seed=1)
    ax = driving.plot_rollout(task, r, title="aggressive")
    ax.figure.savefig(tmp_path / "r.png")
    assert (tmp_path / "r.png").stat().st_size > 1000


def test_bad_input(task):
    with pytest.raises(ValueError, match="n_lanes"):
        driving.driving_task(n_lanes=1)
    with pytest.raises(ValueError, match="new_gaps"):
        driving.driving_task(new_gaps=[0, 3])
    with pytest.raises(ValueError, match="policy of shape"):
        driving.simulate(task, np.ones((3, 6)) / 6)
    with pytest.raises(ValueError, match="gap"):
        task.state(0, 0, 20)
    with pytest.raises(ValueError, match="styles"):
        driving.generate_driving_demonstrations(task, styles=("reckless",))
