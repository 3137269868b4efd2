"""The oracle (issue "Bigger swarms"): a swarm model that knows the truth, for measurement only, never a default.

It is given the episode's scenario, so its SwarmEstimate holds the swarm's true boids parameters and waypoints
(paper section 4.1), and it finds the current waypoint from two consecutive observed states: of the K
waypoints, the one that a one-tick simulation from the earlier state steers to reproduces the later state
(to floating point on exact states, but for the defenders that flock with the attacker, which the
defender-only simulation leaves out; the median error decides), and the index after that tick is the world's
own rule applied by the same kernel. A planner on it (``oracle``: the sequence search of ``dss1_cem``)
simulates the true swarm, so what it cannot reach under the same real-time budget no learned model can: it
bounds what learning could add, per cell, and shows where the limit is the swarm itself.

It reads the states of the simulator (exact, in one order); where two consecutive states disagree in their
defenders it keeps the index it has.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm_msgs_py.convert import SwarmEstimate, header
from swarm_msgs_py.settings import setting
from swarm_sim import kernels
from swarm_sim.params import PARAMETER_NAMES
from swarm_sim.scenario import Scenario, load_scenario, tick_stamp_ns


@dataclass(frozen=True)
class OracleParams:
    """The oracle's settings: the scenario its truth comes from."""

    scenario: str = setting("medium", "oracle: the episode's scenario (easy, medium, hard or a file): its truth")


class OracleModel:
    """The swarm's truth as a SwarmEstimate (module docstring)."""

    def __init__(self, params: OracleParams, seed: int = 0, scenario: Scenario | None = None) -> None:
        self.scenario = scenario if scenario is not None else load_scenario(params.scenario)
        self.waypoints = np.asarray(self.scenario.waypoint_array, dtype=np.float64)
        self.values = self.scenario.boids.as_array()
        self.previous: tuple[int, np.ndarray, np.ndarray, Any] | None = None
        self.latest: tuple[int, np.ndarray, np.ndarray, Any] | None = None
        self.current = 0
        self.error = 0.0
        self.published = -1
        self.updates = 0

    def warm_up(self) -> None:
        """Compile the one-tick simulation."""
        pos = np.zeros((1, 2, 2))
        pos[0, 1] = 1.0
        self._advance(pos, np.zeros((1, 2, 2)), np.zeros(1, dtype=np.int64))

    def observe(self, world: Any) -> None:
        self.previous = self.latest
        self.latest = (world.tick, world.defender_pos, world.defender_vel, world.ids)

    def _advance(self, pos: np.ndarray, vel: np.ndarray, index: np.ndarray) -> np.ndarray:
        """One defender-only tick of every world of the batch (B, N, 2) from waypoint ``index`` (B,), in place;
        the positions after it (B, N, 2)."""
        out = np.empty((1, *pos.shape))
        params = np.broadcast_to(self.values, (len(index), len(self.values))).copy()
        kernels.simulate_defenders(pos, vel, index, self.waypoints, params, 1, self.scenario.waypoint_radius, out)
        return out[0]

    def _locate(self) -> None:
        """The current waypoint from the two newest states, when they are one tick apart with the same defenders."""
        (t0, pos0, vel0, ids0), (t1, pos1, _, ids1) = self.previous, self.latest
        same = pos0.shape == pos1.shape and (ids0 is None or ids1 is None or np.array_equal(ids0, ids1))
        if t1 != t0 + 1 or not same or len(pos0) == 0:
            return
        k = len(self.waypoints)
        index = np.arange(k, dtype=np.int64)
        moved = self._advance(np.repeat(pos0[None], k, axis=0), np.repeat(vel0[None], k, axis=0), index)
        errors = np.median(np.linalg.norm(moved - pos1[None], axis=2), axis=1)
        best = int(np.argmin(errors))
        self.current, self.error = int(index[best]), float(errors[best])

    def update(self, clock: Callable[[], float] | None) -> Any | None:
        """The truth at the newest state (its current waypoint located when the state before it is one tick
        older); None when nothing new."""
        if self.latest is None or self.latest[0] == self.published:
            return None
        if self.previous is not None:
            self._locate()
        tick = self.published = self.latest[0]
        self.updates += 1
        return SwarmEstimate(
            header=header(tick_stamp_ns(tick)),
            source_tick=tick,
            parameter_names=list(PARAMETER_NAMES),
            parameter_values=[float(v) for v in self.values],
            waypoint_x=self.waypoints[:, 0].tolist(),
            waypoint_y=self.waypoints[:, 1].tolist(),
            current_waypoint=self.current,
            iteration=self.updates,
            fit_error=self.error,
        )

    def diagnostics(self) -> dict[str, Any]:
        return {"current_waypoint": self.current, "waypoint_match_px": self.error}

    def quality(self, scenario: Scenario, published: list[Any], states: dict[int, np.ndarray]) -> dict[str, Any]:
        """Nothing learned: the truth."""
        return {}
