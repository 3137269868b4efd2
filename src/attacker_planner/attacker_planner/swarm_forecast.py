"""The DSS planner's view of the swarm's future: one simulation of the estimated swarm serves all rollouts
(the swarm's future does not depend on the attacker's action in the model), and it is reused by the next
cycles. As time advances the simulation is extended by the ticks that passed; meanwhile a fresh one,
anchored on a newer observed state, is built ``chunk`` ticks per cycle and replaces it once complete, so
that no cycle pays for a whole re-simulation. Only a forecast older than ``max_age_ticks``, or of another
swarm, is redone at once. In sensing mode (ARCHITECTURE.md section 11) the number of tracks changes from frame
to frame; a forecast of the defenders tracked a moment ago is still one of them, so a new count is not another
swarm: the forecast in use is kept, and a fresh one anchored on the newest tracks is built at once, ``chunk`` ticks
a cycle, as when it ages (a forecast of no defenders is redone at once when some are tracked). With
``exact_count`` a new count is redone at once instead: for a short forecast whose first ticks must hold every
defender tracked now."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from swarm_sim import kernels


@dataclass
class _Run:
    """A simulation in progress: its first tick, the positions so far and the state after the last one."""

    start_tick: int
    positions: list[np.ndarray]
    pos: np.ndarray
    vel: np.ndarray
    idx: np.ndarray
    params: np.ndarray
    ticks: int = 0

    def extend(self, waypoints: np.ndarray, ticks: int, waypoint_radius: float) -> None:
        out = np.empty((ticks, 1, *self.pos.shape[1:]))
        kernels.simulate_defenders(
            self.pos, self.vel, self.idx, waypoints, self.params[None], ticks, waypoint_radius, out
        )
        self.positions.append(out[:, 0])
        self.ticks += ticks

    def window(self, tick: int, horizon: int) -> np.ndarray:
        if len(self.positions) > 1:
            self.positions = [np.concatenate(self.positions)]
        offset = tick - self.start_tick
        return self.positions[0][offset : offset + horizon]


@dataclass
class SwarmForecast:
    horizon: int = 800
    reanchor_ticks: int = 60
    max_age_ticks: int = 240
    chunk: int = 100
    parameter_tolerance: float = 0.5
    waypoint_radius: float = 5.0
    exact_count: bool = False
    current_: _Run | None = None
    pending_: _Run | None = None
    waypoints_: np.ndarray | None = None
    full_simulations_: int = field(default=0)

    def _start(self, tick, defender_pos, defender_vel, current_waypoint, params) -> _Run:
        return _Run(
            tick,
            [],
            defender_pos[None].astype(np.float64, copy=True),
            defender_vel[None].astype(np.float64, copy=True),
            np.array([current_waypoint], dtype=np.int64),
            params.copy(),
        )

    def _usable(self, run: _Run | None, tick: int, n: int, params: np.ndarray, waypoints: np.ndarray) -> bool:
        return (
            run is not None
            and 0 <= tick - run.start_tick <= self.max_age_ticks
            and (run.pos.shape[1] == n or (run.pos.shape[1] > 0 and not self.exact_count))
            and self.waypoints_ is not None
            and np.array_equal(self.waypoints_, waypoints)
            and float(np.max(np.abs(run.params - params))) <= self.parameter_tolerance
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
        """Predicted defender positions for ticks tick+1 .. tick+horizon, shape (horizon, M, 2): the M defenders
        of the state the forecast in use was anchored on (M = N but for a count that changed since, module
        docstring)."""
        params = np.asarray(params, dtype=np.float64)
        waypoints = np.asarray(waypoints, dtype=np.float64)
        n = len(defender_pos)
        if not self._usable(self.current_, tick, n, params, waypoints):
            self.waypoints_ = waypoints.copy()
            self.current_ = self._start(tick, defender_pos, defender_vel, current_waypoint, params)
            self.current_.extend(waypoints, self.horizon, self.waypoint_radius)
            self.pending_ = None
            self.full_simulations_ += 1
            return self.current_.window(tick, self.horizon)
        recount = self.current_.pos.shape[1] != n
        if self.pending_ is None and (recount or tick - self.current_.start_tick >= self.reanchor_ticks):
            self.pending_ = self._start(tick, defender_pos, defender_vel, current_waypoint, params)
        if self.pending_ is not None:
            needed = tick - self.pending_.start_tick + self.horizon
            self.pending_.extend(waypoints, min(self.chunk, needed - self.pending_.ticks), self.waypoint_radius)
            if self.pending_.ticks >= needed:
                if self.pending_.pos.shape[1] > 0 or n == 0:  # never a run of no defenders while some are tracked
                    self.current_ = self.pending_
                self.pending_ = None
        run = self.current_
        missing = tick - run.start_tick + self.horizon - run.ticks
        if missing > 0:
            run.extend(waypoints, missing, self.waypoint_radius)
        return run.window(tick, self.horizon)
