"""The swarm models behind one shape (:class:`swarm_models.registry.SwarmModel`): HAS (paper section 3.1) and
DSS (section 3.2) as the model node and the offline loop run them: observe every admitted state, update from
the newest one, publish the output as its message, report diagnostics and, against the truth, how well they
learned. Their settings are the parameters dataclasses :class:`HASParams` and :class:`DSSParams`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm_models.dss import DSSModel
from swarm_models.has.ellipse import PAPER_CONFIDENCE
from swarm_models.quality import LEAD_SECONDS, dss_errors, has_coverage, route_error
from swarm_msgs_py.convert import EllipseSeries, SwarmEstimate, header, pack_ellipse_forecast, unpack_ellipse_forecast
from swarm_msgs_py.settings import setting
from swarm_sim.scenario import TICKS_PER_SECOND, Scenario, tick_stamp_ns


@dataclass(frozen=True)
class HASParams:
    """HAS's settings (paper 4.2.2)."""

    horizon_ticks: int = setting(800, "HAS forecast length (the planner's h)", low=10)
    confidence: float = setting(PAPER_CONFIDENCE, "HAS ellipse confidence (chi2, 2 dof)", low=0.5, high=0.99999999)
    window: int = setting(40, "HAS refit window, samples", low=10)
    t_mu: float = setting(0.15, "HAS switch threshold on the mean", low=0.0)
    t_sigma: float = setting(0.40, "HAS switch threshold on the std", low=0.0)
    budget_ms: float = setting(
        100.0,
        "HAS: bound of one update (fits stop at it; a late update jumps to the newest sample); 0: every sample "
        "one update, in order, whatever it takes (replays then give the same forecasts)",
        low=0.0,
    )


@dataclass(frozen=True)
class DSSParams:
    """DSS's settings (paper 4.2.2)."""

    observe_ticks: int = setting(1000, "DSS waypoint-learning phase l, ticks", low=1)
    simulations: int = setting(20, "DSS n", low=2)
    sim_horizon: int = setting(20, "DSS e, ticks", low=1)
    waypoints: str = setting(
        "inferred",
        "DSS waypoints: inferred from consecutive states (ours), or centroid (the paper's W~ only)",
        choices=("inferred", "centroid"),
    )


class HASModel:
    """HAS: the ellipse of every state with at least two defenders, forecast by ARIMA after each new sample."""

    def __init__(self, params: HASParams, seed: int = 0) -> None:
        from swarm_models.has.forecast import EllipseForecaster  # statsmodels: a second to import

        self.params = params
        self.forecaster = EllipseForecaster(
            confidence=params.confidence,
            window=params.window,
            horizon_ticks=params.horizon_ticks,
            t_mu=params.t_mu,
            t_sigma=params.t_sigma,
            budget_s=params.budget_ms / 1e3,
        )

    def warm_up(self) -> None:
        """Nothing to compile: statsmodels is not numba."""

    def observe(self, world: Any) -> None:
        if len(world.defender_pos) >= 2:
            self.forecaster.observe(world.defender_pos, world.tick)

    def update(self, clock: Callable[[], float] | None) -> Any | None:
        """One update (bounded by ``budget_ms`` on ``clock`` when it is above 0); the new EllipseForecast."""
        has = self.forecaster
        if not has.update(clock if self.params.budget_ms > 0 else None):
            return None
        tick = has.forecast_tick_
        series = EllipseSeries(tick, tick_stamp_ns(tick), np.asarray(has.history_[-1]), has.predict())
        return pack_ellipse_forecast(series)

    def diagnostics(self) -> dict[str, Any]:
        has = self.forecaster
        return {
            "fit_failures": has.failures_,
            "order_switches": has.switches_,
            "samples": len(has.history_),
            "fit_cutoffs": has.cutoffs_,
            "samples_skipped": has.samples_skipped_,
            "refits_skipped": has.refits_skipped_,
            "forecasts_held": has.held_,
        }

    def quality(self, scenario: Scenario, published: list[Any], states: dict[int, np.ndarray]) -> dict[str, Any]:
        """The ellipses' coverage of the true defenders (paper figure 8b), now and 1, 5 and 13 s ahead."""
        coverage = has_coverage(states, [unpack_ellipse_forecast(m) for m in published])
        out = {"coverage_observed": coverage["observed_mean"]}
        out.update({f"coverage_{s}s": coverage[f"predicted_{s}s_mean"] for s in LEAD_SECONDS})
        return out


class DSSSwarmModel:
    """DSS-1 or DSS-3 (``variant``): one parameter-learning iteration per update after the observation phase."""

    learning_s = 60.0
    """When :meth:`quality` reads the learned parameters: this long after the observation phase."""

    def __init__(self, params: DSSParams, seed: int = 0, variant: str = "dss1") -> None:
        self.params = params
        self.dss = DSSModel(
            variant,
            seed=seed,
            observe_ticks=params.observe_ticks,
            horizon=params.sim_horizon,
            simulations=params.simulations,
            infer_waypoints=params.waypoints == "inferred",
        )

    def warm_up(self) -> None:
        self.dss.learner.warm_up()

    def observe(self, world: Any) -> None:
        self.dss.observe(world.tick, world.defender_pos, world.defender_vel, world.ids)

    def update(self, clock: Callable[[], float] | None) -> Any | None:
        """One learning iteration on the newest state; the new SwarmEstimate."""
        if not self.dss.iterate():
            return None
        learner = self.dss.learner
        wps, current = self.dss.estimated_waypoints()
        tick = self.dss.states_[-1][0]
        return SwarmEstimate(
            header=header(tick_stamp_ns(tick)),
            source_tick=tick,
            parameter_names=list(learner.estimate_),
            parameter_values=[float(v) for v in learner.estimate_.values()],
            waypoint_x=wps[:, 0].tolist(),
            waypoint_y=wps[:, 1].tolist(),
            current_waypoint=current,
            iteration=learner.iteration_,
            fit_error=learner.error_ if np.isfinite(learner.error_) else 0.0,
        )

    def diagnostics(self) -> dict[str, Any]:
        dss = self.dss
        return {
            "iteration": dss.learner.iteration_,
            "fit_error": dss.learner.error_,
            "drive_target_error_px": dss.target.error_,
            "waypoints_inferred": len(dss.tracker.waypoints) if dss.tracker.complete_ else 0,
            "waypoint_inferences_rejected": dss.tracker.rejected_,
            "waypoint_route_restarts": dss.tracker.restarts_,
            **{f"estimate.{k}": v for k, v in dss.learner.estimate_.items()},
        }

    def quality(self, scenario: Scenario, published: list[Any], states: dict[int, np.ndarray]) -> dict[str, Any]:
        """Waypoints found and parameter errors :attr:`learning_s` after the observation phase (or at the end)."""
        until = self.params.observe_ticks + int(self.learning_s * TICKS_PER_SECOND)
        learned = [m for m in published if m.source_tick <= until] or published[:1]
        errors = dss_errors(learned, scenario.boids) if learned else {}
        truth = np.unique(scenario.waypoint_array, axis=0)
        tracker, wtilde = self.dss.tracker, self.dss.waypoints.waypoints_
        out: dict[str, Any] = {
            "learning_s": (learned[-1].source_tick - self.params.observe_ticks) / TICKS_PER_SECOND if learned else None,
            "waypoints_inferred": bool(tracker.complete_),
            "inferred_error_px": route_error(truth, np.asarray(tracker.waypoints)) if tracker.complete_ else None,
            "wtilde_error_px": route_error(truth, wtilde) if wtilde is not None else None,
        }
        for name in self.dss.learner.learned:
            out[f"nse_{name}"] = errors[name]["nse_final"] if name in errors else None
        return out


def dss1(params: DSSParams, seed: int = 0) -> DSSSwarmModel:
    """DSS-1: learns r_s (paper 4.2.2)."""
    return DSSSwarmModel(params, seed, "dss1")


def dss3(params: DSSParams, seed: int = 0) -> DSSSwarmModel:
    """DSS-3: learns r_s, r_a and r_c (paper 4.2.2)."""
    return DSSSwarmModel(params, seed, "dss3")
