"""Waypoint quality (paper 4.2.1): learn the waypoints from a true swarm's observation phase (the paper's W~,
or ours inferred from consecutive states), then let the swarm patrol its true waypoints for a number of full
laps and measure the share of (estimated waypoint, lap) pairs in which some defender passes over the
estimated waypoint."""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm_models.dss import WaypointLearner
from swarm_models.waypoint_inference import WaypointTracker
from swarm_models.waypoints import waypoint_hit_rate
from swarm_sim.scenario import load_scenario
from swarm_sim.world import reset, step

NO_ATTACKER_TICKS = 10**9
"""A time limit that never ends these attacker-less episodes."""


METHODS = ("centroid", "inferred")
"""The paper's W~ (3.2.2) and our inferred waypoints (:mod:`swarm_models.waypoint_inference`)."""


def learn_and_patrol(
    scenario_name: str,
    defenders: int = 41,
    seed: int = 0,
    laps: int = 10,
    method: str = "centroid",
    beta_deg: float = 10.0,
) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """(estimated waypoints, trajectory (T, N, 2) of ``laps`` full laps after learning, the laps' first ticks).

    Both methods observe the same 1000-tick observation phase. A lap starts when the swarm's waypoint index
    wraps to 0; the partial lap between the end of learning and the first wrap is left out, so every lap
    covers the whole path. ``beta_deg`` is W~'s angle threshold β."""
    if method not in METHODS:
        raise ValueError(f"waypoint method {method!r} is invalid: expected one of {', '.join(METHODS)}")
    scenario = load_scenario(scenario_name)
    world = reset(scenario, defenders, np.random.default_rng(seed), 0.0)
    learner = WaypointLearner(beta_deg=beta_deg)  # also times the observation phase for the inferred method
    tracker = WaypointTracker() if method == "inferred" else None
    while learner.waypoints_ is None:
        world = step(world, np.zeros(2), scenario, NO_ATTACKER_TICKS)
        learner.observe(world.defender_pos, world.tick)
        if tracker is not None:
            tracker.observe(world.tick, world.defender_pos, world.defender_vel)
    estimated = learner.waypoints_ if tracker is None else tracker.waypoints
    trajectory, wraps, previous = [], [], world.waypoint_index
    while len(wraps) <= laps:
        world = step(world, np.zeros(2), scenario, NO_ATTACKER_TICKS)
        if world.waypoint_index == 0 and previous == len(scenario.waypoints) - 1:
            wraps.append(len(trajectory))
        trajectory.append(world.defender_pos)
        previous = world.waypoint_index
    return estimated, np.array(trajectory[wraps[0] : wraps[-1]]), [w - wraps[0] for w in wraps[:-1]]


def waypoint_quality(scenario_name: str, radius: float = 5.0, **options: Any) -> float:
    """Share of estimated waypoints passed over (within ``radius``) per lap, over 10 full laps; ``options``
    (defenders, seed, method, beta_deg) go to :func:`learn_and_patrol`."""
    estimated, trajectory, starts = learn_and_patrol(scenario_name, **options)
    return waypoint_hit_rate(estimated, trajectory, starts, radius)
