"""The oracle (issue "Bigger swarms"; swarm_models.oracle): the swarm's true parameters and waypoints, and the
current waypoint found from two consecutive states, equal to the world's own; the ``oracle`` planner plans on
it, its model node is given the episode's scenario, and no default or comparison uses it."""

from __future__ import annotations

import numpy as np
import pytest

from attacker_planner.episode_graph import node_parameters
from attacker_planner.registry import DEFAULT_PLANNER, planner, planners
from swarm_infiltration.experiments.offline import OfflineEpisode
from swarm_models.oracle import OracleModel, OracleParams
from swarm_models.outputs import estimate_of
from swarm_models.registry import model
from swarm_sim.random_scenario import random_scenario
from swarm_sim.scenario import load_scenario, tick_stamp_ns
from swarm_sim.views import world_arrays
from swarm_sim.world import reset, step


@pytest.mark.parametrize("scenario", [load_scenario("hard"), random_scenario(3)], ids=["hard", "random-3"])
def test_the_oracle_gives_the_true_swarm_and_the_worlds_current_waypoint(scenario):
    oracle = OracleModel(OracleParams(), scenario=scenario)
    oracle.warm_up()
    world = reset(scenario, 60, np.random.default_rng(1))
    seen = set()
    for _ in range(2400):  # 40 s: several laps' worth of waypoint switches
        world = step(world, np.zeros(2), scenario, 10**6)
        oracle.observe(world_arrays(world, scenario, tick_stamp_ns(world.tick)))
        estimate = estimate_of(oracle.update(None))
        if world.tick > 1:
            assert estimate["current"] == world.waypoint_index, world.tick
            seen.add(world.waypoint_index)
    assert len(seen) == len(scenario.waypoint_array)  # every waypoint was the current one at some time
    np.testing.assert_array_equal(estimate["waypoints"], scenario.waypoint_array)
    assert estimate["params"] == scenario.boids and oracle.error < 1e-9
    assert oracle.update(None) is None  # nothing new


def test_the_oracle_planner_is_given_the_truth_and_is_never_a_default():
    spec = planner("oracle")
    assert spec.model == "oracle" and model("oracle").truth and not model("dss1").truth
    assert DEFAULT_PLANNER != "oracle" and all("oracle" not in p.compared_with for p in planners().values())
    nodes = node_parameters("oracle", "hard", 60, 0, 60.0, 120.0)
    assert nodes["model"]["scenario"] == "hard" and nodes["model"]["model"] == "oracle"
    assert "scenario" not in node_parameters("dss1_cem", "hard", 60, 0, 60.0, 120.0)["model"]
    episode = OfflineEpisode(random_scenario(3), 30, "oracle")
    assert episode.model.scenario.boids == random_scenario(3).boids  # the episode's scenario, not the parameter's


@pytest.mark.slow
def test_the_oracle_planner_reaches_the_target():
    row = OfflineEpisode(load_scenario("medium"), 120, "oracle", seed=1, time_limit_s=120.0).run()
    assert row["outcome"] == "reached", row
    assert row["naive_fallbacks"] == 0 and row["no_model"] <= 5
