"""Monte Carlo planning (paper 3.3, 4.1) with HAS ellipses and DSS rollouts, and the naive baseline."""

from __future__ import annotations

import math

import numpy as np
import pytest

from attacker_planner.kinematics import rollout_paths, sample_actions
from attacker_planner.montecarlo import MonteCarloPlanner, defender_collisions, ellipse_collisions
from attacker_planner.naive import flee_accel, naive_accel
from swarm_sim.scenario import load_scenario
from swarm_sim.world import World, reset, simulate_swarm, step

TARGET = np.array([550.0, 500.0])


def test_actions_have_the_papers_magnitude_and_rollouts_the_real_kinematics():
    actions = sample_actions(np.random.default_rng(0), 300, 0.1)
    np.testing.assert_allclose(np.linalg.norm(actions, axis=1), 0.1)
    paths = rollout_paths(np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([[0.1, 0.0]]), 3, 1.0)
    # per tick: x += v, v = limit(v, 1) + u, x += v  ->  2.1, 2.2, 2.2 px
    np.testing.assert_allclose(paths[:, 0, 0], [2.1, 4.3, 6.5])


def test_with_no_defenders_it_heads_straight_for_the_target():
    planner = MonteCarloPlanner(np.random.default_rng(3))
    start = TARGET + [900.0, 300.0]
    plan = planner.plan_dss(start, np.zeros(2), TARGET, 10.0, np.zeros((800, 0, 2)), 6.0)
    direction = (TARGET - start) / np.linalg.norm(TARGET - start)
    assert plan.reward > -25.0  # passes the target within 300 sampled directions' resolution, within h
    assert math.degrees(math.acos(np.dot(plan.action, direction) / 0.1)) < 3.0
    far = planner.plan_dss(TARGET + [3500.0, 0.0], np.zeros(2), TARGET, 10.0, np.zeros((800, 0, 2)), 6.0)
    assert far.reward < 0 and far.action[0] < -0.099  # not reachable: the action that gets closest


def test_has_plan_never_enters_the_predicted_ellipse():
    planner = MonteCarloPlanner(np.random.default_rng(1))
    start = TARGET + [400.0, 0.0]
    # an ellipse on the straight line to the target, moving nowhere
    ellipses = np.tile([750.0, 500.0, 60.0, 60.0, 0.0], (800, 1))
    plan = planner.plan_has(start, np.zeros(2), TARGET, 10.0, ellipses)
    assert np.isfinite(plan.reward)
    path = rollout_paths(start, np.zeros(2), plan.action[None], 800, 1.0)
    reach = np.argmax(np.linalg.norm(path[:, 0] - TARGET, axis=1) <= 10.0) or 800
    assert not ellipse_collisions(path[:reach], ellipses[:reach]).any()
    assert np.isneginf(plan.rewards).any()  # some rollouts did hit it


def test_dss_plan_never_collides_with_the_simulated_swarm():
    scenario = load_scenario("hard")
    world = reset(scenario, 120, np.random.default_rng(0), 0.0)
    for _ in range(800):
        world = step(world, np.zeros(2), scenario, 10**9)
    defenders = simulate_swarm(
        world.defender_pos, world.defender_vel, world.waypoint_index, scenario.waypoint_array, scenario.boids, 800
    )[:, 0]
    start = TARGET + [200.0, 40.0]  # outside the swarm, which lies between it and the target
    plan = MonteCarloPlanner(np.random.default_rng(2)).plan_dss(start, np.zeros(2), TARGET, 10.0, defenders, 6.0)
    assert np.isfinite(plan.reward)
    path = rollout_paths(start, np.zeros(2), plan.action[None], 800, 1.0)
    reach = np.argmax(np.linalg.norm(path[:, 0] - TARGET, axis=1) <= 10.0) or 800
    assert not defender_collisions(path[:reach], defenders[:reach], 6.0).any()
    assert np.isneginf(plan.rewards).any()  # some rollouts did hit the swarm


def test_pruned_collision_check_equals_brute_force():
    rng = np.random.default_rng(5)
    paths = rng.uniform(0, 200, (50, 40, 2))
    defenders = rng.uniform(50, 150, (50, 30, 2))
    brute = (np.linalg.norm(paths[:, :, None, :] - defenders[:, None, :, :], axis=3) < 6.0).any(axis=2)
    np.testing.assert_array_equal(defender_collisions(paths, defenders, 6.0), brute)
    sparse = defenders * 40.0  # a sparse swarm takes the box-check path
    brute = (np.linalg.norm(paths[:, :, None, :] - sparse[:, None, :, :], axis=3) < 6.0).any(axis=2)
    np.testing.assert_array_equal(defender_collisions(paths, sparse, 6.0), brute)


def test_naive_reaches_the_target_of_an_empty_world_in_the_expected_ticks():
    scenario = load_scenario("medium")
    world = World(0, np.zeros((0, 2)), np.zeros((0, 2)), TARGET + [3500.0, 0.0], np.zeros(2), 0)
    while world.outcome is None:
        world = step(world, naive_accel(world.attacker_pos, TARGET, world.defender_pos), scenario, 10**6)
    # 3490 px: 0.5 px, then 1.5 + 1.5·... ; steady 3 px per tick (limit(v, 1) + 0.5, twice per tick)
    assert world.outcome == "reached"
    assert world.tick == pytest.approx(3490 / 3.0, abs=2)


def test_naive_is_repelled_by_near_defenders_only():
    pos = TARGET + [100.0, 0.0]
    free = naive_accel(pos, TARGET, np.array([[0.0, 0.0]]))
    np.testing.assert_allclose(free, [-0.5, 0.0])
    near = naive_accel(pos, TARGET, np.array([pos + [-10.0, 0.0]]))
    np.testing.assert_allclose(near, [-0.5 + 2.0 / 10.0, 0.0])


def test_naive_flee_replaces_attraction_by_flight_from_the_nearest_defender():
    pos = TARGET + [100.0, 0.0]
    np.testing.assert_allclose(flee_accel(pos, TARGET, np.array([[0.0, 0.0]])), [-0.1, 0.0])
    defenders = np.array([pos + [0.0, 25.0], pos + [-10.0, 0.0], pos + [40.0, 0.0]])
    np.testing.assert_allclose(flee_accel(pos, TARGET, defenders), [0.5, 0.0])  # away from the one 10 px west


def test_swarm_forecast_is_extended_and_re_anchored_a_chunk_at_a_time():
    from attacker_planner.swarm_forecast import SwarmForecast

    scenario = load_scenario("medium")
    world = reset(scenario, 40, np.random.default_rng(0), 0.0)
    for _ in range(300):
        world = step(world, np.zeros(2), scenario, 10**9)
    params = scenario.boids.as_array()
    wps = scenario.waypoint_array
    forecast = SwarmForecast(horizon=100, reanchor_ticks=30, max_age_ticks=90, chunk=40)
    first = forecast.positions(world.tick, world.defender_pos, world.defender_vel, world.waypoint_index, wps, params)
    direct = simulate_swarm(world.defender_pos, world.defender_vel, world.waypoint_index, wps, params, 200)[:, 0]
    np.testing.assert_array_equal(first, direct[:100])
    later = forecast.positions(
        world.tick + 20, world.defender_pos, world.defender_vel, world.waypoint_index, wps, params + 0.1
    )  # same swarm within tolerance: extended, not redone
    np.testing.assert_array_equal(later, direct[20:120])
    # from age 30 on, a run anchored on the state given then is built 40 ticks per call, then swapped in
    anchor = step(world, np.zeros(2), scenario, 10**9)
    outputs = [
        forecast.positions(
            world.tick + 30 + 2 * k, anchor.defender_pos, anchor.defender_vel, anchor.waypoint_index, wps, params
        )
        for k in range(3)
    ]
    np.testing.assert_array_equal(outputs[0], direct[30:130])  # still the old run while the new one grows
    fresh = simulate_swarm(anchor.defender_pos, anchor.defender_vel, anchor.waypoint_index, wps, params, 110)[:, 0]
    np.testing.assert_array_equal(outputs[2], fresh[4:104])  # the new run, anchored at tick + 30
    assert forecast.full_simulations_ == 1
    forecast.positions(world.tick + 200, world.defender_pos, world.defender_vel, world.waypoint_index, wps, params)
    assert forecast.full_simulations_ == 2  # too old: redone at once


def test_an_anytime_forecast_builds_a_new_estimate_at_most_a_given_number_of_ticks_a_call():
    """With ``most`` neither a new estimate nor age redoes the horizon at once: the forecast in use, on the
    estimate it was started on, serves until the one on the new estimate is built ``most`` ticks a call; its
    buffer makes room by dropping the ticks already past, and what it gives is the same simulation."""
    from attacker_planner.swarm_forecast import SwarmForecast

    scenario = load_scenario("medium")
    world = reset(scenario, 30, np.random.default_rng(2), 0.0)
    for _ in range(200):
        world = step(world, np.zeros(2), scenario, 10**9)
    params, wps = scenario.boids.as_array(), scenario.waypoint_array
    state = (world.defender_pos, world.defender_vel, world.waypoint_index)
    forecast = SwarmForecast(horizon=50, reanchor_ticks=10, max_age_ticks=40, chunk=40)
    old = simulate_swarm(*state, wps, params, 400)[:, 0]
    forecast.positions(world.tick, *state, wps, params, most=7)
    changed = params.copy()
    changed[0] += 5.0  # a new estimate, far beyond the tolerance
    new = simulate_swarm(*state, wps, changed, 400)[:, 0]
    got, built = [], []
    for k in range(1, 12):
        got.append(forecast.positions(world.tick + k, *state, wps, changed, most=7))
        built.append(forecast.pending_.ticks if forecast.pending_ is not None else None)
    assert forecast.full_simulations_ == 1
    assert built[:3] == [7, 14, 21]
    np.testing.assert_array_equal(got[0], old[1:51])  # the old estimate's forecast while the new one is built
    swapped = next(k for k, ticks in enumerate(built) if ticks is None)  # 7 a call reaches the 50 + k needed
    assert swapped == 8
    np.testing.assert_array_equal(got[swapped], new[8:58])  # anchored at tick + 1 on the new estimate
    # far past max_age_ticks, kept and extended (the buffer dropping what is past), never redone at once
    for k in range(12, 300):
        out = forecast.positions(world.tick + k, *state, wps, changed, most=0)
    assert forecast.full_simulations_ == 1
    np.testing.assert_allclose(out, new[298:348], atol=1e-9)
    unbounded = SwarmForecast(horizon=50, reanchor_ticks=10, max_age_ticks=40, chunk=40)
    unbounded.positions(world.tick, *state, wps, params)
    unbounded.positions(world.tick + 1, *state, wps, changed)
    assert unbounded.full_simulations_ == 2  # without ``most``, a new estimate is redone at once, as before


def test_a_new_track_count_re_anchors_the_forecast_a_chunk_at_a_time_not_at_once():
    """Sensing mode: the tracks' count changes from frame to frame; only the near forecast (exact_count) is
    redone at once, the long one keeps the defenders it has until a run on the new tracks is built."""
    from attacker_planner.swarm_forecast import SwarmForecast

    scenario = load_scenario("medium")
    world = reset(scenario, 40, np.random.default_rng(1), 0.0)
    for _ in range(200):
        world = step(world, np.zeros(2), scenario, 10**9)
    params, wps = scenario.boids.as_array(), scenario.waypoint_array
    lenient = SwarmForecast(horizon=100, reanchor_ticks=60, chunk=40)
    strict = SwarmForecast(horizon=100, reanchor_ticks=60, chunk=40, exact_count=True)
    for forecast in (lenient, strict):
        forecast.positions(world.tick, world.defender_pos, world.defender_vel, world.waypoint_index, wps, params)
    fewer_pos, fewer_vel = world.defender_pos[:-3], world.defender_vel[:-3]
    shapes = [
        lenient.positions(world.tick + k, fewer_pos, fewer_vel, world.waypoint_index, wps, params).shape
        for k in (1, 2, 3)
    ]
    assert shapes == [(100, 40, 2), (100, 40, 2), (100, 37, 2)]  # swapped in once 103 ticks are built
    assert lenient.full_simulations_ == 1
    assert strict.positions(world.tick + 1, fewer_pos, fewer_vel, 0, wps, params).shape == (100, 37, 2)
    assert strict.full_simulations_ == 2
    none = lenient.positions(world.tick + 4, fewer_pos[:0], fewer_vel[:0], 0, wps, params)
    assert none.shape == (100, 37, 2)  # no tracks now: the last forecast holds while a new one is built
    lenient.positions(world.tick + 30, fewer_pos[:0], fewer_vel[:0], 0, wps, params)
    lenient.positions(world.tick + 31, fewer_pos[:0], fewer_vel[:0], 0, wps, params)
    again = lenient.positions(world.tick + 32, fewer_pos, fewer_vel, 0, wps, params)
    assert again.shape == (100, 37, 2) and lenient.full_simulations_ == 1  # a run of none is not swapped in
    empty = SwarmForecast(horizon=100)
    empty.positions(world.tick, fewer_pos[:0], fewer_vel[:0], 0, wps, params)
    assert empty.positions(world.tick + 1, fewer_pos, fewer_vel, 0, wps, params).shape == (100, 37, 2)
    assert empty.full_simulations_ == 2  # from a forecast of none to tracks: redone at once


def test_forecast_parts_of_different_counts_are_joined_without_changing_a_clearance():
    from attacker_planner.clearance import clearance, swarm_grids
    from attacker_planner.sequence_models import joined

    rng = np.random.default_rng(0)
    first, then = rng.uniform(0, 100, (5, 4, 2)), rng.uniform(0, 100, (7, 6, 2))
    both = joined(first, then)
    assert both.shape == (12, 6, 2)
    paths = rng.uniform(0, 100, (12, 9, 2))
    got = clearance(paths, swarm_grids(both, 80.0))
    nearest = [
        np.linalg.norm(paths[t][:, None] - (first[t] if t < 5 else then[t - 5])[None], axis=2).min(axis=1)
        for t in range(12)
    ]
    np.testing.assert_allclose(got, np.minimum(np.array(nearest), 80.0))


def test_inside_the_predicted_swarm_the_shortest_way_out_wins():
    planner = MonteCarloPlanner(np.random.default_rng(4), horizon=200)
    start = TARGET + [300.0, 0.0]
    # the attacker sits inside the left edge of a wide ellipse: every rollout collides, leftwards ones least
    ellipses = np.tile([start[0] + 95.0, start[1], 100.0, 100.0, 0.0], (200, 1))
    plan = planner.plan_has(start, np.zeros(2), TARGET, 10.0, ellipses)
    assert np.isneginf(plan.rewards).all()
    assert plan.action[0] < -0.09  # heads out of the ellipse the shortest way
