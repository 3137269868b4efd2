"""``ros2 run attacker_planner planner`` (``swarm-planner``): decides the attacker's acceleration.

``planner:=naive`` (paper 4.2.2) acts from tick 0; so does ``planner:=naive_flee``, the naive rule of the
authors' released code (flee from the nearest defender within r_s instead of adding a repulsion).
``planner:=has`` and ``planner:=dss`` hold the attacker still while the episode is observing, then replan at
once from the newest state after every cycle, with the newest HAS ellipse forecast or DSS estimate, by one of
two searches:

- ``search:=paper`` (paper 3.3): |V| constant accelerations rolled out for h ticks. A model output that is
  missing or more than ``stale_ticks`` older than the state makes the cycle fall back to naive (counted).
- ``search:=cem`` (ours, :mod:`attacker_planner.sequence`): an anytime cross-entropy search over sequences of
  velocity commands (wait, weave, go) within ``budget_ms``, costed by time to target plus the price of the
  expected captures, warm-started from the last cycle's plan. HAS plans on the newest forecast shifted to the
  current tick however late it is (late ones are counted as ``stale_forecasts``, never replaced by naive);
  DSS re-scores the candidates that come near the swarm on a forecast in which the defenders see the
  attacker on that candidate's path. Its diagnostics report the plan's predicted clearance, time to target
  and capture probability, and the candidates evaluated.

Every command is stamped with the stamp of the state it was computed from.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numba
import numpy as np

from attacker_planner.montecarlo import MonteCarloPlanner
from attacker_planner.naive import flee_accel, naive_accel
from attacker_planner.sequence import SequencePlanner
from attacker_planner.sequence_models import DSSSequence, HASSequence
from attacker_planner.swarm_forecast import SwarmForecast
from swarm_models.has.ellipse import PAPER_CONFIDENCE, chi2_scale
from swarm_msgs_py.convert import (
    AccelStamped,
    EllipseForecast,
    EpisodeStatus,
    MalformedMessageError,
    SwarmEstimate,
    WorldArrays,
    WorldState,
    header,
    unpack_ellipse_forecast,
    unpack_world_state,
)
from swarm_msgs_py.diagnostics import OK, WARN, DiagnosticArray, RollingStats, diagnostic_array
from swarm_msgs_py.runtime import (
    QOS_DEFAULT,
    QOS_LATCHED,
    QOS_RELIABLE_LATEST,
    Node,
    ParameterDescriptor,
    ParameterSpec,
    run_node,
)
from swarm_sim.params import BoidsParams

NAIVE = ("naive", "naive_flee")
PARAMETERS = (
    ParameterSpec("planner", "naive", ParameterDescriptor("decision method", choices=(*NAIVE, "has", "dss"))),
    ParameterSpec(
        "search",
        "paper",
        ParameterDescriptor("has/dss: paper (constant actions) or cem (sequences)", choices=("paper", "cem")),
    ),
    ParameterSpec("seed", 0, ParameterDescriptor("seed of the sampled actions", from_value=0)),
    ParameterSpec("rollouts", 300, ParameterDescriptor("|V|, sampled actions per plan", from_value=1)),
    ParameterSpec("horizon", 800, ParameterDescriptor("h, ticks per rollout", from_value=1)),
    ParameterSpec("action_magnitude", 0.1, ParameterDescriptor("|v| of Monte Carlo actions", from_value=0.0)),
    ParameterSpec("naive_accel", 0.5, ParameterDescriptor("naive attraction m_w (and its clip)", from_value=0.0)),
    ParameterSpec(
        "collision_margin",
        None,
        ParameterDescriptor("DSS rollout collision distance; the capture radius when unset", from_value=0.0),
        float,
    ),
    ParameterSpec(
        "reanchor_ticks",
        60,
        ParameterDescriptor(
            "DSS: re-simulate the swarm from the newest state at least this often (extend it in between)",
            from_value=0,
        ),
    ),
    ParameterSpec(
        "stale_ticks",
        120,
        ParameterDescriptor("model output older than this: naive (paper search) or counted (cem)", from_value=1),
    ),
    ParameterSpec("budget_ms", 12.0, ParameterDescriptor("cem: wall-clock budget of one plan cycle", from_value=0.0)),
    ParameterSpec(
        "failure_cost", 3000.0, ParameterDescriptor("cem: ticks a capture costs (the risk's price)", from_value=0.0)
    ),
    ParameterSpec(
        "interaction",
        True,
        ParameterDescriptor("cem, DSS: re-score candidates near the swarm on a swarm that sees the attacker"),
    ),
    ParameterSpec(
        "interaction_ticks", 90, ParameterDescriptor("cem, DSS: ticks of the interaction-aware forecast", from_value=1)
    ),
    ParameterSpec(
        "reflex_ticks",
        30,
        ParameterDescriptor("cem, HAS: ticks the observed defenders are extrapolated for", from_value=0),
    ),
    ParameterSpec(
        "has_confidence",
        PAPER_CONFIDENCE,
        ParameterDescriptor("cem, HAS: the model's ellipse confidence", from_value=0.5, to_value=0.99999999),
    ),
    ParameterSpec(
        "threads",
        1,
        ParameterDescriptor(
            "numba threads of the swarm simulations (more than 1 only on idle cores: a parallel kernel waits for "
            "every thread at its end, and on cores the simulator and the model also use that wait cost 2.2 ms "
            "simulations 80 ms)",
            from_value=1,
            to_value=numba.config.NUMBA_NUM_THREADS,
        ),
    ),
)


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__("planner")
        p = self.declare_parameters(PARAMETERS)
        numba.set_num_threads(p["threads"])
        self.p = p
        self.kind = p["planner"]
        self.mc = MonteCarloPlanner(
            np.random.default_rng(p["seed"]), p["rollouts"], p["horizon"], p["action_magnitude"]
        )
        self.swarm = SwarmForecast(p["horizon"], p["reanchor_ticks"])
        self.search = p["search"] if self.kind in ("has", "dss") else "paper"
        self.sequence = self._sequence(p) if self.search == "cem" else None
        self.last_plan: Any = None
        self.cmd = self.create_publisher(AccelStamped, "/attacker/cmd_accel", QOS_RELIABLE_LATEST)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", QOS_DEFAULT)
        self.create_subscription(WorldState, "/swarm/state", self.on_state, QOS_RELIABLE_LATEST)
        self.create_subscription(EpisodeStatus, "/episode/status", self.on_status, QOS_LATCHED)
        if self.kind == "has":
            self.create_subscription(EllipseForecast, "/swarm_model/ellipses", self.on_model, QOS_RELIABLE_LATEST)
        elif self.kind == "dss":
            self.create_subscription(SwarmEstimate, "/swarm_model/estimate", self.on_model, QOS_RELIABLE_LATEST)
        self.state: Any = None
        self.model: Any = None
        self.phase = EpisodeStatus.PHASE_OBSERVING
        self.planned_tick = -1
        self.counts = {
            "decisions": 0,
            "holds": 0,
            "naive_fallbacks": 0,
            "states_dropped": 0,
            "model_dropped": 0,
            "no_model": 0,
        }
        self.candidates = RollingStats(300)
        self.cycle = RollingStats(300)
        self.first_decision: float | None = None  # monotonic times of the first and the latest decision
        self.last_decision = 0.0
        self.warm_up()
        self.create_timer(0.001, self.decide)
        self.create_timer(1.0, self.publish_diagnostics)

    def _sequence(self, p: dict[str, Any]) -> DSSSequence | HASSequence:
        planner = SequencePlanner(
            np.random.default_rng(p["seed"]),
            budget_s=p["budget_ms"] / 1e3,
            max_accel=p["action_magnitude"],
            failure_cost=p["failure_cost"],
        )
        if self.kind == "dss":
            return DSSSequence(planner, p["interaction"], p["interaction_ticks"], p["reanchor_ticks"])
        return HASSequence(planner, chi2_scale(p["has_confidence"]), p["reflex_ticks"])

    def warm_up(self) -> None:
        """Compile (or load) the rollout kernels before the episode, so that the first plan is not late."""
        here, target = np.array([600.0, 500.0]), np.array([550.0, 500.0])
        if self.sequence is not None:
            self._warm_up_sequence(here, target)
        elif self.kind == "has":
            self.mc.plan_has(
                here, np.zeros(2), target, 10.0, np.tile([0.0, 0.0, 1.0, 1.0, 0.0], (self.p["horizon"], 1))
            )
        elif self.kind == "dss":
            swarm = SwarmForecast(self.p["horizon"]).positions(
                0, np.zeros((2, 2)), np.zeros((2, 2)), 0, np.zeros((1, 2)), BoidsParams().as_array()
            )
            self.mc.plan_dss(here, np.zeros(2), target, 10.0, swarm, 6.0)

    def _warm_up_sequence(self, here: np.ndarray, target: np.ndarray) -> None:
        """One cycle of the sequence search on a small made-up swarm, then a fresh search state."""
        defenders = here + np.array([[-20.0, 0.0], [-20.0, 8.0]])
        world = WorldArrays(0, 0, defenders, np.zeros((2, 2)), here, np.zeros(2), target, 10.0, 6.0)
        if self.kind == "dss":
            self.sequence.plan(world, BoidsParams().as_array(), target[None], 0, None)
        else:
            self.sequence.plan(world, 0, np.tile([530.0, 500.0, 20.0, 10.0, 0.0], (10, 1)), 10**6, None)
        self.sequence = self._sequence(self.p)

    def on_state(self, msg: Any) -> None:
        try:
            self.state = unpack_world_state(msg)
        except MalformedMessageError:
            self.counts["states_dropped"] += 1
            return
        if self.sequence is not None:
            self.sequence.observe(self.state.tick, self.state.defender_pos)

    def on_status(self, msg: Any) -> None:
        self.phase = msg.phase

    def on_model(self, msg: Any) -> None:
        try:
            self.model = _forecast(msg) if self.kind == "has" else estimate_of(msg)
        except MalformedMessageError:
            self.counts["model_dropped"] += 1

    def decide(self) -> None:
        """One decision from the newest state (each state is planned from at most once)."""
        world = self.state
        if world is None or world.tick == self.planned_tick:
            return
        self.planned_tick = world.tick
        t0 = time.perf_counter()
        holding = self.kind not in NAIVE and self.phase == EpisodeStatus.PHASE_OBSERVING
        accel = np.zeros(2) if holding else self.plan(world)
        msg = AccelStamped(header=header(world.stamp_ns))
        msg.accel.linear.x, msg.accel.linear.y = float(accel[0]), float(accel[1])
        self.cmd.publish(msg)
        if holding:  # holds are not decisions: rates and cycle times describe the acting phase only
            self.counts["holds"] += 1
            return
        self.counts["decisions"] += 1
        self.cycle.add((time.perf_counter() - t0) * 1e3)
        if self.last_plan is not None:
            self.candidates.add(self.last_plan.candidates)
        self.last_decision = time.monotonic()
        if self.first_decision is None:
            self.first_decision = self.last_decision

    def plan(self, world: Any) -> np.ndarray:
        model = self.model
        if self.sequence is not None:  # no naive fallback: without a model output yet, keep still
            if model is None:
                self.counts["no_model"] += 1
                return np.zeros(2)
            return self.plan_sequence(world, model)
        if self.kind == "naive_flee":
            return flee_accel(world.attacker_pos, world.target, world.defender_pos)
        if self.kind == "naive" or model is None or world.tick - model["tick"] > self.p["stale_ticks"]:
            if self.kind != "naive":
                self.counts["naive_fallbacks"] += 1
            accel = naive_accel(world.attacker_pos, world.target, world.defender_pos, self.p["naive_accel"])
            norm = np.hypot(*accel)
            return accel * (self.p["naive_accel"] / norm) if norm > self.p["naive_accel"] else accel
        horizon = self.p["horizon"]
        if self.kind == "has":
            ahead = world.tick - model["tick"]  # the forecast starts at its source tick
            index = np.clip(np.arange(ahead, ahead + horizon), 0, len(model["forecast"]) - 1)
            plan = self.mc.plan_has(
                world.attacker_pos, world.attacker_vel, world.target, world.target_radius, model["forecast"][index]
            )
        else:
            defenders = self.swarm.positions(
                world.tick,
                world.defender_pos,
                world.defender_vel,
                model["current"],
                model["waypoints"],
                model["params"].as_array(),
            )
            margin = self.p["collision_margin"]
            plan = self.mc.plan_dss(
                world.attacker_pos,
                world.attacker_vel,
                world.target,
                world.target_radius,
                defenders,
                world.capture_radius if margin is None else margin,
            )
        return plan.action

    def plan_sequence(self, world: Any, model: dict[str, Any]) -> np.ndarray:
        """One cycle of the sequence search (``search:=cem``) on the newest model output."""
        if self.kind == "has":
            plan = self.sequence.plan(world, model["tick"], model["forecast"], self.p["stale_ticks"], time.perf_counter)
        else:
            plan = self.sequence.plan(
                world, model["params"].as_array(), model["waypoints"], model["current"], time.perf_counter
            )
        self.last_plan = plan
        return plan.action

    def publish_diagnostics(self) -> None:
        span = self.last_decision - self.first_decision if self.first_decision is not None else 0.0
        values = {
            "planner": self.kind,
            **self.counts,
            "decisions_per_s": (self.counts["decisions"] - 1) / span if span > 0 else 0.0,
            **self.cycle.summary("cycle_ms"),
        }
        if self.sequence is not None:
            values.update(self._sequence_diagnostics())
        level = WARN if self.counts["naive_fallbacks"] or self.counts["states_dropped"] else OK
        stamp = self.state.stamp_ns if self.state is not None else 0
        self.diag_pub.publish(diagnostic_array(stamp, f"planner: {self.kind}", values, level))

    def _sequence_diagnostics(self) -> dict[str, Any]:
        plan = self.last_plan
        values: dict[str, Any] = {"search": "cem", **self.candidates.summary("candidates")}
        if self.kind == "has":
            values["stale_forecasts"] = self.sequence.stale_
        if plan is not None:
            values.update(
                predicted_clearance_px=plan.clearance if np.isfinite(plan.clearance) else -1.0,
                predicted_ticks_to_target=plan.ticks_to_target if plan.ticks_to_target is not None else -1,
                predicted_capture_probability=plan.capture_probability,
                rounds=plan.rounds,
                rescored=plan.rescored,
            )
        values.update({f"forecast_error_px.lag_{lag}": e for lag, e in sorted(self.sequence.audit.error_.items())})
        return values


def _forecast(msg: Any) -> dict[str, Any]:
    series = unpack_ellipse_forecast(msg)
    if len(series.forecast) == 0:
        raise MalformedMessageError("EllipseForecast without forecast")
    return {"tick": series.source_tick, "forecast": series.forecast}


def estimate_of(msg: Any) -> dict[str, Any]:
    """A SwarmEstimate as what DSS rollouts need; inconsistent or non-finite estimates are malformed."""
    names, values = list(msg.parameter_names), np.asarray(msg.parameter_values, dtype=np.float64)
    wps = np.column_stack([msg.waypoint_x, msg.waypoint_y]) if len(msg.waypoint_x) == len(msg.waypoint_y) else None
    if (
        len(names) != len(values)
        or wps is None
        or len(wps) == 0
        or not np.all(np.isfinite(values))
        or not np.all(np.isfinite(wps))
    ):
        raise MalformedMessageError("SwarmEstimate arrays are inconsistent or not finite")
    try:
        params = BoidsParams().with_values(**dict(zip(names, values.tolist(), strict=True)))
    except TypeError:
        raise MalformedMessageError(f"unknown boids parameter in {names}") from None
    current = msg.current_waypoint if 0 <= msg.current_waypoint < len(wps) else 0
    return {"tick": msg.source_tick, "params": params, "waypoints": wps, "current": current}


def main(args: list[str] | None = None) -> int:
    return run_node(PlannerNode, prog="planner", description=__doc__.splitlines()[0], parameters=PARAMETERS, args=args)


if __name__ == "__main__":
    sys.exit(main())
