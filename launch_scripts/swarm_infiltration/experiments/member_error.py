"""How well HAS's member forecasts place each defender: the swarm patrols undisturbed, the forecasts observe
every state, and every ``every`` ticks after ``observe_ticks`` each forecasts the next ``ticks`` ticks; the
error is the median over defenders of the distance to where that defender then was, per lookahead, and the
median of that over the forecasts made (:func:`member_errors`); and how much what those forecasts leave out,
the defenders' reaction to the attacker, changes (:func:`attacker_pull`). For
``benchmarks/has_members.py --accuracy`` / ``--pull`` and the tests.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from attacker_planner.sequence_models import MemberForecast, interaction_forecast
from swarm_msgs_py.convert import WorldArrays
from swarm_sim.scenario import Scenario
from swarm_sim.world import reset, simulate_swarm, step


def member_errors(
    scenario: Scenario,
    defenders: int,
    seed: int,
    forecasts: dict[str, Callable[[], MemberForecast]],
    lookaheads: Iterable[int] = (10, 30, 60),
    observe_ticks: int = 1000,
    forecasts_made: int = 13,
    every: int = 50,
) -> dict[str, dict[int, float]]:
    """name -> lookahead -> median px error of the forecast each factory of ``forecasts`` makes."""
    lookaheads = tuple(lookaheads)
    ticks = max(lookaheads)
    made_at = {observe_ticks + every * i for i in range(forecasts_made)}
    world = reset(scenario, defenders, np.random.default_rng(seed))
    members = {name: make() for name, make in forecasts.items()}
    history: dict[int, np.ndarray] = {}
    made: list[tuple[int, dict[str, np.ndarray]]] = []
    while world.tick < max(made_at) + ticks:
        world = step(world, np.zeros(2), scenario, 10**9)
        history[world.tick] = world.defender_pos
        for forecast in members.values():
            forecast.observe(world.tick, world.defender_pos, world.defender_vel)
        if world.tick in made_at:
            state = WorldArrays(
                world.tick,
                0,
                world.defender_pos,
                world.defender_vel,
                world.attacker_pos,
                world.attacker_vel,
                np.asarray(scenario.target, dtype=np.float64),
                scenario.target_radius,
                scenario.capture_radius,
            )
            made.append((world.tick, {name: forecast(state, ticks) for name, forecast in members.items()}))
    return {
        name: {
            k: float(np.median([np.median(np.linalg.norm(f[name][k - 1] - history[t + k], axis=1)) for t, f in made]))
            for k in lookaheads
        }
        for name in forecasts
    }


def attacker_pull(
    scenario: Scenario,
    defenders: int,
    seed: int,
    lookaheads: Iterable[int] = (10, 20, 30),
    observe_ticks: int = 1200,
    states: int = 60,
    every: int = 25,
    runs: int = 4,
    max_accel: float = 0.1,
    distance: tuple[float, float] = (60.0, 200.0),
) -> dict[str, Any]:
    """What HAS's members forecast leaves out, the defenders' reaction to the attacker (they count it as a
    flock-mate, reference-facts 2.2): from ``states`` states of the undisturbed swarm, ``every`` ticks
    apart after ``observe_ticks``, ``runs`` straight runs each at the attacker's full speed at the target
    from ``distance`` (uniform, px) away on its right-hand side (``max_accel``: the learning planners'
    action, paper 3.3); the swarm simulated with its true parameters with the attacker on that run
    (:func:`~attacker_planner.sequence_models.interaction_forecast`) and without it. Returns per lookahead
    the largest shift of a member between the two (px, median over runs), and over the runs' ticks the
    change of the attacker's closest approach to a defender (px, with minus without: median, 10th
    percentile) and the shares of runs caught (closer than the capture radius) only with the reaction and
    only without it."""
    lookaheads = tuple(lookaheads)
    ticks = max(lookaheads)
    rng = np.random.default_rng(seed)
    world = reset(scenario, defenders, rng)
    params, target = scenario.boids.as_array(), np.asarray(scenario.target, dtype=np.float64)
    speed = max_accel + 1.0  # |v| of an attacker at full speed (two half-steps a tick)
    shift, closer, caught = [], [], []
    while len(shift) < states * runs:
        world = step(world, np.zeros(2), scenario, 10**9)
        if world.tick < observe_ticks or (world.tick - observe_ticks) % every:
            continue
        state = (world.defender_pos, world.defender_vel, world.waypoint_index, scenario.waypoint_array, params)
        for _ in range(runs):
            bearing = rng.uniform(-0.5 * np.pi, 0.5 * np.pi)
            heading = -np.array([np.cos(bearing), np.sin(bearing)])
            start = target - rng.uniform(*distance) * heading
            accels = np.tile(max_accel * heading, (ticks, 1, 1))
            seen = interaction_forecast(*state, start, speed * heading, accels, scenario.waypoint_radius)[:, 0]
            unseen = simulate_swarm(*state, ticks, scenario.waypoint_radius)[:, 0]
            path = start + 2.0 * speed * np.arange(1, ticks + 1)[:, None] * heading
            shift.append([np.linalg.norm(seen[k - 1] - unseen[k - 1], axis=1).max() for k in lookaheads])
            near = [np.linalg.norm(swarm - path[:, None], axis=2).min() for swarm in (seen, unseen)]
            closer.append(near[0] - near[1])
            caught.append([d < scenario.capture_radius for d in near])
    return {
        "runs": len(closer),
        "largest_shift_px": dict(zip(lookaheads, np.median(shift, axis=0).tolist(), strict=True)),
        "closest_approach_change_px": float(np.median(closer)),
        "closest_approach_change_p10_px": float(np.quantile(closer, 0.1)),
        "caught_only_with_reaction": float(np.mean([a and not b for a, b in caught])),
        "caught_only_without": float(np.mean([b and not a for a, b in caught])),
    }
