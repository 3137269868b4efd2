"""``ros2 run swarm_models model`` (``swarm-model``): learns the swarm on-line and publishes the model.

``model:=has`` publishes /swarm_model/ellipses (EllipseForecast) after every update on new samples of the
ellipse series (paper 3.1), each bounded by ``budget_ms``; ``model:=dss1`` / ``dss3`` publishes
/swarm_model/estimate (SwarmEstimate) after every learning iteration (paper 3.2). Each cycle starts from the
newest state; all states are kept in a deep reader queue, so the learners never miss one while a cycle runs.
States that do not fit the episode (older ticks, another swarm size, ...: :mod:`swarm_sim.admission`) are
dropped and counted by cause.
Cycle times, fit failures, cut-offs and order switches (HAS), the estimates, the drive target's error and the
waypoint inference's counts (DSS) go to /diagnostics. ``waypoints:=centroid`` makes DSS use only the paper's
W~ (see :mod:`swarm_models.dss`).
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numba
import numpy as np

from swarm_models.dss import DSSModel
from swarm_models.has.forecast import EllipseForecaster
from swarm_msgs_py.convert import (
    EllipseForecast,
    EllipseSeries,
    SwarmEstimate,
    WorldState,
    header,
    pack_ellipse_forecast,
)
from swarm_msgs_py.diagnostics import OK, WARN, DiagnosticArray, RollingStats, diagnostic_array
from swarm_msgs_py.runtime import (
    QOS_DEFAULT,
    QOS_RELIABLE_LATEST,
    Node,
    ParameterDescriptor,
    ParameterSpec,
    QoSProfile,
    run_node,
)
from swarm_sim.admission import Episode
from swarm_sim.scenario import tick_stamp_ns

STATE_QUEUE = QoSProfile(depth=256)
"""Deep enough to hold every state that arrives while a learning cycle runs."""

PARAMETERS = (
    ParameterSpec("model", "has", ParameterDescriptor("swarm model", choices=("has", "dss1", "dss3"))),
    ParameterSpec("seed", 0, ParameterDescriptor("seed of DSS's random draws", from_value=0)),
    ParameterSpec("observe_ticks", 1000, ParameterDescriptor("DSS waypoint-learning phase l, ticks", from_value=1)),
    ParameterSpec("horizon_ticks", 800, ParameterDescriptor("HAS forecast length (the planner's h)", from_value=10)),
    ParameterSpec(
        "confidence",
        0.999955,
        ParameterDescriptor("HAS ellipse confidence (chi2, 2 dof)", from_value=0.5, to_value=0.99999999),
    ),
    ParameterSpec("window", 40, ParameterDescriptor("HAS refit window, samples", from_value=10)),
    ParameterSpec("t_mu", 0.15, ParameterDescriptor("HAS switch threshold on the mean", from_value=0.0)),
    ParameterSpec("t_sigma", 0.40, ParameterDescriptor("HAS switch threshold on the std", from_value=0.0)),
    ParameterSpec(
        "budget_ms",
        100.0,
        ParameterDescriptor(
            "HAS: bound of one update (fits stop at it; a late update jumps to the newest sample); "
            "0: every sample one update, in order, whatever it takes (replays then give the same forecasts)",
            from_value=0.0,
        ),
    ),
    ParameterSpec("simulations", 20, ParameterDescriptor("DSS n", from_value=2)),
    ParameterSpec("sim_horizon", 20, ParameterDescriptor("DSS e, ticks", from_value=1)),
    ParameterSpec(
        "waypoints",
        "inferred",
        ParameterDescriptor(
            "DSS waypoints: inferred from consecutive states (ours), or centroid (the paper's W~ only)",
            choices=("inferred", "centroid"),
        ),
    ),
    ParameterSpec(
        "threads",
        1,
        ParameterDescriptor(
            "numba threads over DSS's batch of simulations (1 leaves the other cores to the simulator and planner)",
            from_value=1,
            to_value=numba.config.NUMBA_NUM_THREADS,
        ),
    ),
)


class ModelNode(Node):
    def __init__(self) -> None:
        super().__init__("swarm_model")
        p = self.declare_parameters(PARAMETERS)
        numba.set_num_threads(p["threads"])
        self.kind = p["model"]
        if self.kind == "has":
            self.has = EllipseForecaster(
                confidence=p["confidence"],
                window=p["window"],
                horizon_ticks=p["horizon_ticks"],
                t_mu=p["t_mu"],
                t_sigma=p["t_sigma"],
                budget_s=p["budget_ms"] / 1e3,
            )
            self.has_clock = time.perf_counter if p["budget_ms"] > 0 else None
            self.out = self.create_publisher(EllipseForecast, "/swarm_model/ellipses", QOS_RELIABLE_LATEST)
        else:
            self.dss = DSSModel(
                self.kind,
                seed=p["seed"],
                observe_ticks=p["observe_ticks"],
                horizon=p["sim_horizon"],
                simulations=p["simulations"],
                infer_waypoints=p["waypoints"] == "inferred",
            )
            self.out = self.create_publisher(SwarmEstimate, "/swarm_model/estimate", QOS_RELIABLE_LATEST)
            self.dss.learner.warm_up()  # before subscribing: the world's tick 0 waits for this node's subscription
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", QOS_DEFAULT)
        self.create_subscription(WorldState, "/swarm/state", self.on_state, STATE_QUEUE, sent_at=True)
        self.latest: Any = None
        self.episode = Episode()
        self.cycle = RollingStats(300)
        self.cycles = 0
        self.create_timer(0.002, self.run_cycle)
        self.create_timer(1.0, self.publish_diagnostics)

    def on_state(self, msg: Any, sent_ns: int) -> None:
        world = self.episode.admit_state(msg, sent_ns / 1e9)
        if world is None:
            return
        self.latest = world
        if self.kind == "has":
            if len(world.defender_pos) >= 2:
                self.has.observe(world.defender_pos, world.tick)
        else:
            self.dss.observe(world.tick, world.defender_pos, world.defender_vel)

    def run_cycle(self) -> None:
        if self.latest is None:
            return
        t0 = time.perf_counter()
        done = self.has_cycle() if self.kind == "has" else self.dss_cycle()
        if done:
            self.cycle.add((time.perf_counter() - t0) * 1e3)
            self.cycles += 1

    def has_cycle(self) -> bool:
        if not self.has.update(self.has_clock):
            return False
        self.out.publish(has_message(self.has))
        return True

    def dss_cycle(self) -> bool:
        if not self.dss.iterate():
            return False
        self.out.publish(dss_message(self.dss))
        return True

    def publish_diagnostics(self) -> None:
        values: dict[str, Any] = {
            "model": self.kind,
            "cycles": self.cycles,
            **self.episode.counts(),
            "dropped.undecodable": self.undecodable(),
            **self.cycle.summary("cycle_ms"),
        }
        if self.kind == "has":
            values.update(
                fit_failures=self.has.failures_,
                order_switches=self.has.switches_,
                samples=len(self.has.history_),
                fit_cutoffs=self.has.cutoffs_,
                samples_skipped=self.has.samples_skipped_,
                refits_skipped=self.has.refits_skipped_,
            )
        else:
            values.update(
                iteration=self.dss.learner.iteration_,
                fit_error=self.dss.learner.error_,
                drive_target_error_px=self.dss.target.error_,
                waypoints_inferred=len(self.dss.tracker.waypoints) if self.dss.tracker.complete_ else 0,
                waypoint_inferences_rejected=self.dss.tracker.rejected_,
                waypoint_route_restarts=self.dss.tracker.restarts_,
                **{f"estimate.{k}": v for k, v in self.dss.learner.estimate_.items()},
            )
        level = WARN if self.episode.dropped or values.get("fit_failures", 0) else OK
        stamp = tick_stamp_ns(self.latest.tick) if self.latest is not None else 0
        self.diag_pub.publish(diagnostic_array(stamp, f"swarm_model: {self.kind}", values, level))


def has_message(has: EllipseForecaster) -> EllipseForecast:
    """The HAS model's newest forecast as published on /swarm_model/ellipses."""
    tick = has.forecast_tick_
    return pack_ellipse_forecast(EllipseSeries(tick, tick_stamp_ns(tick), np.asarray(has.history_[-1]), has.predict()))


def dss_message(dss: DSSModel) -> SwarmEstimate:
    """The DSS model's newest estimate as published on /swarm_model/estimate."""
    learner = dss.learner
    wps, current = dss.estimated_waypoints()
    tick = dss.states_[-1][0]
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


def main(args: list[str] | None = None) -> int:
    return run_node(ModelNode, prog="model", description=__doc__.splitlines()[0], parameters=PARAMETERS, args=args)


if __name__ == "__main__":
    sys.exit(main())
