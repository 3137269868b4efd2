"""What the sequence planner (:mod:`attacker_planner.sequence`) needs from each swarm model, kept between
cycles: the forecast, its measured error by lookahead (:mod:`attacker_planner.audit`) and the hazard built
from them (:mod:`attacker_planner.plan_cost`). Pure: the node passes states, model outputs and a clock.

- :class:`DSSSequence`: the estimated swarm simulated without the attacker (shared by all candidates,
  :class:`~attacker_planner.swarm_forecast.SwarmForecast`, whose simulation is re-anchored on a newer state
  only every ``reanchor_ticks``), its first ``fresh_ticks`` re-simulated from a state at most
  ``fresh_every`` + 1 ticks old (where a few pixels decide, the forecast starts from what is seen now; a
  60-tick simulation of 240 defenders takes 4.4 ms on one core, a third of the cycle, so it is not redone
  every tick, and it is built half per cycle, so that no cycle pays for all of it), and, for the candidates
  that come near it, the swarm re-simulated from the newest state with the attacker on the candidate's own
  path up to its arrival (the defenders count it as a flock-mate, as the real ones do).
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
from attacker_planner.sequence import SequencePlan, SequencePlanner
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
) -> np.ndarray:
    """Defender positions (T, k, N, 2) of k worlds from one state, the attacker applying ``accels`` (T, k, 2)
    in world k and the defenders seeing it (:func:`swarm_sim.kernels.simulate_with_attacker`)."""
    ticks, k = accels.shape[0], accels.shape[1]
    pos = np.repeat(np.asarray(defender_pos, np.float64)[None], k, axis=0)
    vel = np.repeat(np.asarray(defender_vel, np.float64)[None], k, axis=0)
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


def joined(first: np.ndarray, then: np.ndarray) -> np.ndarray:
    """The forecast ticks of ``first`` (T1, N1, 2) followed by those of ``then`` (T2, N2, 2), each of at least
    one defender. Forecasts anchored on tracks of different frames may hold different numbers of defenders
    (:class:`~attacker_planner.swarm_forecast.SwarmForecast`); the part with fewer is padded with copies of its
    first defender, which changes no clearance."""
    width = max(first.shape[1], then.shape[1])

    def padded(part: np.ndarray) -> np.ndarray:
        extra = np.repeat(part[:, :1], width - part.shape[1], axis=1)
        return np.concatenate([part, extra], axis=1)

    return np.concatenate([padded(first), padded(then)])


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
    forecast: SwarmForecast = field(init=False)
    near: SwarmForecast = field(init=False)
    audit: ForecastAudit = field(init=False)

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
        defenders = self.forecast.positions(*state)
        fresh = min(self.fresh_ticks, len(defenders))
        if fresh and len(world.defender_pos):
            defenders = joined(self.near.positions(*state)[:fresh], defenders[fresh:])
        self.audit.record(world.tick, defenders, world.ids)

        def resimulate(accels: np.ndarray) -> np.ndarray:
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
            )

        hazard = DefenderHazard(
            defenders,
            under(BASE_SIGMA + self.audit.margin(self.planner.horizon), radial_quantile(tracks_sigma(world))),
            world.capture_radius,
            interaction=resimulate if self.interaction and len(world.defender_pos) else None,
            interaction_ticks=self.interaction_ticks,
        )
        return _plan(self.planner, world, hazard, clock, started)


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
