"""The sequence planner (search:=cem): its kinematics, clearance, forecast audit, interaction-aware forecast,
and a world where the straight line is blocked for a while and a gap comes later."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from attacker_planner.audit import ForecastAudit, defender_error, ellipse_error, per_axis_sigma, radial_quantile
from attacker_planner.clearance import clearance, swarm_grids
from attacker_planner.montecarlo import MonteCarloPlanner
from attacker_planner.plan_cost import DefenderHazard, departure, expected_captures, time_to_go
from attacker_planner.sequence import Candidate, SequencePlanner
from attacker_planner.sequence_models import (
    BASE_SIGMA,
    ConstantVelocity,
    DSSSequence,
    HASSequence,
    interaction_forecast,
    tracks_sigma,
    under,
)
from attacker_planner.swarm_forecast import SwarmForecast
from attacker_planner.tracking import segment_ends, track_commands
from swarm_msgs_py.convert import WorldArrays
from swarm_sim.scenario import load_scenario
from swarm_sim.world import Outcome, World, reset, simulate_swarm, step

TARGET = np.array([550.0, 500.0])


def arrays(world: World, scenario) -> WorldArrays:
    return WorldArrays(
        world.tick,
        0,
        world.defender_pos,
        world.defender_vel,
        world.attacker_pos,
        world.attacker_vel,
        np.array(scenario.target),
        scenario.target_radius,
        scenario.capture_radius,
    )


def test_tracked_commands_move_the_attacker_as_the_world_does():
    scenario = replace(load_scenario("medium"), max_accel=0.1, waypoints=((0.0, 0.0),), spawn=(0.0, 0.0))
    world = replace(reset(scenario, 0, np.random.default_rng(0), 0.0), attacker_vel=np.array([0.4, -0.2]))
    commands = np.array([[[1.1, 0.0], [0.0, 0.0], [-0.3, 0.9]]])
    paths, accels = track_commands(
        world.attacker_pos, world.attacker_vel, commands, segment_ends((20, 30, 25)), 1.0, 0.1
    )
    assert np.all(np.linalg.norm(accels[:, 0], axis=1) <= 0.1 + 1e-12)
    for t in range(75):
        world = step(world, accels[t, 0], scenario, 10**9)
        np.testing.assert_allclose(world.attacker_pos, paths[t, 0], atol=1e-9)
    # a zero command brakes to a standstill and holds the point
    np.testing.assert_allclose(paths[49, 0], paths[45, 0], atol=1e-12)


def test_clearance_is_the_capped_distance_to_the_nearest_defender_of_each_tick():
    rng = np.random.default_rng(4)
    defenders = rng.uniform(0.0, 400.0, (30, 50, 2))
    defenders[7] = rng.uniform(0.0, 4000.0, (50, 2))  # a spread-out tick: coarser cells
    defenders[3] = rng.normal(200.0, 12.0, (50, 2))  # a dense swarm: the ring search stops early
    paths = rng.uniform(-50.0, 450.0, (30, 64, 2))
    got = clearance(paths, swarm_grids(defenders, 60.0))
    brute = np.linalg.norm(paths[:, :, None] - defenders[:, None], axis=3).min(axis=2)
    np.testing.assert_allclose(got, np.minimum(brute, 60.0))
    caps = np.linspace(20.0, 300.0, len(defenders))  # a cap per tick
    got = clearance(paths, swarm_grids(defenders, caps))
    np.testing.assert_allclose(got, np.minimum(brute, caps[:, None]))


def test_a_wide_forecast_error_still_prices_staying_near_the_swarm_above_fleeing_it():
    # σ 100 px: a plan 90 px from the forecast swarm and one 400 px from it differ in risk (an 80 px cap
    # read both at 80 px and priced them alike)
    swarm = np.zeros((40, 1, 2))
    hazard = DefenderHazard(swarm, np.full(40, 100.0), 6.0)
    paths = np.zeros((40, 2, 2))
    paths[:, 0, 0], paths[:, 1, 0] = 90.0, 400.0
    near, far = hazard(paths).sum(axis=0)
    assert near > 3.0 * far > 0.0
    assert hazard.clearance(paths)[:, 1].min() == pytest.approx(400.0)


def test_time_to_go_counts_the_reach_tick_or_the_distance_left():
    paths = np.zeros((10, 2, 2))
    paths[:, 0] = TARGET + [[30.0 - 3.0 * t, 0.0] for t in range(10)]
    paths[:, 1] = TARGET + [100.0, 0.0]
    ticks, reach = time_to_go(paths, TARGET, 8.0)
    assert reach[0] == 8 and ticks[0] == 9.0  # 30 - 3t <= 8 from t = 8
    assert reach[1] == 10 and ticks[1] == pytest.approx(10 + 100.0 / 2.2)


def test_a_short_close_pass_counts_at_least_as_its_likeliest_tick():
    hazard = np.zeros((40, 3))
    hazard[10:13, 0] = 2.0  # a sharp pass of 3 ticks, fewer than an encounter's 10
    hazard[:, 1] = 0.1  # a long, faint one: the sum over encounters counts
    hazard[30:, 2] = 5.0  # after the target: not counted
    got = expected_captures(hazard, np.array([39, 39, 20]), 1.0, encounter_ticks=10.0)
    np.testing.assert_allclose(got, [2.0, 0.4, 0.0])


def test_holding_first_does_not_make_the_same_dash_cheaper():
    start = TARGET + [200.0, 0.0]
    dash = start - np.arange(100)[:, None] * [2.0, 0.0]  # closes in from its first tick
    paths = np.zeros((150, 3, 2))
    paths[:100, 0], paths[100:, 0] = dash, dash[-1]
    paths[:50, 1], paths[50:, 1] = start, dash[:100]  # holds 50 ticks, then the same dash
    paths[:, 2] = start + np.arange(150)[:, None] * [1.0, 0.0]  # goes away: never departs
    np.testing.assert_array_equal(departure(paths, TARGET, 200.0, 5.0), [3, 53, 150])
    hazard = np.zeros((150, 2))
    hazard[60:70, 0] = hazard[110:120, 1] = 1.0  # the dash meets the swarm 60 ticks after it sets off
    reach = np.array([149, 149])
    plain = expected_captures(hazard, reach, 0.99, 10.0)
    assert plain[1] < 0.7 * plain[0]  # counted from the first tick, waiting made the dash 40 % cheaper
    start_ticks = departure(paths[:, :2], TARGET, 200.0, 5.0)
    counted = expected_captures(hazard, reach, 0.99, 10.0, start_ticks)
    assert counted[1] == pytest.approx(counted[0])
    np.testing.assert_allclose(expected_captures(hazard, reach, 0.99, 10.0, np.zeros(2, int)), plain)


def test_audit_measures_the_error_by_lag_and_interpolates_a_growing_margin():
    audit = ForecastAudit(defender_error, lags=(10, 30), every=5, smoothing=1.0)
    truth = np.zeros((40, 20, 2))
    truth[:] = np.random.default_rng(0).uniform(0.0, 300.0, (20, 2))
    forecast = truth + np.arange(1, 41)[:, None, None] * np.array([0.1, 0.0])  # 0.1 px more per tick
    audit.record(100, forecast)
    for tick in range(101, 141):
        audit.observe(tick, truth[tick - 101])
    assert audit.error_[10] == pytest.approx(1.0) and audit.error_[30] == pytest.approx(3.0)
    margin = audit.margin(40)
    assert margin[9] == pytest.approx(1.0) and margin[19] == pytest.approx(2.0) and np.all(np.diff(margin) >= 0)
    # HAS: how far observed defenders lie outside the forecast ellipse
    assert ellipse_error(
        np.array([0.0, 0.0, 10.0, 5.0, 0.0]), np.array([[15.0, 0.0], [0.0, 2.0]]), 1.0
    ) == pytest.approx(5.0)


def lattice(side: int) -> np.ndarray:
    """side² defenders 100 px apart (a grid from the origin), so that each one's nearest forecast is its own."""
    return np.stack(np.meshgrid(np.arange(side), np.arange(side)), axis=-1).reshape(-1, 2) * 100.0


def test_the_defender_error_reads_as_the_per_axis_sigma_of_a_gaussian_error():
    """Defenders off their forecast by an isotropic Gaussian of 3 px per axis, far apart so that each one's
    nearest forecast is its own: the 90th percentile distance is 2.15 times that, and per_axis_sigma gives
    back 3 px."""
    rng = np.random.default_rng(0)
    forecast = lattice(100)
    error = defender_error(forecast, forecast + rng.normal(0.0, 3.0, forecast.shape))
    assert error == pytest.approx(2.146 * 3.0, rel=0.03)
    assert per_axis_sigma(np.array([error]))[0] == pytest.approx(3.0, rel=0.03)


def test_radial_quantile_is_the_distance_quantile_of_a_per_axis_sigma():
    rng = np.random.default_rng(1)
    distances = np.hypot(*rng.normal(0.0, 2.0, (2, 200_000)))
    assert radial_quantile(2.0) == pytest.approx(np.quantile(distances, 0.9), rel=0.01)
    assert per_axis_sigma(radial_quantile(2.0)) == pytest.approx(2.0)


def test_the_tracks_own_error_is_put_under_the_measured_forecast_error():
    """Sensing mode: a forecast's error is measured from nothing at lookahead 0, but a track is off already
    there; the simulator's exact states add nothing."""
    exact = WorldArrays(0, 0, np.zeros((3, 2)), np.zeros((3, 2)), np.zeros(2), np.zeros(2), np.ones(2), 10.0, 6.0)
    assert tracks_sigma(exact) == 0.0
    tracked = exact._replace(position_sigma=np.array([1.0, 2.0, 9.0]))
    assert tracks_sigma(tracked) == 2.0  # the typical track's, not the one coasting unseen
    assert tracks_sigma(exact._replace(position_sigma=np.zeros(0))) == 0.0
    np.testing.assert_allclose(under(np.array([0.0, 4.0]), 3.0), [3.0, 5.0])


def test_the_interaction_forecast_predicts_the_pull_towards_the_attacker_better():
    """Defenders see the attacker on its own path: the real swarm's reaction, in px after k ticks, for the
    defenders that come within r_c of the attacker, on a DSS estimate 1 % off the truth, over six passes
    through the swarm: on every pass the error is lower with the attacker seen at 10 and 20 ticks, and the
    median ratio (aware / blind) is below 0.9 at 10, 20, 40 and 60 ticks. No capture ends a pass (capture
    radius 0). One pass is not the measure: which defender comes within a few px of the attacker is chaotic,
    it depends on the last bit of the floating point, which differs between CPUs (the pass of seed 1, once
    the whole test, has a ratio of 0.92 at 40 ticks on an AMD EPYC and passed below 0.9 elsewhere)."""
    scenario = replace(load_scenario("hard"), capture_radius=0.0)
    learned = scenario.boids.with_values(separation_radius=30.3).as_array()
    accels = np.tile([[-0.1, 0.03]], (60, 1, 1))  # through the swarm
    ratios = []
    for seed in range(6):
        start = reset(scenario, 80, np.random.default_rng(seed), 0.0)
        for _ in range(600):
            start = step(start, np.zeros(2), scenario, 10**9)
        attacker_pos, attacker_vel = start.defender_pos.mean(axis=0) + [90.0, 0.0], np.array([-1.0, 0.0])
        world, truth, path = replace(start, attacker_pos=attacker_pos, attacker_vel=attacker_vel), [], []
        for t in range(60):
            world = step(world, accels[t, 0], scenario, 10**9)
            truth.append(world.defender_pos)
            path.append(world.attacker_pos)
        truth, path = np.array(truth), np.array(path)
        assert world.outcome is None
        near = (np.linalg.norm(truth - path[:, None], axis=2) < 70.0).any(axis=0)
        assert near.sum() >= 10
        args = (start.defender_pos, start.defender_vel, start.waypoint_index, scenario.waypoint_array)
        aware = interaction_forecast(*args, learned, attacker_pos, attacker_vel, accels)[:, 0]
        blind = simulate_swarm(*args, learned, 60)[:, 0]
        ratios.append(
            [
                np.linalg.norm(aware[k - 1] - truth[k - 1], axis=1)[near].mean()
                / np.linalg.norm(blind[k - 1] - truth[k - 1], axis=1)[near].mean()
                for k in (10, 20, 40, 60)
            ]
        )
        assert max(ratios[-1][:2]) < 1.0, (seed, ratios[-1])
        # with the true parameters it is the world itself
        exact = interaction_forecast(*args, scenario.boids.as_array(), attacker_pos, attacker_vel, accels)
        np.testing.assert_allclose(exact[:, 0], truth, atol=1e-9)
    assert (np.median(ratios, axis=0) < 0.9).all(), ratios


def test_the_local_re_scoring_simulates_the_attackers_neighbourhood_and_keeps_the_rest_forecast():
    """Two groups 1000 px apart, the waypoint far from both: the re-scoring of a path through the first
    simulates only its members (``local_radius``) and counts the second at its forecast positions; as the
    groups cannot feel each other, that is exactly the re-scoring of the whole swarm."""
    scenario = replace(load_scenario("medium"), waypoints=((1000.0, 4000.0),))
    rng = np.random.default_rng(3)
    groups = [centre + rng.uniform(-40.0, 40.0, (12, 2)) for centre in ([500.0, 500.0], [1500.0, 500.0])]
    pos, vel = np.concatenate(groups), np.zeros((24, 2))
    params, wps = scenario.boids.as_array(), scenario.waypoint_array
    forecast = simulate_swarm(pos, vel, 0, wps, params, 90)[:, 0]
    accels = np.tile([-0.1, 0.0], (90, 1))
    attacker_pos, attacker_vel = np.array([600.0, 500.0]), np.array([-1.0, 0.0])
    path, _ = track_commands(attacker_pos, attacker_vel, np.tile([-1.1, 0.0], (1, 1, 1)), np.array([90]), 1.0, 0.1)
    path = path[:, 0]

    def resimulate(a: np.ndarray, members: np.ndarray | None = None) -> np.ndarray:
        return interaction_forecast(pos, vel, 0, wps, params, attacker_pos, attacker_vel, a, 5.0, members)

    def hazard(local_radius):
        return DefenderHazard(
            forecast, np.ones(90), 6.0, interaction=resimulate, local_radius=local_radius, defenders=24
        )

    local, whole = hazard(220.0), hazard(None)
    members = local.neighbourhood(path, 60)
    np.testing.assert_array_equal(members, np.arange(12))
    np.testing.assert_array_equal(whole.neighbourhood(path, 60), np.arange(24))
    got = local.rescore(path, accels, members, None, 60)
    want = whole.rescore(path, accels, np.arange(24), None, 60)
    assert got[2] == want[2] == 60
    np.testing.assert_allclose(got[1], want[1], atol=1e-9)
    assert got[1][:60].min() < 30.0  # the path runs through the first group
    # the second group still counts where it is the nearest: a path past it, re-scored on the first group
    beside = np.tile([1450.0, 500.0], (90, 1))
    clear = local.rescore(beside, np.zeros((90, 2)), np.arange(12), None, 60)[1]
    nearest = np.linalg.norm(forecast[:60, 12:] - beside[:60, None], axis=2).min(axis=1)
    np.testing.assert_allclose(clear[:60], np.minimum(nearest, local.caps_[:60]), atol=1e-9)


def _gap_scenario():
    """The swarm patrols across the straight line from the attacker to the target (x = 760, y 380 -> 620)."""
    return replace(
        load_scenario("medium"),
        name="gap",
        waypoints=((760.0, 380.0), (760.0, 620.0)),
        spawn=(760.0, 380.0),
        attacker_distance=420.0,
        max_accel=0.1,
    )


def _gap_episode(search: str, seed: int, start: int) -> Outcome | None:
    scenario = _gap_scenario()
    world = reset(scenario, 40, np.random.default_rng(seed), 0.0)
    for _ in range(start):
        world = step(world, np.zeros(2), scenario, 10**9)
    params, waypoints = scenario.boids.as_array(), scenario.waypoint_array
    sequence = DSSSequence(SequencePlanner(np.random.default_rng(seed), max_rounds=4))
    paper, forecast = MonteCarloPlanner(np.random.default_rng(seed)), SwarmForecast(800)
    end = world.tick + 1500
    while world.outcome is None and world.tick < end:
        if search == "cem":
            sequence.observe(world.tick, world.defender_pos, world.defender_vel)
            plan = sequence.plan(arrays(world, scenario), _estimate(scenario, waypoints, world.waypoint_index), None)
            action = plan.action
        else:
            swarm = forecast.positions(
                world.tick, world.defender_pos, world.defender_vel, world.waypoint_index, waypoints, params
            )
            action = paper.plan_dss(
                world.attacker_pos, world.attacker_vel, scenario.target, scenario.target_radius, swarm, 6.0
            ).action
        world = step(world, action, scenario, 10**9)
    return world.outcome


@pytest.mark.slow
def test_it_waits_for_the_gap_where_the_papers_planner_is_caught():
    """The swarm crosses the straight line while the attacker approaches: the constant-action planner drives
    into it in some of these worlds, the sequence planner waits and gets through in all of them."""
    cases = [(seed, start) for start in (300, 400) for seed in range(3)]
    cem = [_gap_episode("cem", seed, start) for seed, start in cases]
    paper = [_gap_episode("paper", seed, start) for seed, start in cases]
    assert cem == [Outcome.REACHED] * len(cases), cem
    assert paper.count(Outcome.CAPTURED) >= 2, paper


def test_a_way_round_a_wall_on_the_straight_line_is_found_in_one_round():
    """A static wall of defenders across the straight line, 80 px wide, 100 px short of the target: in the
    first round the families that go round to the target from another side reach it well clear of the wall;
    without them (``detour_angles=()``) the round's best plan does not reach the target."""
    attacker = np.array([800.0, 500.0])
    wall = np.stack([np.full(21, 650.0), np.linspace(460.0, 540.0, 21)], axis=1)
    for detour in ((45.0, -45.0, 90.0, -90.0, 135.0, -135.0), ()):
        for seed in range(3):
            planner = SequencePlanner(np.random.default_rng(seed), max_rounds=1, detour_angles=detour)
            hazard = DefenderHazard(np.tile(wall, (planner.horizon, 1, 1)), np.full(planner.horizon, 2.0), 6.0)
            plan = planner.plan(0, attacker, np.zeros(2), TARGET, 10.0, hazard)
            if detour:
                assert plan.ticks_to_target is not None and plan.clearance > 30.0, plan
            else:
                assert plan.ticks_to_target is None, plan


def test_waiting_is_priced_as_the_cheapest_stopping_rule_on_the_openings_seen():
    """A plan that waits costs what waiting has cost in this run: with a cheap opening (excess 10 ticks) one
    cycle in 300 and dear ones (500) otherwise, the best rule waits for the cheap one, 150 ticks on average;
    where every opening costs the same, waiting gains nothing and costs that excess; nothing before openings
    of half the window have been seen, and openings older than the window are forgotten."""
    planner = SequencePlanner(np.random.default_rng(0), patience_ticks=900)
    planner.openings_.extend((t, 10.0 if t % 300 == 0 else 500.0) for t in range(400))
    assert planner.later(400) == 0.0
    planner.openings_.extend((t, 10.0 if t % 300 == 0 else 500.0) for t in range(400, 900))
    assert planner.later(900) == pytest.approx(150.0 + 10.0, abs=1.0)
    assert planner.later(2000) == 0.0
    planner.openings_.extend((t, 80.0) for t in range(900))
    assert planner.later_cost() == pytest.approx(80.0)


def test_the_search_is_anytime_and_warm_started():
    scenario = _gap_scenario()
    world = reset(scenario, 20, np.random.default_rng(0), 0.0)
    planner = SequencePlanner(np.random.default_rng(0), max_rounds=100, budget_s=0.05)
    sequence = DSSSequence(planner)
    clock_values = iter(np.arange(0.0, 10.0, 0.01))  # 10 ms per reading: the budget allows a few rounds
    plan = sequence.plan(
        arrays(world, scenario), _estimate(scenario, scenario.waypoint_array, 0), lambda: next(clock_values)
    )
    assert 1 <= plan.rounds <= 6 and plan.candidates > planner.samples
    assert np.linalg.norm(plan.action) <= 0.1 + 1e-12
    # the next cycle starts from this plan, shifted by the ticks that passed
    np.testing.assert_allclose(planner._warm(3)[0], plan.commands[3])


def test_a_round_draws_only_the_samples_the_budget_still_affords():
    """At 0.08 ms a candidate and 9 ms of the 12 ms budget spent, the first round scores 37 candidates: its 22
    fixed ones and 15 drawn; with 11.5 ms spent, at least ``elite`` are drawn; without a clock, ``samples``."""
    hazard = DefenderHazard(np.full((800, 1, 2), 5000.0), np.ones(800), 6.0)
    start, target = np.array([100.0, 100.0]), np.array([900.0, 100.0])
    for spent, candidates in ((0.009, 37), (0.0115, 28), (None, 70)):
        planner = SequencePlanner(np.random.default_rng(0), max_rounds=1, budget_s=0.012)
        planner.candidate_s_ = 0.00008
        assert len(planner._families(start, target)) == 22
        clock = None if spent is None else (lambda spent=spent: spent)
        plan = planner.plan(0, start, np.zeros(2), target, 10.0, hazard, clock, 0.0)
        assert plan.candidates == candidates, spent


def _timed_hazard(now: list[float], per_tick_s: float, simulated: list[int]) -> DefenderHazard:
    """A DSS hazard whose interaction-aware simulation advances the clock ``now`` by ``per_tick_s`` a tick."""
    horizon = SequencePlanner(np.random.default_rng(0)).horizon
    forecast = np.full((horizon, 1, 2), 1000.0)

    def interaction(accels: np.ndarray, members: np.ndarray) -> np.ndarray:
        now[0] += per_tick_s * len(accels) * len(members)
        simulated.append(len(accels))
        return np.full((len(accels), accels.shape[1], len(members), 2), 1000.0)

    return DefenderHazard(forecast, np.ones(horizon), 6.0, interaction=interaction, local_radius=None)


def test_no_re_scoring_is_begun_that_would_end_past_the_budget():
    """The first near candidate is always re-scored; another only if all its ticks still fit the budget at the
    measured cost per tick (50 ticks of 0.1 ms each here, budget 12 ms: two, ending at 10 ms, where a third
    would end at 15)."""
    now, simulated = [0.0], []
    planner = SequencePlanner(np.random.default_rng(0), budget_s=0.012)
    planner.rescore_tick_s_ = 0.0001
    path = np.zeros((planner.horizon, 2))
    pool = [Candidate(100.0 + i, np.zeros((8, 2)), path, path, 49, 0.0, 0, True) for i in range(3)]
    chosen, rescored = planner._rescore(pool, _timed_hazard(now, 0.0001, simulated), lambda: now[0], 0.0)
    assert rescored == 2 and simulated == [50, 50] and now[0] == pytest.approx(0.010)
    assert chosen.cost == pytest.approx(100.0) and chosen.near


def test_the_first_re_scoring_simulates_only_the_ticks_the_budget_still_affords():
    """9 ms of the 12 ms budget spent, 0.1 ms a tick: 30 of the 90 ticks wanted; past the budget, the floor
    ``min_rescore_ticks``, but only the ticks that end before ``deadline_s`` (15 ms). The measured cost per
    tick is learned from each re-scoring."""
    for spent, ticks in ((0.009, 30), (0.0115, 20), (0.0, 90), (0.01355, 14), (0.016, 1)):
        now, simulated = [spent], []
        planner = SequencePlanner(np.random.default_rng(0), budget_s=0.012, min_rescore_ticks=20, deadline_s=0.015)
        planner.rescore_tick_s_ = 0.0001
        path = np.zeros((planner.horizon, 2))
        pool = [Candidate(100.0, np.zeros((8, 2)), path, path, planner.horizon, 0.0, 0, True)]
        planner._rescore(pool, _timed_hazard(now, 0.0002, simulated), lambda now=now: now[0], 0.0)
        assert simulated == [ticks]
        assert planner.rescore_tick_s_ == pytest.approx(0.00012)  # 0.1 ms moved a fifth of the way to 0.2 ms


def test_a_late_has_forecast_is_shifted_and_counted_not_replaced():
    scenario = _gap_scenario()
    world = reset(scenario, 20, np.random.default_rng(0), 0.0)
    world = replace(world, tick=500)
    forecast = np.tile([760.0, 500.0, 40.0, 20.0, 0.0], (800, 1))
    forecast[:, 1] += np.arange(800)  # moving down one px per tick
    sequence = HASSequence(SequencePlanner(np.random.default_rng(0), max_rounds=2), c_prime=20.0)
    ellipses = sequence.ellipses(500, 300, forecast)
    assert ellipses[0, 1] == forecast[200, 1] and ellipses[-1, 1] == forecast[439, 1]
    sequence.plan(arrays(world, scenario), {"tick": 300, "forecast": forecast}, None)
    sequence.plan(arrays(replace(world, tick=501), scenario), {"tick": 450, "forecast": forecast}, None)
    assert sequence.stale_ == 1


def test_has_plans_steer_around_the_members_forecast_they_are_given():
    # one seen defender far away, the ellipse far away: at constant velocity the straight line is free; a
    # members forecast that holds the defender on that line for its 60 ticks keeps the plan off it until then
    here = np.array([650.0, 500.0])
    world = WorldArrays(900, 0, np.array([[900.0, 900.0]]), np.zeros((1, 2)), here, np.zeros(2), TARGET, 10.0, 6.0)
    ellipses = np.tile([900.0, 900.0, 10.0, 10.0, 0.0], (800, 1))
    wall = np.array([600.0, 500.0])
    calls = []

    def members(state, ticks):
        calls.append(ticks)
        return np.tile(wall, (ticks, 1, 1))

    paths = {}
    for name, given in (("constant velocity", None), ("given", members)):
        planner = SequencePlanner(np.random.default_rng(0), max_rounds=8, budget_s=1.0)
        kwargs = {} if given is None else {"members": given}  # the default: constant velocity
        plan = HASSequence(planner, c_prime=20.0, reflex_ticks=60, **kwargs).plan(
            world, {"tick": 900, "forecast": ellipses}, None
        )
        assert plan.ticks_to_target is not None
        paths[name] = plan.path[:60]
    assert calls == [60]
    gap = {name: np.linalg.norm(path - wall, axis=1).min() for name, path in paths.items()}
    assert gap["constant velocity"] < 6.0 < gap["given"]


def test_has_prices_its_members_forecast_with_the_measured_error_per_axis(monkeypatch):
    """A members forecast off by 2 px per axis (isotropic Gaussian, drawn afresh for every lag): after the
    audit has measured it, the clearance hazard's σ at 20 ticks is BASE_SIGMA + 2 px, not the 4.3 px of
    the 90th percentile distance it measures."""
    from attacker_planner import sequence_models

    rng = np.random.default_rng(0)
    truth = lattice(20) + 2000.0
    hazards = []

    class Recorded(sequence_models.EllipseHazard):
        def __post_init__(self):
            hazards.append(self)
            super().__post_init__()

    class Noisy(ConstantVelocity):
        def __call__(self, world, ticks):
            return truth + rng.normal(0.0, 2.0, (ticks, *truth.shape))

    monkeypatch.setattr(sequence_models, "EllipseHazard", Recorded)
    planner = SequencePlanner(np.random.default_rng(0), max_rounds=1)
    sequence = HASSequence(planner, c_prime=20.0, reflex_ticks=40, members=Noisy())
    ellipses = np.tile([2950.0, 2950.0, 1000.0, 1000.0, 0.0], (800, 1))
    for tick in range(300):
        world = WorldArrays(
            tick, 0, truth, np.zeros_like(truth), np.array([650.0, 500.0]), np.zeros(2), TARGET, 10.0, 6.0
        )
        sequence.observe(tick, truth, np.zeros_like(truth))
        sequence.plan(world, {"tick": tick, "forecast": ellipses}, None)
    assert sequence.reflex_audit.error_[20] == pytest.approx(2.146 * 2.0, rel=0.1)
    assert hazards[-1].reflex_sigma[19] == pytest.approx(BASE_SIGMA + 2.0, rel=0.1)


def test_a_capture_trace_shows_what_the_forecast_saw():
    """The interaction-aware forecast with the true parameters and the attacker's applied accelerations
    predicts the capture itself; the forecast without the attacker does not know where the attacker is."""
    from swarm_infiltration.recording.trace import trace_capture

    scenario = replace(load_scenario("hard"), max_accel=0.1)
    world = reset(scenario, 60, np.random.default_rng(2), 0.0)
    for _ in range(600):
        world = step(world, np.zeros(2), scenario, 10**9)
    world = replace(world, attacker_pos=world.defender_pos.mean(axis=0) + [120.0, 0.0])
    worlds, waypoint = {}, {}
    while world.outcome is None and world.tick < 2000:
        worlds[world.tick], waypoint[world.tick] = arrays(world, scenario), world.waypoint_index
        offsets = world.defender_pos - world.attacker_pos
        nearest = offsets[np.argmin(np.linalg.norm(offsets, axis=1))]
        world = step(world, 0.1 * nearest / np.linalg.norm(nearest), scenario, 10**9)  # a straight line can miss
    assert world.outcome == Outcome.CAPTURED
    worlds[world.tick] = arrays(world, scenario)
    estimate = {
        "tick": 600,
        "params": scenario.boids,
        "waypoints": scenario.waypoint_array,
        "current": waypoint[world.tick - 15],  # the swarm's waypoint where the 15-tick trace starts
    }
    result = trace_capture(worlds, [], [], (15,))
    assert result["leads"] == [] and result["captor_distance_px"] < 6.0
    row = trace_capture(worlds, [estimate], [], (15,))["leads"][0]
    assert row["aware_clearance_px"] == pytest.approx(result["captor_distance_px"], abs=1e-6)
    assert row["aware_error_of_captor_px"] < 1e-6


def _estimate(scenario, waypoints, current):
    """A DSS estimate of the true swarm, as the planner reads one."""
    return {"tick": 0, "params": scenario.boids, "waypoints": waypoints, "current": current}
