"""The infiltration game as a pure, seeded environment (paper section 4; ARCHITECTURE.md section 5).

Gymnasium-style: :func:`reset` draws an initial :class:`World` from a ``numpy.random.Generator``,
:func:`step` maps a world and the attacker's commanded acceleration to the next world, and nothing here
reads a clock, does I/O or touches global random state. :func:`simulate_swarm` runs the same dynamics for a
batch of defender-only worlds with any (estimated) parameters and waypoints, which is what DSS learning and
DSS rollouts need.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from swarm_sim import kernels
from swarm_sim.params import BoidsParams
from swarm_sim.scenario import TICKS_PER_SECOND, Scenario


class Outcome(StrEnum):
    REACHED = "reached"
    CAPTURED = "captured"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class World:
    """One state of the game. Arrays are owned by this object; :func:`step` never modifies them."""

    tick: int
    defender_pos: np.ndarray
    defender_vel: np.ndarray
    attacker_pos: np.ndarray
    attacker_vel: np.ndarray
    waypoint_index: int
    outcome: Outcome | None = None

    @property
    def elapsed_s(self) -> float:
        return self.tick / TICKS_PER_SECOND


def attacker_start(scenario: Scenario, bearing_deg: float) -> np.ndarray:
    """The start ``attacker_distance`` from the target at ``bearing_deg`` (0 = +x, within ±90: right side)."""
    angle = math.radians(bearing_deg)
    return np.array(scenario.target) + scenario.attacker_distance * np.array([math.cos(angle), math.sin(angle)])


def reset(
    scenario: Scenario, defenders: int, rng: np.random.Generator, start_bearing_deg: float | None = None
) -> World:
    """Initial world: defenders at the spawn point with random unit directions times ``spawn_speed``; the
    attacker at rest, 3500 px from the target at a random bearing on the target's right-hand side
    (paper 4.2.2), or at ``start_bearing_deg``."""
    angles = rng.uniform(0.0, 2.0 * math.pi, defenders)
    bearing = rng.uniform(-90.0, 90.0) if start_bearing_deg is None else start_bearing_deg
    return World(
        tick=0,
        defender_pos=np.tile(np.array(scenario.spawn, dtype=np.float64), (defenders, 1)),
        defender_vel=scenario.spawn_speed * np.column_stack([np.cos(angles), np.sin(angles)]),
        attacker_pos=attacker_start(scenario, bearing),
        attacker_vel=np.zeros(2),
        waypoint_index=0,
    )


def clip_accel(accel: np.ndarray, max_accel: float) -> np.ndarray:
    """Scale a commanded acceleration down to ``max_accel`` (a non-finite command counts as none)."""
    accel = np.asarray(accel, dtype=np.float64)
    if not np.all(np.isfinite(accel)):
        return np.zeros(2)
    norm = float(np.hypot(accel[0], accel[1]))
    return accel * (max_accel / norm) if norm > max_accel else accel.copy()


def outcome_of(world: World, scenario: Scenario, time_limit_ticks: int) -> Outcome | None:
    """Capture is checked first, then the target, then the time limit (ARCHITECTURE.md section 5)."""
    if len(world.defender_pos):
        d2 = np.sum((world.defender_pos - world.attacker_pos) ** 2, axis=1)
        if d2.min() < scenario.capture_radius**2:
            return Outcome.CAPTURED
    if np.sum((world.attacker_pos - np.array(scenario.target)) ** 2) <= scenario.target_radius**2:
        return Outcome.REACHED
    if world.tick >= time_limit_ticks:
        return Outcome.TIMEOUT
    return None


def step(world: World, accel: np.ndarray, scenario: Scenario, time_limit_ticks: int) -> World:
    """One tick: both half-steps for every agent, the shared waypoint index, then the outcome check.

    A finished world is returned unchanged.
    """
    if world.outcome is not None:
        return world
    pos = world.defender_pos[None].copy()
    vel = world.defender_vel[None].copy()
    att_pos = world.attacker_pos[None].copy()
    att_vel = world.attacker_vel[None].copy()
    wp_index = np.array([world.waypoint_index], dtype=np.int64)
    kernels.tick_batch(
        pos,
        vel,
        wp_index,
        scenario.waypoint_array,
        scenario.boids.as_array()[None],
        att_pos,
        att_vel,
        clip_accel(accel, scenario.max_accel)[None],
        scenario.defenders_see_attacker,
        scenario.waypoint_radius,
    )
    new = World(world.tick + 1, pos[0], vel[0], att_pos[0], att_vel[0], int(wp_index[0]))
    return replace(new, outcome=outcome_of(new, scenario, time_limit_ticks))


def simulate_swarm(
    defender_pos: np.ndarray,
    defender_vel: np.ndarray,
    waypoint_index: np.ndarray | int,
    waypoints: np.ndarray,
    params: np.ndarray | BoidsParams,
    ticks: int,
    waypoint_radius: float = 5.0,
    every: int = 1,
) -> np.ndarray:
    """Simulate defender-only swarms forward; return the positions after every ``every``-th tick, shape
    (ticks // every, B, N, 2) (``every = ticks``: the final positions only).

    Parameters
    ----------
    defender_pos, defender_vel : (N, 2) or (B, N, 2)
        Start states; a single state is broadcast over the parameter batch.
    waypoint_index : int or (B,)
        Current waypoint of each world.
    waypoints : (K, 2)
        The (estimated) waypoint list.
    params : BoidsParams, (P,) or (B, P)
        Parameter vector(s) in ``PARAMETER_NAMES`` order; B worlds are simulated together.
    """
    if every < 1 or ticks % every:
        raise ValueError(f"every={every!r} is invalid: expected a positive divisor of ticks={ticks}")
    p = params.as_array() if isinstance(params, BoidsParams) else np.asarray(params, dtype=np.float64)
    p = np.atleast_2d(p)
    batch = p.shape[0]
    pos = np.broadcast_to(defender_pos, (batch, *np.shape(defender_pos)[-2:])).astype(np.float64, copy=True)
    vel = np.broadcast_to(defender_vel, pos.shape).astype(np.float64, copy=True)
    idx = np.broadcast_to(np.asarray(waypoint_index, dtype=np.int64), (batch,)).copy()
    out = np.empty((ticks // every, *pos.shape))
    kernels.simulate_defenders(pos, vel, idx, np.asarray(waypoints, dtype=np.float64), p, ticks, waypoint_radius, out)
    return out
