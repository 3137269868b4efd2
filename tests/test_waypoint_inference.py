"""Waypoint inference (our addition to DSS, swarm_models.waypoint_inference): the true waypoints and index
read off consecutive observed states."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_models.dss import DSSModel
from swarm_models.waypoint_inference import WaypointTracker, ray_intersection, steering_rays
from swarm_sim.scenario import load_scenario
from swarm_sim.world import reset, step

FOREVER = 10**9


def patrol(scenario, defenders: int, seed: int, ticks: int, world=None):
    """Yield (world before, world after) for ``ticks`` ticks of a swarm patrolling ``scenario``."""
    if world is None:
        world = reset(scenario, defenders, np.random.default_rng(seed), 0.0)
    for _ in range(ticks):
        after = step(world, np.zeros(2), scenario, FOREVER)
        yield world, after
        world = after


def in_cycle_order(found: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``truth`` rotated to start at the true waypoint nearest ``found[0]``."""
    first = int(np.argmin(np.linalg.norm(truth - found[0], axis=1)))
    return np.roll(truth, -first, axis=0)


@pytest.mark.parametrize("name", ["easy", "medium", "hard"])
def test_one_tick_reveals_the_waypoint_the_swarm_steers_to(name):
    scenario = load_scenario(name)
    errors = []
    for before, after in patrol(scenario, 41, 3, 400):
        point, rms = ray_intersection(*steering_rays(before.defender_pos, after.defender_pos, after.defender_vel))
        errors.append(np.hypot(*(point - scenario.waypoint_array[before.waypoint_index])))
        assert rms < 1e-6
    assert max(errors) < 1e-6  # measured: about 1e-10 px


def test_rays_that_fix_no_point_give_none():
    origin = np.array([[0.0, 0.0], [0.0, 5.0]])
    assert ray_intersection(origin[:1], np.array([[1.0, 0.0]])) is None  # one defender
    assert ray_intersection(origin, np.array([[1.0, 0.0], [-1.0, 0.0]])) is None  # parallel
    assert ray_intersection(origin, np.zeros((2, 2))) is None  # no waypoint force at all
    point, rms = ray_intersection(origin, np.array([[1.0, 1.0], [1.0, -1.0]]) / np.sqrt(2))
    np.testing.assert_allclose(point, [2.5, 2.5])
    assert rms == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("name", ["easy", "medium", "hard"])
def test_tracker_finds_the_cycle_and_the_index_of_every_tick(name):
    scenario = load_scenario(name)
    tracker, index, current_right = WaypointTracker(), {}, []
    for before, after in patrol(scenario, 41, 1, 1000):
        if before.tick == 0:
            tracker.observe(before.tick, before.defender_pos, before.defender_vel)
        index[before.tick] = before.waypoint_index
        tracker.observe(after.tick, after.defender_pos, after.defender_vel)
        now = tracker.current(after.defender_pos)
        if now is not None:
            current_right.append(np.allclose(tracker.waypoints[now], scenario.waypoint_array[after.waypoint_index]))
    assert tracker.complete_ and tracker.rejected_ == 0 and tracker.restarts_ == 0
    found = tracker.waypoints
    np.testing.assert_allclose(found, in_cycle_order(found, scenario.waypoint_array), atol=1e-6)
    revealed = [(t, tracker.index_at(t)) for t, _ in tracker.history_]
    assert len(revealed) == tracker.remembered_ticks
    assert all(np.allclose(found[i], scenario.waypoint_array[index[t]]) for t, i in revealed)
    assert len(current_right) > 500 and all(current_right)
    assert tracker.index_at(-5) is None


def test_tracker_starts_over_when_the_route_changes():
    medium, easy = load_scenario("medium"), load_scenario("easy")
    tracker = WaypointTracker()
    last = None
    for _, last in patrol(medium, 41, 2, 600):
        tracker.observe(last.tick, last.defender_pos, last.defender_vel)
    assert tracker.complete_ and len(tracker.waypoints) == 3
    for _, world in patrol(easy, 41, 2, 1200, world=last):  # the swarm now patrols easy's four waypoints
        tracker.observe(world.tick, world.defender_pos, world.defender_vel)
    assert tracker.restarts_ >= 1 and tracker.complete_
    found = tracker.waypoints
    np.testing.assert_allclose(found, in_cycle_order(found, easy.waypoint_array), atol=1e-6)


def test_states_that_do_not_follow_each_other_reveal_nothing():
    scenario = load_scenario("medium")
    tracker = WaypointTracker()
    for _, world in patrol(scenario, 41, 0, 300):
        if world.tick % 2 == 0:  # every other state is lost
            tracker.observe(world.tick, world.defender_pos, world.defender_vel)
    assert tracker.waypoints.shape == (0, 2) and tracker.rejected_ == 0 and tracker.current(world.defender_pos) is None


def test_noisy_observations_are_rejected_and_dss_keeps_to_the_centroid_waypoints():
    """Rays from observations with 0.01 px of noise do not meet: no waypoint is inferred, and the model
    publishes the paper's W~ instead."""
    scenario = load_scenario("hard")
    rng = np.random.default_rng(5)
    model = DSSModel("dss1", observe_ticks=300)
    for _, world in patrol(scenario, 41, 0, 330):
        noisy = world.defender_pos + rng.normal(0.0, 0.01, world.defender_pos.shape)
        model.observe(world.tick, noisy, world.defender_vel)
        model.iterate()
    assert model.tracker.rejected_ > 300 and not model.tracker.complete_
    waypoints, current = model.estimated_waypoints()
    np.testing.assert_array_equal(waypoints, model.waypoints.waypoints_)
    assert 0 <= current < len(waypoints) and model.learner.iteration_ > 0


@pytest.mark.parametrize(("sigma", "found"), [(3e-5, True), (2e-4, False), (1e-3, False)])
def test_noise_gives_the_true_waypoints_or_none(sigma, found):
    """Up to about 3e-5 px of noise on the observed positions and velocities the true waypoints are still
    found; with more, the first lap is never seen whole, and no list is made (never a wrong one)."""
    scenario = load_scenario("medium")
    rng = np.random.default_rng(7)
    tracker = WaypointTracker()
    for _, world in patrol(scenario, 100, 0, 1500):
        noise = rng.normal(0.0, sigma, (2, *world.defender_pos.shape))
        tracker.observe(world.tick, world.defender_pos + noise[0], world.defender_vel + noise[1])
    assert tracker.complete_ == found
    if found:
        waypoints = tracker.waypoints
        np.testing.assert_allclose(waypoints, in_cycle_order(waypoints, scenario.waypoint_array), atol=0.1)
    else:
        assert tracker.rejected_ > 1000 and tracker.waypoints.shape == (0, 2)


def test_a_state_lost_in_the_first_lap_starts_the_list_over():
    scenario = load_scenario("easy")
    tracker, sizes = WaypointTracker(), {}
    for _, world in patrol(scenario, 41, 0, 900):
        if world.tick == 700:
            assert tracker.complete_
        if world.tick not in (100, 701):  # states lost in the first lap and after it is complete
            tracker.observe(world.tick, world.defender_pos, world.defender_vel)
        sizes[world.tick] = len(tracker.waypoints)
    assert sizes[99] >= 1 and sizes[101] == 0
    assert sizes[700] == sizes[702] == 4 and tracker.complete_ and tracker.restarts_ == 0
    np.testing.assert_allclose(tracker.waypoints, in_cycle_order(tracker.waypoints, scenario.waypoint_array), atol=1e-6)
