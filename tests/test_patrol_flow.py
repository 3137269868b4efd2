"""HAS's learned member forecast (attacker_planner.patrol_flow): where the swarm's members went before from the
same place and velocity in the same phase of the patrol, and over the first ticks their own acceleration,
against constant velocity, on swarms unlike the built-ins as well; and what it leaves out, the defenders'
reaction to the attacker."""

from __future__ import annotations

import numpy as np
import pytest

from attacker_planner.patrol_flow import PatrolFlow, accelerate
from attacker_planner.planner_node import defaults as planner_defaults
from attacker_planner.registry import planner
from attacker_planner.sequence_models import ConstantVelocity
from swarm_infiltration.experiments.member_error import attacker_pull, member_errors
from swarm_msgs_py.convert import WorldArrays
from swarm_sim.random_scenario import random_scenario
from swarm_sim.scenario import load_scenario


def state(tick: int, pos: np.ndarray, vel: np.ndarray) -> WorldArrays:
    return WorldArrays(tick, 0, pos, vel, np.zeros(2), np.zeros(2), np.array([1.0, 1.0]), 10.0, 6.0)


@pytest.mark.parametrize(
    "scenario", [load_scenario("hard"), random_scenario(3), random_scenario(5)], ids=lambda s: s.name
)
def test_the_patrol_flow_places_the_members_better_than_constant_velocity(scenario):
    forecasts = {"flow": lambda: PatrolFlow(seed=1), "constant velocity": ConstantVelocity}
    errors = member_errors(scenario, 120, 1, forecasts)
    flow, still = errors["flow"], errors["constant velocity"]
    assert flow[10] < 0.7 * still[10], errors
    assert flow[30] < 0.7 * still[30] and flow[60] < 0.5 * still[60], errors


def turning(tick: int, n: int = 20, radius: float = 80.0, rate: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """Members on a circle turning at ``rate`` rad per tick (velocity per half-step, as the world's)."""
    angle = rate * tick + np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    pos = 450.0 + radius * np.column_stack([np.cos(angle), np.sin(angle)])
    vel = 0.5 * radius * rate * np.column_stack([-np.sin(angle), np.cos(angle)])
    return pos, vel


def test_over_the_first_ticks_the_members_own_acceleration_turns_them():
    flow = PatrolFlow(memory_ticks=1000)
    for tick in range(40):  # no fit yet: the members' own motion only
        flow.observe(tick, *turning(tick))
    now = state(39, *turning(39))
    truth = np.array([turning(39 + k)[0] for k in range(1, 11)])
    own, still = flow(now, 10), ConstantVelocity()(now, 10)
    assert not flow.fitted
    error = np.linalg.norm(own - truth, axis=2).max(axis=1)
    assert error[-1] < 0.7 * np.linalg.norm(still - truth, axis=2).max(axis=1)[-1], error


def test_the_acceleration_is_not_measured_across_a_gap_or_another_swarm():
    flow = PatrolFlow(gap_ticks=3)
    flow.observe(0, *turning(0))
    flow.observe(10, *turning(10))  # 10 ticks later: too old to measure an acceleration over
    now = state(10, *turning(10))
    np.testing.assert_array_equal(flow(now, 20), ConstantVelocity()(now, 20))
    flow.observe(11, *turning(11, n=12))  # another swarm size
    now = state(11, *turning(11, n=12))
    np.testing.assert_array_equal(flow(now, 20), ConstantVelocity()(now, 20))


def test_accelerate_without_acceleration_is_constant_velocity_and_with_it_bends():
    pos, vel = np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]])
    np.testing.assert_array_equal(
        accelerate(pos, vel, np.zeros((1, 2)), 30, 10.0), ConstantVelocity()(state(0, pos, vel), 30)
    )
    bent = accelerate(pos, vel, np.array([[0.0, 0.1]]), 30, 10.0)
    assert np.all(np.diff(bent[:, 0, 1]) > 0) and bent[-1, 0, 1] < 2.0 * 0.1 * 10.0 * 30  # decays: below no decay


def test_before_its_first_fit_the_patrol_flow_of_uniform_motion_is_constant_velocity():
    rng = np.random.default_rng(0)
    flow, pos, vel = PatrolFlow(), rng.uniform(0, 900, (20, 2)), rng.normal(0, 1, (20, 2))
    for tick in range(61):  # the first window of 60 ticks is not whole yet
        flow.observe(tick, pos + 2.0 * tick * vel, vel)
    now = state(60, pos + 120.0 * vel, vel)
    assert not flow.fitted
    np.testing.assert_array_equal(flow(now, 60), ConstantVelocity()(now, 60))


def test_the_patrol_flow_learns_uniform_motion_and_restarts_for_another_swarm():
    rng = np.random.default_rng(1)
    pos, vel = rng.uniform(0, 900, (30, 2)), np.tile([0.5, -0.25], (30, 1))
    flow = PatrolFlow(memory_ticks=400)
    for tick in range(200):
        flow.observe(tick, pos + 2.0 * tick * vel, vel)
    assert flow.fitted
    now = state(199, pos + 398.0 * vel, vel)
    # within what linear interpolation between the 5-tick knots of the residual leaves
    np.testing.assert_allclose(flow(now, 60), ConstantVelocity()(now, 60), atol=0.25)
    flow.observe(200, pos[:10], vel[:10])  # a swarm of another size: no history of it yet
    assert not flow.fitted


def test_the_patrol_flow_never_learns_across_a_gap_in_the_states():
    # the swarm jumps 500 px while ticks 100-109 are missing: a window across the gap would teach that jump
    rng = np.random.default_rng(2)
    pos, vel = rng.uniform(0, 900, (30, 2)), np.tile([0.5, 0.0], (30, 1))
    flow = PatrolFlow(memory_ticks=400, refit_every=20)
    for tick in [*range(100), *range(110, 300)]:
        jump = 500.0 if tick >= 110 else 0.0
        flow.observe(tick, pos + 2.0 * tick * vel + jump, vel)
    now = state(299, pos + 598.0 * vel + 500.0, vel)
    assert flow.fitted
    np.testing.assert_allclose(flow(now, 60), ConstantVelocity()(now, 60), atol=0.25)


def test_a_swarm_too_large_to_keep_a_window_of_stays_at_constant_velocity():
    rng = np.random.default_rng(3)
    pos, vel = rng.uniform(0, 900, (1000, 2)), rng.normal(0, 1, (1000, 2))
    flow = PatrolFlow(history_pairs=50_000)  # 50 ticks of 1000 defenders: less than one 60-tick window
    for tick in range(200):
        flow.observe(tick, pos + 2.0 * tick * vel, vel)
    now = state(199, pos + 398.0 * vel, vel)
    assert not flow.fitted
    np.testing.assert_array_equal(flow(now, 60), ConstantVelocity()(now, 60))


def test_the_planner_parameter_reflex_forecast_picks_the_member_forecast():
    has_cem = planner("has_cem")
    members = has_cem.build({}).sequence.members
    assert isinstance(members, PatrolFlow) and members.ticks == planner_defaults()["reflex_ticks"] == 40
    assert isinstance(has_cem.build({"reflex_forecast": "constant_velocity"}).sequence.members, ConstantVelocity)


def test_the_attacker_pull_is_what_the_members_forecast_leaves_out():
    """The defenders' reaction to an attacker running at the target: none while it is far from every
    defender; from 60-200 px, members move off the forecast without it, more the longer it runs."""
    scenario = load_scenario("hard")
    kwargs = {"observe_ticks": 600, "states": 4, "runs": 3}
    far = attacker_pull(scenario, 120, 2, distance=(2000.0, 2100.0), **kwargs)
    assert far["runs"] == 12 and max(far["largest_shift_px"].values()) == 0.0
    assert far["closest_approach_change_px"] == 0.0 and far["caught_only_with_reaction"] == 0.0
    seeing = attacker_pull(scenario, 120, 2, **kwargs)
    shift = seeing["largest_shift_px"]
    assert 0.0 < shift[10] < shift[20] < shift[30], seeing
