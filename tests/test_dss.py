"""DSS (paper 3.2): waypoint simplification, current-waypoint estimate, waypoint quality and parameter
learning."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_models.dss import RANGES, DriveTarget, DSSModel, ParameterLearner, WaypointLearner, final_errors
from swarm_models.learning_curve import learning_curve
from swarm_models.waypoint_quality import learn_and_patrol, waypoint_quality
from swarm_models.waypoints import current_waypoint, simplify, waypoint_hit_rate
from swarm_sim.params import BoidsParams
from swarm_sim.scenario import load_scenario
from swarm_sim.world import reset, step


def test_simplify_drops_nearly_collinear_middle_points_only():
    line = np.array([[0.0, 0.0], [10.0, 0.2], [20.0, 0.0], [20.0, 10.0], [20.0, 20.0], [30.0, 20.0]])
    # (10, 0.2) deviates 2.3° from straight, (20, 10) 0°: both dropped; the corners stay
    np.testing.assert_array_equal(simplify(line, 10.0), line[[0, 2, 4, 5]])
    np.testing.assert_array_equal(simplify(line, 1.0), line[[0, 1, 2, 4, 5]])  # β = 1°: 2.3° is a turn


def test_current_waypoint_follows_the_heading():
    wps = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0]])
    assert current_waypoint(wps, np.array([10.0, 5.0]), np.array([1.0, 0.0])) == 1  # past w0, heading to w1
    assert current_waypoint(wps, np.array([10.0, 5.0]), np.array([-1.0, -0.5])) == 0
    assert current_waypoint(wps, np.array([95.0, 3.0]), np.array([0.0, 1.0])) == 2


@pytest.mark.slow
@pytest.mark.parametrize(("scenario_name", "at_least"), [("easy", 0.96), ("medium", 0.97)])
def test_waypoint_quality_over_ten_laps(scenario_name, at_least):
    # Paper 4.2.1: about 98 % easy, 89 % medium. Measured here (seed 0): 97.3 %, 98.0 %; over seeds 0-19:
    # 96.7 %, 98.7 % on average (``python benchmarks/waypoint_quality.py``).
    estimated, trajectory, starts = learn_and_patrol(scenario_name)
    assert len(estimated) >= 3 and len(starts) == 10
    assert waypoint_hit_rate(estimated, trajectory, starts, radius=5.0) >= at_least
    assert waypoint_quality(scenario_name) == waypoint_hit_rate(estimated, trajectory, starts, radius=5.0)


@pytest.mark.slow
@pytest.mark.parametrize("scenario_name", ["easy", "medium", "hard"])
def test_inferred_waypoints_are_passed_over_in_every_lap(scenario_name):
    """The inferred waypoints are the true ones, which the swarm reaches (a defender within 5 px) every lap."""
    estimated, trajectory, starts = learn_and_patrol(scenario_name, seed=2, method="inferred")
    assert len(estimated) == len(load_scenario(scenario_name).waypoints)
    assert waypoint_hit_rate(estimated, trajectory, starts, radius=5.0) == 1.0
    with pytest.raises(ValueError, match="expected one of centroid, inferred"):
        learn_and_patrol(scenario_name, method="true")


@pytest.mark.slow
def test_hard_waypoint_quality_is_not_worse_than_the_paper():
    # Paper 4.2.1: 47 % in hard. One seed varies from 37 % to 65 % (seeds 0-19), so this is the mean of
    # seeds 0-19 (measured: 50.0 %; the numpy reference world gives 51.3 %).
    assert np.mean([waypoint_quality("hard", seed=seed) for seed in range(20)]) >= 0.47


def test_learner_never_sees_truth_and_starts_random():
    a = ParameterLearner(("separation_radius",), np.random.default_rng(1))
    b = ParameterLearner(("separation_radius",), np.random.default_rng(2))
    assert a.estimate_ != b.estimate_
    assert all(RANGES["separation_radius"][0] <= v <= RANGES["separation_radius"][1] for v in a.estimate_.values())


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_separation_radius_is_learned_from_observations(seed):
    """With the swarm's own waypoints, the learner must find r_s (the original's estimate barely moved)."""
    scenario = load_scenario("medium")
    world = reset(scenario, 100, np.random.default_rng(100 + seed), 0.0)
    learner = ParameterLearner(("separation_radius",), np.random.default_rng(seed))
    history = {}
    for _ in range(1000 + 1200):
        history[world.tick] = world
        world = step(world, np.zeros(2), scenario, 10**9)
        if world.tick > 1000 and world.tick % 3 == 0:
            old = history[world.tick - 20]
            learner.iterate(
                old.defender_pos, old.defender_vel, world.defender_pos, scenario.waypoint_array, old.waypoint_index
            )
    assert learner.estimate_["separation_radius"] == pytest.approx(30.0, rel=0.10)


def test_dss_model_learns_only_after_the_observation_phase():
    scenario = load_scenario("hard")
    world = reset(scenario, 30, np.random.default_rng(0), 0.0)
    model = DSSModel("dss3", seed=4, observe_ticks=200)
    iterations = []
    for _ in range(260):
        world = step(world, np.zeros(2), scenario, 10**9)
        model.observe(world.tick, world.defender_pos, world.defender_vel)
        iterations.append(model.iterate())
    assert not any(iterations[:199]) and all(iterations[221:])
    assert set(model.learner.estimate_) == {"separation_radius", "alignment_radius", "cohesion_radius"}
    waypoints, current = model.estimated_waypoints()
    np.testing.assert_allclose(waypoints, model.tracker.waypoints)  # hard's two waypoints, inferred
    assert len(waypoints) == 2 and 0 <= current < 2
    with pytest.raises(ValueError, match="expected one of dss1, dss3"):
        DSSModel("dss2")
    empty = DSSModel("dss1", observe_ticks=10)
    for tick in range(1, 40):
        empty.observe(tick, np.zeros((0, 2)), np.zeros((0, 2)))
    assert not empty.iterate() and empty.estimated_waypoints()[1] == -1 and empty.waypoints.samples_ == []


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 4, 7])
@pytest.mark.parametrize(("inferred", "within"), [(True, 0.05), (False, 0.10)], ids=["inferred", "centroid"])
def test_dss1_learns_r_s_with_its_learned_waypoints(seed, inferred, within):
    """Paper fig. 8a setup: medium, 100 defenders, 60 s of learning after the observation phase (an iteration
    every 3 ticks), steering along the inferred waypoints or the paper's W~. Measured on seeds 0-9 (``python
    benchmarks/dss_learning_curves.py``): inferred, within 3.5 % of r_s = 30 on all 10; W~, within 10 % on
    10 of 10."""
    nse = learning_curve("dss1", seed, infer_waypoints=inferred)["separation_radius"][-1]
    assert nse <= within**2  # ((r~ - 30) / 30)^2


@pytest.mark.slow
def test_dss3_learns_all_three_radii_with_inferred_waypoints():
    """The same for DSS-3. Measured on seeds 0-9: all three radii within 6 % on 10 of 10."""
    curve = learning_curve("dss3", 0)
    assert all(curve[name][-1] <= 0.1**2 for name in ("separation_radius", "alignment_radius", "cohesion_radius"))


@pytest.mark.slow
def test_dss3_learns_all_three_radii_with_the_centroid_waypoints():
    """With the paper's W~ and the drive target. Measured on seeds 0-9: r_s and r_c within 10 % on 10 of 10,
    r_a on 8 of 10 (it ends 5-12 % above 70)."""
    curve = learning_curve("dss3", 0, infer_waypoints=False)
    assert curve["separation_radius"][-1] <= 0.1**2
    assert curve["cohesion_radius"][-1] <= 0.1**2
    assert curve["alignment_radius"][-1] <= 0.15**2


def test_drive_target_walks_to_the_waypoint_the_swarm_steers_to():
    """From W~'s current waypoint (the anchor) the drive target moves towards the true waypoint, and
    simulations steering to it follow the observed swarm more closely than those steering to the anchor."""
    scenario = load_scenario("medium")
    world = reset(scenario, 100, np.random.default_rng(100), 0.0)
    waypoints, target, history, rows = WaypointLearner(), DriveTarget(), {}, []
    truth = BoidsParams()
    for _ in range(1000 + 600):
        history[world.tick] = world
        world = step(world, np.zeros(2), scenario, 10**9)
        waypoints.observe(world.defender_pos, world.tick)
        if world.tick > 1000 and world.tick % 3 == 0:
            old = history[world.tick - 20]
            anchor = waypoints.waypoints_[waypoints.current(old.defender_pos, old.defender_vel)]
            point = target.refine(old.defender_pos, old.defender_vel, world.defender_pos, anchor, truth, 20)
            steering = scenario.waypoint_array[old.waypoint_index]
            errors = final_errors(
                old.defender_pos,
                old.defender_vel,
                [0, 1],
                np.array([point, anchor]),
                np.tile(truth.as_array(), (2, 1)),  # world 0 steers to the target, world 1 to the anchor
                20,
                0.0,
                world.defender_pos,
            ).mean(axis=1)
            rows.append((np.linalg.norm(point - steering), np.linalg.norm(anchor - steering), *errors))
    point_distance, anchor_distance, point_error, anchor_error = np.array(rows).T
    assert np.median(point_distance) < 0.5 * np.median(anchor_distance)  # measured: 20 px against 81 px
    assert point_error.mean() < 0.6 * anchor_error.mean()  # measured: 1.6 px against 4.2 px
    assert target.error_ == pytest.approx(point_error[-1])
