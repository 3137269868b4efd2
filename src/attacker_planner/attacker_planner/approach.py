"""Sensing mode's first phase (ARCHITECTURE.md section 11): approach to observe, then hold while the model learns.

The paper's attacker holds still for l ticks while its model observes a swarm it sees whole from the first tick
(section 4.2.2). A robot with a sensing range starts where it sees nothing (3500 px from the target, range
400 px), so there is nothing to learn from until it comes nearer. :class:`SensedPlanner` wraps a planner on a
model: until the model has published its first output, and for at least ``observe_s`` (the paper's l) after the
first defender was tracked, the attacker drives towards the target at its drive speed while it tracks no defender
(with ``standoff_px`` > 0: none within it), then brakes and holds there while the model learns from what it
sees; a defender tracked within ``retreat_px`` sends it straight away from the nearest one. It so holds where it
first sees the swarm: at its start with an unlimited range, for l, as the paper's attacker does (section 4.2.2),
at the range's edge with a limited one. Then the wrapped planner decides. Naive planners need no model and are
not wrapped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from attacker_planner.episode_graph import OBSERVE_TICKS
from attacker_planner.registry import Planner
from swarm_msgs_py.settings import setting
from swarm_sim.scenario import TICKS_PER_SECOND

DRIVE_SPEED = 1.0
"""The attacker's drive speed limit per half-step (ARCHITECTURE.md section 5)."""


@dataclass(frozen=True)
class ApproachParams:
    """The approach phase's settings."""

    standoff_px: float = setting(
        0.0, "sensing: hold once a defender is tracked this near, px (0: once any defender is tracked)", low=0.0
    )
    retreat_px: float = setting(120.0, "sensing: move away from a defender tracked this near, px", low=0.0)
    observe_s: float = setting(
        OBSERVE_TICKS / TICKS_PER_SECOND,
        "sensing: hold at least this long after the first defender is tracked, s (the paper's l)",
        low=0.0,
    )


def _limited(vector: np.ndarray, most: float) -> np.ndarray:
    norm = float(np.hypot(*vector))
    return vector * (most / norm) if norm > most else np.asarray(vector, dtype=np.float64)


def steer_velocity(velocity: np.ndarray, accel: np.ndarray) -> np.ndarray:
    """The attacker's velocity after the drive half-step with ``accel``: limit(v, drive) + u (world units)."""
    return _limited(velocity, DRIVE_SPEED) + accel


def steer(velocity: np.ndarray, desired: np.ndarray, max_accel: float) -> np.ndarray:
    """The acceleration (at most ``max_accel``) that brings :func:`steer_velocity` closest to ``desired``."""
    return _limited(np.asarray(desired, dtype=np.float64) - _limited(velocity, DRIVE_SPEED), max_accel)


def approach_accel(world: Any, params: ApproachParams, max_accel: float) -> np.ndarray:
    """The approach phase's acceleration for ``world`` (module docstring)."""
    pos = world.attacker_pos
    desired = np.zeros(2)
    if len(world.defender_pos):
        offsets = pos - world.defender_pos
        distances = np.hypot(offsets[:, 0], offsets[:, 1])
        nearest = int(np.argmin(distances))
        if distances[nearest] < params.retreat_px:
            desired = DRIVE_SPEED * offsets[nearest] / max(distances[nearest], 1e-9)
        elif params.standoff_px > 0.0 and distances[nearest] >= params.standoff_px:
            desired = _towards(world.target - pos)
    else:
        desired = _towards(world.target - pos)
    return steer(world.attacker_vel, desired, max_accel)


def _towards(offset: np.ndarray) -> np.ndarray:
    norm = float(np.hypot(*offset))
    return DRIVE_SPEED * offset / norm if norm > 0 else np.zeros(2)


class SensedPlanner:
    """A planner on a model, with the approach phase before the model's first output (module docstring)."""

    def __init__(self, inner: Planner, params: ApproachParams, max_accel: float) -> None:
        self.inner = inner
        self.params = params
        self.max_accel = max_accel
        self.counts = {**inner.counts, "approach_decisions": 0}
        self.last_candidates: int | None = None
        self.first_seen_tick: int | None = None

    def warm_up(self) -> None:
        self.inner.warm_up()

    def observe(self, world: Any) -> None:
        self.inner.observe(world)

    def observing(self, world: Any) -> bool:
        """Whether ``world`` is within ``observe_s`` of the first snapshot with a defender tracked (or before it)."""
        if self.first_seen_tick is None and len(world.defender_pos):
            self.first_seen_tick = world.tick
        held = round(self.params.observe_s * TICKS_PER_SECOND)
        return self.first_seen_tick is None or world.tick - self.first_seen_tick < held

    def plan(self, world: Any, output: dict[str, Any] | None, clock: Any) -> np.ndarray:
        if self.observing(world) or output is None:
            self.counts["approach_decisions"] += 1
            self.last_candidates = None
            return approach_accel(world, self.params, self.max_accel)
        accel = self.inner.plan(world, output, clock)
        self.counts.update(self.inner.counts)
        self.last_candidates = self.inner.last_candidates
        return accel

    def planned_path(self, world: Any) -> Any:
        return self.inner.planned_path(world)

    def diagnostics(self) -> dict[str, Any]:
        return self.inner.diagnostics()

    def tune(self, name: str, value: Any) -> None:
        self.inner.tune(name, value)
