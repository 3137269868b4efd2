"""What the sequence planner (:mod:`attacker_planner.sequence`) needs from each swarm model, kept between
cycles: the forecast, its measured error by lookahead (:mod:`attacker_planner.audit`) and the hazard built
from them (:mod:`attacker_planner.plan_cost`). Pure: the node passes states, model outputs and a clock.

- :class:`DSSSequence`: the estimated swarm simulated without the attacker (shared by all candidates,
  :class:`~attacker_planner.swarm_forecast.SwarmForecast`, whose simulation is re-anchored on a newer state only
  every ``reanchor_ticks``), its first ``fresh_ticks`` re-simulated from a state at most ``fresh_every`` + 1 ticks
  old (where a few pixels decide, the forecast starts from what is seen now; a 60-tick simulation of 240 defenders
  takes 4.4 ms on one core, a third of the cycle, so it is not redone every tick, and it is built half per cycle,
  so that no cycle pays for all of it), and, for the candidates that come near it, the swarm re-simulated from the
  newest state with the attacker on the candidate's own path up to its arrival (the defenders count it as a
  flock-mate, as the real ones do; with ``local_radius`` only the defenders of its neighbourhood,
  :class:`~attacker_planner.plan_cost.DefenderHazard`). With a clock the two forecasts' building is anytime:
  together they simulate at most ``forecast_share`` (None: unbounded) of the planner's budget a cycle, at the
  measured cost of a simulated defender-tick, at most half of it the fresh first ticks (at 1000 defenders a tick
  of the swarm costs about 0.3 ms, so the unbounded chunks took 10-20 ms of a 12-ms budget).
- :class:`HASSequence`: the newest ellipse forecast, shifted to the current tick however old it is (a late
  forecast is counted, never replaced by naive), widened by its measured error, and for the first
  ``reflex_ticks`` the observed defenders' own forecast (the patrol's flow,
  :class:`~attacker_planner.patrol_flow.PatrolFlow`, or constant velocity), widened by that forecast's
  measured error.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from attacker_planner.audit import ForecastAudit, defender_error, ellipse_error, per_axis_sigma, radial_quantile
from attacker_planner.plan_cost import DefenderHazard, EllipseHazard, extrapolate
from attacker_planner.sequence import SequencePlan, SequencePlanner, smoothed
from attacker_planner.swarm_forecast import SwarmForecast
from swarm_sim import kernels


class MemberForecast(Protocol):
    """The seen defenders' positions over the next ticks, (world, ticks) -> (ticks, N, 2), from what it
    ``observe``-d of every state."""

    def observe(self, tick: int, defender_pos: np.ndarray, defender_vel: np.ndarray) -> None: ...

    def __call__(self, world: Any, ticks: int) -> np.ndarray: ...


class ConstantVelocity:
    """The seen defenders of ``world`` moved on at constant velocity (:func:`extrapolate`); learns nothing."""

    def observe(self, tick: int, defender_pos: np.ndarray, defender_vel: np.ndarray) -> None:
        pass

    def __call__(self, world: Any, ticks: int) -> np.ndarray:
        return extrapolate(world.defender_pos, world.defender_vel, ticks)


BASE_SIGMA = 0.3
"""px of position error assumed even at lookahead 0 (the forecast's error is measured on top of it)."""


def tracks_sigma(world: Any) -> float:
    """The tracks' own position error, px per axis (sensing mode, ARCHITECTURE.md section 11): the median of
    the snapshot's per-track standard deviations; 0 for the simulator's exact states. A forecast's error is
    measured from lookahead 0 up (:class:`~attacker_planner.audit.ForecastAudit`, interpolated from nothing at
    0 to its first lag), so the position error a track has already at lookahead 0 is put under it:
    σ_t = sqrt(σ_t² + s²) (:func:`under`)."""
    sigma = world.position_sigma
    return 0.0 if sigma is None or len(sigma) == 0 else float(np.median(sigma))


def under(sigma: np.ndarray, floor: float) -> np.ndarray:
    """σ_t with the error ``floor`` (px) under it, sqrt(σ_t² + floor²)."""
    return np.hypot(sigma, floor)


DSS_DISCOUNT = 0.99
HAS_DISCOUNT = 0.995
"""Per-tick discount γ of the risk ahead (:func:`~attacker_planner.plan_cost.expected_captures`) with each
model: the plan is made again every tick, so the risk far ahead is one the attacker can still turn away
from; γ^t is the weight of lookahead t. Why the two differ: docs/evidence.md."""

DSS_DEPARTURE_PX = 5.0
"""With DSS, γ's lookahead starts at the plan's departure, the first tick it is this many px nearer the target
than the attacker is now (:attr:`~attacker_planner.sequence.SequencePlanner.departure_px`), so that holding
first does not make a dash's risk cheaper; HAS counts from the plan's first tick. Evidence: docs/evidence.md."""


def interaction_forecast(
    defender_pos: np.ndarray,
    defender_vel: np.ndarray,
    current_waypoint: int,
    waypoints: np.ndarray,
    params: np.ndarray,
    attacker_pos: np.ndarray,
    attacker_vel: np.ndarray,
    accels: np.ndarray,
    waypoint_radius: float = 5.0,
    members: np.ndarray | None = None,
) -> np.ndarray:
    """Defender positions (T, k, M, 2) of k worlds from one state, the attacker applying ``accels`` (T, k, 2)
    in world k and the defenders ``members`` (indices; None: all N) seeing it
    (:func:`swarm_sim.kernels.simulate_with_attacker`)."""
    ticks, k = accels.shape[0], accels.shape[1]
    defender_pos, defender_vel = np.asarray(defender_pos, np.float64), np.asarray(defender_vel, np.float64)
    if members is not None:
        defender_pos, defender_vel = defender_pos[members], defender_vel[members]
    pos = np.repeat(defender_pos[None], k, axis=0)
    vel = np.repeat(defender_vel[None], k, axis=0)
    out = np.empty((ticks, k, *pos.shape[1:]))
    kernels.simulate_with_attacker(
        pos,
        vel,
        np.full(k, current_waypoint, dtype=np.int64),
        np.asarray(waypoints, np.float64),
        np.repeat(np.asarray(params, np.float64)[None], k, axis=0),
        np.repeat(np.asarray(attacker_pos, np.float64)[None], k, axis=0),
        np.repeat(np.asarray(attacker_vel, np.float64)[None], k, axis=0),
        np.ascontiguousarray(accels, dtype=np.float64),
        waypoint_radius,
        out,
    )
    return out


def joined(first: np.ndarray, then: np.ndarray, buffer: np.ndarray | None = None) -> np.ndarray:
    """The forecast ticks of ``first`` (T1, N1, 2) followed by those of ``then`` (T2, N2, 2), each of at least
    one defender, written into ``buffer`` where it is large enough (a new array otherwise). Forecasts anchored
    on tracks of different frames may hold different numbers of defenders
    (:class:`~attacker_planner.swarm_forecast.SwarmForecast`); the part with fewer is padded with copies of its
    first defender, which changes no clearance."""
    ticks, width = len(first) + len(then), max(first.shape[1], then.shape[1])
    fits = buffer is not None and buffer.shape[0] >= ticks and buffer.shape[1] == width
    out = buffer[:ticks] if fits else np.empty((ticks, width, 2))
    for rows, part in ((out[: len(first)], first), (out[len(first) :], then)):
        rows[:, : part.shape[1]] = part
        rows[:, part.shape[1] :] = part[:, :1]
    return out


def _plan(planner: SequencePlanner, world: Any, hazard, clock: Callable | None, started: float | None):
    """The planner's cycle from a world state (WorldArrays) against ``hazard``."""
    state = (world.tick, world.attacker_pos, world.attacker_vel, world.target, world.target_radius)
    return planner.plan(*state, hazard, clock, started)


@dataclass
class DSSSequence:
    """Sequence planning on a DSS estimate (params, waypoints, current waypoint index)."""

    planner: SequencePlanner
    interaction: bool = True
    interaction_ticks: int = 90
    reanchor_ticks: int = 60
    chunk: int = 40
    fresh_ticks: int = 60
    fresh_every: int = 3
    forecast_share: float | None = 0.3
    local_radius: float | None = 220.0
    forecast: SwarmForecast = field(init=False)
    near: SwarmForecast = field(init=False)
    audit: ForecastAudit = field(init=False)
    defender_tick_s_: float = field(default=0.0, init=False)
    """Measured seconds per simulated defender-tick of the forecasts (moving average)."""
    joined_: np.ndarray | None = field(default=None, init=False, repr=False)
    """The joined forecast of the last cycle, whose memory the next one reuses (scratch, not learned state:
    a cycle's hazard is not kept past it)."""

    def __post_init__(self) -> None:
        self.forecast = SwarmForecast(self.planner.horizon, self.reanchor_ticks, chunk=self.chunk)
        self.near = SwarmForecast(self.fresh_ticks, self.fresh_every, chunk=self.fresh_ticks // 2, exact_count=True)
        self.audit = ForecastAudit(defender_error)

    def observe(
        self, tick: int, defender_pos: np.ndarray, defender_vel: np.ndarray, ids: np.ndarray | None = None
    ) -> None:
        """Measure the forecasts made earlier against the swarm observed at ``tick`` (``ids``: its tracks')."""
        self.audit.observe(tick, defender_pos, ids)

    def plan(self, world: Any, output: dict[str, Any], clock: Callable | None) -> SequencePlan:
        """A plan against the estimate ``output`` (params, waypoints, current waypoint index)."""
        started = clock() if clock is not None else None
        params, waypoints, current = output["params"].as_array(), output["waypoints"], output["current"]
        state = (world.tick, world.defender_pos, world.defender_vel, current, waypoints, params)
        bounded = clock is not None and self.forecast_share is not None
        allowance = self._allowance(len(world.defender_pos)) if bounded else None
        near = None
        if self.fresh_ticks and len(world.defender_pos):
            near = self._timed(self.near, state, None if allowance is None else -(-allowance // 2), clock)
        spent = 0 if near is None else self.near.simulated_
        defenders = self._timed(self.forecast, state, None if allowance is None else max(1, allowance - spent), clock)
        fresh = min(self.fresh_ticks, len(defenders))
        if fresh and near is not None:
            defenders = self.joined_ = joined(near[:fresh], defenders[fresh:], self.joined_)
        self.audit.record(world.tick, defenders, world.ids)

        def resimulate(accels: np.ndarray, members: np.ndarray | None = None) -> np.ndarray:
            return interaction_forecast(
                world.defender_pos,
                world.defender_vel,
                current,
                waypoints,
                params,
                world.attacker_pos,
                world.attacker_vel,
                accels,
                self.forecast.waypoint_radius,
                members,
            )

        hazard = DefenderHazard(
            defenders,
            under(BASE_SIGMA + self.audit.margin(self.planner.horizon), radial_quantile(tracks_sigma(world))),
            world.capture_radius,
            interaction=resimulate if self.interaction and len(world.defender_pos) else None,
            interaction_ticks=self.interaction_ticks,
            defenders=len(world.defender_pos),
            local_radius=self.local_radius,
        )
        return _plan(self.planner, world, hazard, clock, started)

    def _allowance(self, defenders: int) -> int:
        """Ticks the forecasts may simulate this cycle for their fresh runs (module docstring)."""
        if self.defender_tick_s_ <= 0.0:
            return self.chunk  # not measured yet
        budget = self.forecast_share * self.planner.budget_s
        return max(1, int(budget / (self.defender_tick_s_ * max(defenders, 1))))

    def _timed(self, forecast: SwarmForecast, state: tuple, most: int | None, clock: Callable | None) -> np.ndarray:
        """``forecast``'s positions, measuring the cost of its simulated ticks on ``clock``."""
        t0 = clock() if clock is not None else 0.0
        out = forecast.positions(*state, most=most)
        if clock is not None and forecast.simulated_:
            per = (clock() - t0) / (forecast.simulated_ * max(len(state[1]), 1))
            self.defender_tick_s_ = smoothed(self.defender_tick_s_, per)
        return out


@dataclass
class HASSequence:
    """Sequence planning on a HAS ellipse forecast (entry i: the ellipse of source tick + i + 1), with the
    observed defenders forecast for ``reflex_ticks`` where a few ticks decide; both widened by their own
    error, measured on-line (``audit``: the ellipse's, ``reflex_audit``: the members forecast's, its 90th
    percentile distance read as a per-axis σ, :func:`~attacker_planner.audit.per_axis_sigma`). ``members``
    is that forecast of the seen defenders: learned from the patrol's flow
    (:class:`~attacker_planner.patrol_flow.PatrolFlow`), constant velocity, or another (the offline loop's
    exact one, :class:`swarm_infiltration.experiments.offline.OfflineEpisode`)."""

    planner: SequencePlanner
    c_prime: float
    reflex_ticks: int = 40
    members: MemberForecast = field(default_factory=ConstantVelocity)
    stale_ticks: int = 120
    audit: ForecastAudit = field(init=False)
    reflex_audit: ForecastAudit = field(init=False)
    stale_: int = 0

    def __post_init__(self) -> None:
        self.audit = ForecastAudit(ellipse_error)
        lags = tuple(lag for lag in (5, 10, 20, 30, 45, 60, 90) if lag < self.reflex_ticks) + (self.reflex_ticks,)
        self.reflex_audit = ForecastAudit(defender_error, lags=lags, every=5, prior_per_tick=0.3)

    def observe(
        self, tick: int, defender_pos: np.ndarray, defender_vel: np.ndarray, ids: np.ndarray | None = None
    ) -> None:
        self.audit.observe(tick, defender_pos, ids)
        self.reflex_audit.observe(tick, defender_pos, ids)
        self.members.observe(tick, defender_pos, defender_vel)

    def ellipses(self, tick: int, source_tick: int, forecast: np.ndarray) -> np.ndarray:
        """The forecast's ellipses for ticks tick+1 .. tick+H (the last one held beyond its end)."""
        ahead = tick - source_tick
        index = np.clip(np.arange(ahead, ahead + self.planner.horizon), 0, len(forecast) - 1)
        return forecast[index]

    def plan(self, world: Any, output: dict[str, Any], clock: Callable | None) -> SequencePlan:
        """A plan against the forecast ``output`` (its source tick and ellipses); one more than
        ``stale_ticks`` old is counted, and used."""
        started = clock() if clock is not None else None
        source_tick, forecast = output["tick"], output["forecast"]
        if world.tick - source_tick > self.stale_ticks:
            self.stale_ += 1
        ellipses = self.ellipses(world.tick, source_tick, forecast)
        self.audit.record(world.tick, ellipses, world.ids)
        reflex = self.members(world, self.reflex_ticks)
        self.reflex_audit.record(world.tick, reflex, world.ids)
        hazard = EllipseHazard(
            ellipses,
            self.audit.margin(self.planner.horizon),
            len(world.defender_pos),
            self.c_prime,
            world.capture_radius,
            reflex,
            under(BASE_SIGMA + per_axis_sigma(self.reflex_audit.margin(self.reflex_ticks)), tracks_sigma(world)),
        )
        return _plan(self.planner, world, hazard, clock, started)
