"""The continuous highway simulator with potential-field drivers (thesis Sec. 3.7, in place
of Gazebo) and its discretisation into 4.6 m x 4 m cells."""

from dataclasses import replace

import numpy as np
import pytest

from ltlrl.envs import driving, highway


@pytest.fixture(scope="module")
def task():
    return highway.highway_task()


@pytest.fixture(scope="module")
def demos(task):
    return highway.generate_highway_demonstrations(task, n_per_style=12, seed=0)


def test_without_noise_or_cars_the_driver_goes_straight_at_nominal_speed():
    p = replace(highway.EVASIVE, lateral_noise=0.0)
    r = highway.simulate_highway(p, n_cars=1, spacing=(5000.0, 5001.0), jitter=0.0, seed=0,
                                 duration=5.0)
    # the log barriers balance in the middle lane; the linear potential gives a constant push
    np.testing.assert_allclose(r.y, 10.0, atol=1e-9)
    np.testing.assert_allclose(r.v, p.v_nom)
    np.testing.assert_allclose(np.diff(r.x), p.v_nom * 0.05)


def test_repulsion_pushes_away_from_a_car_ahead_and_strength_matters():
    # one car ahead in the lane next to the middle one; no noise
    kw = dict(n_cars=1, spacing=(40.0, 40.0001), car_speed=(20.0, 20.0001), jitter=0.0,
              duration=20.0)
    rng_lane = None
    for seed in range(50):   # find a seed that puts the car in lane 1 (left of the middle)
        r = highway.simulate_highway(replace(highway.EVASIVE, lateral_noise=0.0), seed=seed, **kw)
        if r.car_y[0] == 6.0:
            rng_lane = seed
            break
    assert rng_lane is not None
    eva = highway.simulate_highway(replace(highway.EVASIVE, lateral_noise=0.0), seed=rng_lane, **kw)
    agg = highway.simulate_highway(replace(highway.AGGRESSIVE, lateral_noise=0.0), seed=rng_lane,
                                   **kw)
    for r in (eva, agg):
        car = r.car_x(r.t)[:, 0]
        alongside = np.abs(car - r.x) < 4.6
        assert alongside.any()
    d_eva = np.abs(eva.y - 6.0)[np.abs(eva.car_x(eva.t)[:, 0] - eva.x) < 4.6].min()
    d_agg = np.abs(agg.y - 6.0)[np.abs(agg.car_x(agg.t)[:, 0] - agg.x) < 4.6].min()
    assert d_eva > 6.0            # moves at least a lane and a half away
    assert d_agg < d_eva - 2.0    # the weak repulsion lets the aggressive driver pass close
    # after overtaking, the aggressive driver is drawn into the car's lane in front of it
    ahead = (agg.x - agg.car_x(agg.t)[:, 0] > 5) & (agg.x - agg.car_x(agg.t)[:, 0] < 25)
    assert np.abs(agg.y - 6.0)[ahead].min() < 2.0


def test_reproducible_and_on_the_road():
    a = highway.simulate_highway(highway.AGGRESSIVE, seed=4)
    b = highway.simulate_highway(highway.AGGRESSIVE, seed=4)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.y, b.y)
    assert np.all((a.y > 0) & (a.y < 20))


def test_discretised_demonstrations_are_model_consistent(task, demos):
    rolls, discs, style = demos
    assert style.tolist() == [0] * 12 + [1] * 12
    P = task.mdp.transitions
    total = corr = 0
    for d in discs:
        assert d.states.size == d.actions.size + 1 and d.actions.size >= 20
        probs = np.asarray(P[d.states[:-1] * 6 + d.actions, d.states[1:]]).ravel()
        assert np.all(probs > 0)
        total += d.actions.size
        corr += d.corrections
    assert corr / total < 0.35


def test_discretised_styles_differ(task, demos):
    _, discs, style = demos

    def stats(ds):
        ro = [driving.DrivingRollout(states=d.states, actions=d.actions, agent_x=None,
                                     agent_lane=None, car_x0=None, car_lane=None,
                                     reference=None) for d in ds]
        return driving.behaviour_statistics(task, ro)

    agg = stats([d for d, s in zip(discs, style) if s == 0])
    eva = stats([d for d, s in zip(discs, style) if s == 1])
    assert eva["mean_lateral_distance_near"] > agg["mean_lateral_distance_near"] + 0.6
    assert agg["cut_in"] > 2 * eva["cut_in"]


def test_plot(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    r = highway.simulate_highway(highway.AGGRESSIVE, seed=1)
    ax = highway.plot_highway(r, title="aggressive")
    ax.figure.savefig(tmp_path / "h.png")
    assert (tmp_path / "h.png").stat().st_size > 1000


def test_bad_input(task):
    with pytest.raises(ValueError, match="positive dt"):
        highway.simulate_highway(highway.EVASIVE, dt=0.0)
    r = highway.simulate_highway(highway.EVASIVE, seed=0, duration=2.0)
    with pytest.raises(ValueError, match="sampling step"):
        highway.discretise(task, r, step=-1.0)
