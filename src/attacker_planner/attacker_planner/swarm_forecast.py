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
defender tracked now.

Anytime (``most``, the ticks a call may simulate beyond extending the forecast in use, which the planner sets from
its budget and the measured cost of a tick): the fresh forecast is then built at most ``most`` ticks a call, and
neither a new estimate (parameters or waypoints) nor age makes the whole horizon be redone at once. The forecast in
use, simulated with the estimate it was started on, stays the best one there is until the fresh one, on the
estimate of its start, is complete; a newer estimate then starts the next one. At 1000 defenders the sequence
planner's whole forecast (its 240-tick horizon and the 60 fresh ticks) takes 100-160 ms on one core, as its first
cycle shows (docs/scaling.md)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from swarm_sim import kernels


@dataclass
class _Run:
    """A simulation in progress: the tick of its first row, the estimate it simulates, the positions so far
    (the first ``ticks`` rows of ``buffer``) and the state after the last one. Rows before the tick a window
    is read at are never read again: they make room when the buffer is full (no cycle pays for copying a
    whole horizon but the one that fills it, once per its length)."""

    start_tick: int
    waypoints: np.ndarray
    params: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    idx: np.ndarray
    buffer: np.ndarray
    ticks: int = 0

    def extend(self, ticks: int, waypoint_radius: float, tick: int) -> None:
        """Simulate ``ticks`` more, the rows before ``tick``'s making room if the buffer is full."""
        if self.ticks + ticks > len(self.buffer):
            drop = max(0, min(tick - self.start_tick, self.ticks))
            kept = self.ticks - drop
            if kept + ticks > len(self.buffer):
                grown = np.empty((2 * (kept + ticks), *self.buffer.shape[1:]))
                grown[:kept] = self.buffer[drop : self.ticks]
                self.buffer = grown
            else:
                self.buffer[:kept] = self.buffer[drop : self.ticks]
            self.start_tick, self.ticks = self.start_tick + drop, kept
        out = self.buffer[self.ticks : self.ticks + ticks, None]
        kernels.simulate_defenders(
            self.pos, self.vel, self.idx, self.waypoints, self.params[None], ticks, waypoint_radius, out
        )
        self.ticks += ticks

    def window(self, tick: int, horizon: int) -> np.ndarray:
        offset = tick - self.start_tick
        return self.buffer[offset : min(offset + horizon, self.ticks)]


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
    full_simulations_: int = field(default=0)
    simulated_: int = field(default=0)
    """Ticks the last call simulated (the fresh forecast's and the extension of the one in use)."""

    def _start(self, tick, defender_pos, defender_vel, current_waypoint, waypoints, params) -> _Run:
        n = len(defender_pos)
        return _Run(
            tick,
            waypoints.copy(),
            params.copy(),
            defender_pos[None].astype(np.float64, copy=True),
            defender_vel[None].astype(np.float64, copy=True),
            np.array([current_waypoint], dtype=np.int64),
            np.empty((2 * self.horizon + self.reanchor_ticks, n, 2)),
        )

    def _same_estimate(self, run: _Run, params: np.ndarray, waypoints: np.ndarray) -> bool:
        return (
            np.array_equal(run.waypoints, waypoints)
            and float(np.max(np.abs(run.params - params), initial=0.0)) <= self.parameter_tolerance
        )

    def _usable(self, run: _Run | None, tick: int, n: int, anytime: bool) -> bool:
        """Whether ``run`` may still serve (a new estimate and age are handled by the caller)."""
        return (
            run is not None
            and tick - run.start_tick >= 0
            and (run.pos.shape[1] == n or (run.pos.shape[1] > 0 and not self.exact_count))
            and (anytime or tick - run.start_tick <= self.max_age_ticks)
        )

    def positions(
        self,
        tick: int,
        defender_pos: np.ndarray,
        defender_vel: np.ndarray,
        current_waypoint: int,
        waypoints: np.ndarray,
        params: np.ndarray,
        most: int | None = None,
    ) -> np.ndarray:
        """Predicted defender positions for ticks tick+1 .. tick+horizon, shape (horizon, M, 2): the M defenders
        of the state the forecast in use was anchored on (M = N but for a count that changed since, module
        docstring); ``most``: the ticks this call may simulate for a fresh forecast (None: unbounded)."""
        params = np.asarray(params, dtype=np.float64)
        waypoints = np.asarray(waypoints, dtype=np.float64)
        n = len(defender_pos)
        anytime = most is not None
        self.simulated_ = 0
        run = self.current_
        if not self._usable(run, tick, n, anytime) or (not anytime and not self._same_estimate(run, params, waypoints)):
            self.current_ = self._start(tick, defender_pos, defender_vel, current_waypoint, waypoints, params)
            self.current_.extend(self.horizon, self.waypoint_radius, tick)
            self.pending_ = None
            self.full_simulations_ += 1
            self.simulated_ = self.horizon
            return self.current_.window(tick, self.horizon)
        stale = (
            run.pos.shape[1] != n
            or tick - run.start_tick >= self.reanchor_ticks
            or not self._same_estimate(run, params, waypoints)
        )
        if self.pending_ is None and stale:
            self.pending_ = self._start(tick, defender_pos, defender_vel, current_waypoint, waypoints, params)
        if self.pending_ is not None:
            needed = tick - self.pending_.start_tick + self.horizon
            ticks = min(self.chunk, needed - self.pending_.ticks, self.chunk if most is None else most)
            if ticks > 0:
                self.pending_.extend(ticks, self.waypoint_radius, tick)
                self.simulated_ = ticks
            if self.pending_.ticks >= needed:
                if self.pending_.pos.shape[1] > 0 or n == 0:  # never a run of no defenders while some are tracked
                    self.current_ = self.pending_
                self.pending_ = None
        run = self.current_
        missing = tick - run.start_tick + self.horizon - run.ticks
        if missing > 0:
            run.extend(missing, self.waypoint_radius, tick)
            self.simulated_ += missing
        return run.window(tick, self.horizon)
