"""How well HAS's member forecasts place each defender: the swarm patrols undisturbed, the forecasts observe
every state, and every ``every`` ticks after ``observe_ticks`` each forecasts the next ``ticks`` ticks; the
error is the median over defenders of the distance to where that defender then was, per lookahead, and the
median of that over the forecasts made. For ``benchmarks/has_members.py --accuracy`` and the tests.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from attacker_planner.sequence_models import MemberForecast
from swarm_msgs_py.convert import WorldArrays
from swarm_sim.scenario import Scenario
from swarm_sim.world import reset, step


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
