"""Offline episodes (swarm_infiltration.experiments.offline): the pure cores without DDS, compute charged in ticks."""

import numpy as np
import pytest

from attacker_planner.episode_graph import OBSERVE_TICKS
from attacker_planner.naive import flee_accel
from swarm_infiltration.experiments.offline import ExactMembers, OfflineEpisode
from swarm_sim.random_scenario import random_scenario
from swarm_sim.scenario import TICKS_PER_SECOND, load_scenario
from swarm_sim.world import Outcome, reset, step


def test_a_naive_episode_is_the_worlds_own_with_each_command_on_the_next_step():
    scenario = load_scenario("medium")
    runs = [
        OfflineEpisode(scenario, 30, "naive_flee", seed=3, time_limit_s=60.0, charge=lambda s: 0.001).run()
        for _ in range(2)
    ]
    fast = runs[0]
    assert [(r["outcome"], r["ticks"], r["decisions"]) for r in runs] == [
        (fast["outcome"], fast["ticks"], fast["decisions"])
    ] * 2
    # the same episode by hand: the simulator applies the command decided from the state before each step
    played = OfflineEpisode(scenario, 30, "naive_flee", seed=3).scenario
    world, accel = reset(played, 30, np.random.default_rng(3)), np.zeros(2)
    while world.outcome is None:
        world = step(world, accel, played, 3600)
        accel = flee_accel(world.attacker_pos, np.asarray(played.target), world.defender_pos)
    assert (fast["outcome"], fast["ticks"]) == (str(world.outcome), world.tick)
    assert fast["decisions"] == world.tick


def test_slow_decisions_leave_the_old_command_in_force():
    scenario = load_scenario("medium")
    slow = OfflineEpisode(scenario, 30, "naive_flee", seed=3, time_limit_s=20.0, charge=lambda s: 0.1).run()
    assert slow["decisions"] == pytest.approx(slow["ticks"] / 6, abs=1)  # 0.1 s = 6 ticks per decision


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["dss1_cem", "has_cem"])
def test_a_learning_planner_reaches_the_target_of_a_random_scenario_and_reports_its_model(planner):
    row = OfflineEpisode(random_scenario(2), 40, planner, time_limit_s=120.0).run()
    assert row["outcome"] == Outcome.REACHED.value, row
    assert row["time_to_target_s"] > OBSERVE_TICKS / TICKS_PER_SECOND  # it went only once it had learned
    assert row["decisions"] > 100 and row["model_updates"] > 10
    assert row["no_model"] <= 5 and row["naive_fallbacks"] == 0
    if planner == "has_cem":
        assert 0.8 <= row["coverage_observed"] <= 1.0 and row["coverage_1s"] is not None
    else:
        assert row["waypoints_inferred"] and row["nse_separation_radius"] is not None
        assert row["inferred_error_px"] < row["wtilde_error_px"]


def test_the_exact_members_forecast_is_the_swarms_own_future():
    episode = OfflineEpisode(load_scenario("medium"), 30, "has_cem", exact_members=True)
    world = reset(episode.scenario, 30, np.random.default_rng(5))
    for _ in range(300):
        world = step(world, np.zeros(2), episode.scenario, 10**6)
    episode.world_ = world  # the attacker is 3500 px away: the defenders do not see it
    members = episode.decider.sequence.members
    forecast = members(episode._arrays(world), 40)
    assert forecast.shape == (40, 30, 2)
    for t in range(40):
        world = step(world, np.zeros(2), episode.scenario, 10**6)
        np.testing.assert_allclose(forecast[t], world.defender_pos, atol=1e-9)
    assert isinstance(members, ExactMembers) and members.episode is episode
