"""The world core (ARCHITECTURE.md section 5): kernel = numpy oracle, speeds of the original game, patrols,
outcomes and bit-for-bit determinism."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_sim import kernels
from swarm_sim.params import BoidsParams
from swarm_sim.reference import tick_reference
from swarm_sim.scenario import TICKS_PER_SECOND, load_scenario
from swarm_sim.world import Outcome, World, attacker_start, clip_accel, reset, simulate_swarm, step

NO_LIMIT = 10**9


def run(scenario, world, accel, ticks):
    for _ in range(ticks):
        world = step(world, accel, scenario, NO_LIMIT)
    return world


def kernel_tick(world: World, scenario, att_pos, att_vel, att_acc, params=None):
    pos, vel = world.defender_pos[None].copy(), world.defender_vel[None].copy()
    idx = np.array([world.waypoint_index])
    a, av = att_pos[None].copy(), att_vel[None].copy()
    p = (params if params is not None else scenario.boids.as_array())[None]
    kernels.tick_batch(pos, vel, idx, scenario.waypoint_array, p, a, av, att_acc[None], True, 5.0)
    return pos[0], vel[0], idx[0], a[0], av[0]


@pytest.mark.parametrize("scenario_name", ["easy", "medium", "hard"])
@pytest.mark.parametrize("defenders", [2, 37, 150])
def test_kernel_matches_plain_numpy_reference(scenario_name, defenders):
    scenario = load_scenario(scenario_name)
    rng = np.random.default_rng(defenders)
    world = run(scenario, reset(scenario, defenders, rng, 0.0), np.zeros(2), 300)
    params = BoidsParams(separation_radius=41.0, alignment_radius=55.0, cohesion_radius=88.0).as_array()
    for attacker in (world.defender_pos.mean(axis=0) + [15.0, -3.0], np.array([4000.0, 500.0])):
        args = (attacker, np.array([0.7, -0.4]), np.array([0.06, 0.08]))
        ours = kernel_tick(world, scenario, *args, params=params)
        oracle = tick_reference(
            world.defender_pos,
            world.defender_vel,
            world.waypoint_index,
            scenario.waypoint_array,
            params,
            *args,
            True,
            5.0,
        )
        for a, b in zip(ours, oracle, strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


def test_coincident_and_far_apart_defenders_are_handled():
    scenario = load_scenario("hard")
    world = reset(scenario, 50, np.random.default_rng(0), 0.0)  # all 50 on the spawn point
    spread = World(
        0,
        np.array([[0.0, 0.0], [5000.0, 0.0], [5000.0, 20.0], [0.0, 9000.0]]),
        np.zeros((4, 2)),
        np.array([100.0, 100.0]),
        np.zeros(2),
        0,
    )
    for w in (world, spread):
        ours = kernel_tick(w, scenario, w.attacker_pos, w.attacker_vel, np.zeros(2))
        oracle = tick_reference(
            w.defender_pos,
            w.defender_vel,
            w.waypoint_index,
            scenario.waypoint_array,
            scenario.boids.as_array(),
            w.attacker_pos,
            w.attacker_vel,
            np.zeros(2),
            True,
            5.0,
        )
        assert np.all(np.isfinite(ours[0]))
        np.testing.assert_allclose(ours[0], oracle[0], atol=1e-9)


def test_steady_state_speeds_match_the_original_game():
    scenario = load_scenario("medium")
    world = run(scenario, reset(scenario, 60, np.random.default_rng(1), 0.0), np.zeros(2), 600)
    speeds = []
    for _ in range(600):
        nxt = step(world, np.array([-0.1, 0.0]), scenario, NO_LIMIT)
        speeds.append(np.linalg.norm(nxt.defender_pos - world.defender_pos, axis=1).mean())
        world = nxt
    # original code: about 2.08 px per tick (two moves of |v| <= 1.04 per frame)
    assert np.mean(speeds) == pytest.approx(2.08, abs=0.06)
    attacker_step = np.linalg.norm(
        step(world, np.array([-0.1, 0.0]), scenario, NO_LIMIT).attacker_pos - world.attacker_pos
    )
    assert attacker_step == pytest.approx(2.2, abs=1e-9)  # 2 x (1 + 0.1)


@pytest.mark.parametrize("scenario_name", ["easy", "medium", "hard"])
def test_swarm_patrols_every_true_waypoint_over_ten_laps(scenario_name):
    scenario = load_scenario(scenario_name)
    world = reset(scenario, 41, np.random.default_rng(0), 0.0)
    laps, previous, centroids = 0, 0, []
    while laps < 10 and world.tick < 20 * 60 * TICKS_PER_SECOND:
        world = step(world, np.zeros(2), scenario, NO_LIMIT)
        centroids.append(world.defender_pos.mean(axis=0))
        laps += world.waypoint_index == 0 and previous == len(scenario.waypoints) - 1
        previous = world.waypoint_index
    assert laps == 10
    closest = [np.linalg.norm(np.array(centroids) - wp, axis=1).min() for wp in scenario.waypoint_array]
    assert max(closest) < scenario.boids.separation_radius  # the centroid passes over each waypoint


def test_outcomes_capture_first_then_target_then_timeout():
    scenario = load_scenario("hard")
    target = np.array(scenario.target)
    base = World(0, np.array([[0.0, 0.0]]), np.zeros((1, 2)), target + [30.0, 0.0], np.zeros(2), 0)
    reached = run(scenario, base, np.array([-0.1, 0.0]), 40)
    assert reached.outcome is Outcome.REACHED and reached.tick < 40
    assert np.linalg.norm(reached.attacker_pos - target) <= 10.0
    guarded = World(
        0, np.array(scenario.target)[None] + [5.0, 0.0], np.zeros((1, 2)), target + [10.4, 0.0], np.zeros(2), 0
    )
    # the attacker reaches the target in the tick a defender catches it: capture wins
    caught = step(guarded, np.array([-0.5, 0.0]), scenario, NO_LIMIT)
    assert np.linalg.norm(caught.attacker_pos - target) <= 10.0
    assert caught.outcome is Outcome.CAPTURED
    far = World(0, np.zeros((0, 2)), np.zeros((0, 2)), target + [3500.0, 0.0], np.zeros(2), 0)
    timed = run(scenario, far, np.zeros(2), 3)
    assert step(far, np.zeros(2), scenario, 1).outcome is Outcome.TIMEOUT and timed.outcome is None
    assert step(reached, np.zeros(2), scenario, NO_LIMIT) is reached  # a finished world stays finished


def test_same_seed_same_trajectory_bit_for_bit():
    scenario = load_scenario("easy")

    def trajectory(seed):
        world = reset(scenario, 120, np.random.default_rng(seed))
        out = []
        for t in range(400):
            world = step(world, np.array([np.cos(t / 50), np.sin(t / 50)]) * 0.1, scenario, NO_LIMIT)
            out.append(np.concatenate([world.defender_pos.ravel(), world.attacker_pos]))
        return np.array(out)

    a, b, c = trajectory(7), trajectory(7), trajectory(8)
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, c)


def test_attacker_starts_3500_px_away_on_the_right_hand_side():
    scenario = load_scenario("medium")
    for seed in range(20):
        world = reset(scenario, 5, np.random.default_rng(seed))
        offset = world.attacker_pos - np.array(scenario.target)
        assert np.linalg.norm(offset) == pytest.approx(3500.0)
        assert offset[0] > 0
        assert np.array_equal(world.attacker_vel, np.zeros(2))
    np.testing.assert_allclose(attacker_start(scenario, 90.0), [550.0, 4000.0])


def test_commands_are_clipped_and_non_finite_ones_ignored():
    np.testing.assert_allclose(clip_accel(np.array([3.0, 4.0]), 0.5), [0.3, 0.4])
    np.testing.assert_array_equal(clip_accel(np.array([0.03, 0.04]), 0.5), [0.03, 0.04])
    np.testing.assert_array_equal(clip_accel(np.array([np.nan, 1.0]), 0.5), [0.0, 0.0])


def test_simulate_swarm_batches_parameter_sets_like_single_worlds():
    scenario = load_scenario("medium")
    world = run(scenario, reset(scenario, 30, np.random.default_rng(2), 0.0), np.zeros(2), 200)
    params = np.array([BoidsParams(separation_radius=r).as_array() for r in (20.0, 30.0, 55.0)])
    batch = simulate_swarm(
        world.defender_pos, world.defender_vel, world.waypoint_index, scenario.waypoint_array, params, 25
    )
    assert batch.shape == (25, 3, 30, 2)
    for b in range(3):
        single = simulate_swarm(
            world.defender_pos, world.defender_vel, world.waypoint_index, scenario.waypoint_array, params[b], 25
        )
        np.testing.assert_array_equal(batch[:, b], single[:, 0])
    assert not np.allclose(batch[-1, 0], batch[-1, 2])
