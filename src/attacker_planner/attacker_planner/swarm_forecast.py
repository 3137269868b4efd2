"""The DSS planner's view of the swarm's future: one simulation of the estimated swarm serves all rollouts
(the swarm's future does not depend on the attacker's action in the model), and it is reused by the next
cycles: as time advances, the simulation is only extended by the ticks that passed, and it is re-anchored
on the newest observed state every ``reanchor_ticks`` or when the estimate changes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarm_sim import kernels


@dataclass
class SwarmForecast:
    horizon: int = 800
    reanchor_ticks: int = 60
    parameter_tolerance: float = 0.5
    waypoint_radius: float = 5.0
    start_tick_: int = -1
    positions_: np.ndarray | None = None
    state_: tuple | None = None
    key_: tuple | None = None
    full_simulations_: int = 0

    def _simulate(self, pos, vel, idx, waypoints, params, ticks) -> np.ndarray:
        out = np.empty((ticks, 1, *pos.shape[1:]))
        kernels.simulate_defenders(pos, vel, idx, waypoints, params, ticks, self.waypoint_radius, out)
        return out[:, 0]

    def _same_model(self, params: np.ndarray, waypoints: np.ndarray) -> bool:
        if self.key_ is None:
            return False
        old_params, old_waypoints = self.key_
        return (
            old_waypoints.shape == waypoints.shape
            and np.array_equal(old_waypoints, waypoints)
            and float(np.max(np.abs(old_params - params))) <= self.parameter_tolerance
        )

    def positions(
        self,
        tick: int,
        defender_pos: np.ndarray,
        defender_vel: np.ndarray,
        current_waypoint: int,
        waypoints: np.ndarray,
        params: np.ndarray,
    ) -> np.ndarray:
        """Predicted defender positions for ticks tick+1 .. tick+horizon, shape (horizon, N, 2)."""
        params = np.asarray(params, dtype=np.float64)
        waypoints = np.asarray(waypoints, dtype=np.float64)
        age = tick - self.start_tick_
        fresh = (
            self.positions_ is None
            or not 0 <= age <= self.reanchor_ticks
            or self.positions_.shape[1] != len(defender_pos)
            or not self._same_model(params, waypoints)
        )
        if fresh:
            pos = defender_pos[None].astype(np.float64, copy=True)
            vel = defender_vel[None].astype(np.float64, copy=True)
            idx = np.array([current_waypoint], dtype=np.int64)
            self.positions_ = self._simulate(pos, vel, idx, waypoints, params[None], self.horizon)
            self.state_ = (pos, vel, idx)
            self.start_tick_, self.key_ = tick, (params, waypoints)
            self.full_simulations_ += 1
            return self.positions_
        missing = age + self.horizon - len(self.positions_)
        if missing > 0:
            pos, vel, idx = self.state_
            tail = self._simulate(pos, vel, idx, waypoints, self.key_[0][None], missing)
            self.positions_ = np.concatenate([self.positions_, tail])
        return self.positions_[age : age + self.horizon]
