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

Every command is stamped with the stamp of the state it was computed from; the chosen plan's path goes out
on /attacker/plan (nav_msgs/Path, ``plan_rate_hz``) for viewers such as Foxglove and RViz. States and model
outputs that do not fit the episode (:mod:`swarm_sim.admission`) are dropped and counted by cause.
``rollouts``, ``budget_ms``, ``failure_cost`` and ``encounter_ticks`` can change while it runs
(``ros2 param set``); the others are read at start.
"""

from __future__ import annotations

import math
import sys
import time
from functools import partial
from typing import Any

import numba
import numpy as np

from attacker_planner.decision import LIVE, NAIVE, Decider
from attacker_planner.model_outputs import estimate_of, forecast_of
from swarm_models.has.ellipse import PAPER_CONFIDENCE
from swarm_msgs_py.convert import (
    AccelStamped,
    EllipseForecast,
    EpisodeStatus,
    SwarmEstimate,
    WorldState,
    header,
)
from swarm_msgs_py.diagnostics import OK, WARN, DiagnosticArray, RollingStats, diagnostic_array
from swarm_msgs_py.runtime import (
    QOS_DEFAULT,
    QOS_LATCHED,
    QOS_RELIABLE_LATEST,
    Node,
    ParameterDescriptor,
    ParameterSpec,
    message_type,
    run_node,
)
from swarm_sim.admission import Episode
from swarm_sim.views import path_cdr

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
        "encounter_ticks",
        10.0,
        ParameterDescriptor(
            "cem: consecutive ticks of one near pass, counted as one chance to be caught (the forecast's error "
            "persists from tick to tick)",
            from_value=1.0,
        ),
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
        40,
        ParameterDescriptor(
            "cem, HAS: ticks over which the plan's hazard hands over from the observed defenders, forecast by "
            "reflex_forecast, to the ellipse",
            from_value=1,
        ),
    ),
    ParameterSpec(
        "reflex_forecast",
        "patrol_flow",
        ParameterDescriptor(
            "cem, HAS: the observed defenders' forecast over reflex_ticks: patrol_flow (where the swarm's members "
            "went before from the same place, velocity and phase of the patrol, learned in the run, and their "
            "own acceleration over the first ticks) or constant_velocity",
            choices=("constant_velocity", "patrol_flow"),
        ),
    ),
    ParameterSpec(
        "has_confidence",
        PAPER_CONFIDENCE,
        ParameterDescriptor("cem, HAS: the model's ellipse confidence", from_value=0.5, to_value=0.99999999),
    ),
    ParameterSpec(
        "plan_rate_hz",
        10.0,
        ParameterDescriptor("rate of the chosen plan's path on /attacker/plan (0: not published)", from_value=0.0),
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
DEFAULTS = {spec.name: spec.default for spec in PARAMETERS}
"""Every planner parameter's default, by name."""


PLAN_POSES = 100
"""Poses of a published plan: its path thinned to one pose every few ticks."""
Path = message_type("nav_msgs/msg/Path")

PHASES = frozenset(
    (
        EpisodeStatus.PHASE_OBSERVING,
        EpisodeStatus.PHASE_RUNNING,
        EpisodeStatus.PHASE_REACHED,
        EpisodeStatus.PHASE_CAPTURED,
        EpisodeStatus.PHASE_TIMEOUT,
    )
)


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__("planner")
        p = self.declare_parameters(PARAMETERS)
        numba.set_num_threads(p["threads"])
        self.decider = Decider(p)
        self.decider.warm_up()  # before subscribing: the world's tick 0 waits for this node's subscription
        for name in LIVE:
            self.allow_live_change(name, partial(self.decider.tune, name))
        self.kind = p["planner"]
        self.cmd = self.create_publisher(AccelStamped, "/attacker/cmd_accel", QOS_RELIABLE_LATEST)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", QOS_DEFAULT)
        self.plan_pub = self.create_publisher(Path, "/attacker/plan", QOS_DEFAULT)
        self.plan_every_s = 1.0 / p["plan_rate_hz"] if p["plan_rate_hz"] > 0 else math.inf
        self.plan_published = -math.inf
        self.create_subscription(WorldState, "/swarm/state", self.on_state, QOS_RELIABLE_LATEST, sent_at=True)
        self.create_subscription(EpisodeStatus, "/episode/status", self.on_status, QOS_LATCHED.with_depth(16))
        if self.kind == "has":
            self.create_subscription(
                EllipseForecast, "/swarm_model/ellipses", self.on_model, QOS_RELIABLE_LATEST, sent_at=True
            )
        elif self.kind == "dss":
            self.create_subscription(
                SwarmEstimate, "/swarm_model/estimate", self.on_model, QOS_RELIABLE_LATEST, sent_at=True
            )
        self.state: Any = None
        self.model: Any = None
        self.phase = EpisodeStatus.PHASE_OBSERVING
        self.planned_tick = -1
        self.episode = Episode()
        self.read_model = forecast_of if self.kind == "has" else estimate_of
        self.counts = {"decisions": 0, "holds": 0, "status_dropped": 0}
        self.candidates = RollingStats(300)
        self.cycle = RollingStats(300)
        self.first_decision: float | None = None  # monotonic times of the first and the latest decision
        self.last_decision = 0.0
        self.create_timer(0.001, self.decide)
        self.create_timer(1.0, self.publish_diagnostics)

    def on_state(self, msg: Any, sent_ns: int) -> None:
        world = self.episode.admit_state(msg, sent_ns / 1e9)
        if world is None:
            return
        self.state = world
        self.decider.observe(world)

    def on_status(self, msg: Any) -> None:
        if msg.phase not in PHASES:
            self.counts["status_dropped"] += 1
            return
        self.phase = msg.phase

    def on_model(self, msg: Any, sent_ns: int) -> None:
        model = self.episode.admit_output(self.read_model, msg, sent_ns / 1e9)
        if model is not None:
            self.model = model

    def decide(self) -> None:
        """One decision from the newest state (each state is planned from at most once)."""
        world = self.state
        if world is None or world.tick == self.planned_tick:
            return
        self.planned_tick = world.tick
        t0 = time.perf_counter()
        holding = self.decider.learns and self.phase == EpisodeStatus.PHASE_OBSERVING
        accel = np.zeros(2) if holding else self.decider.plan(world, self.model, time.perf_counter)
        msg = AccelStamped(header=header(world.stamp_ns))
        msg.accel.linear.x, msg.accel.linear.y = float(accel[0]), float(accel[1])
        self.cmd.publish(msg)
        if holding:  # holds are not decisions: rates and cycle times describe the acting phase only
            self.counts["holds"] += 1
            return
        self.counts["decisions"] += 1
        self.cycle.add((time.perf_counter() - t0) * 1e3)
        if self.decider.last_plan is not None:
            self.candidates.add(self.decider.last_plan.candidates)
        self.last_decision = time.monotonic()
        if self.first_decision is None:
            self.first_decision = self.last_decision
        if self.last_decision - self.plan_published >= self.plan_every_s:
            self.publish_plan(world)

    def publish_plan(self, world: Any) -> None:
        """The chosen plan's path (at most :data:`PLAN_POSES` poses along it) on /attacker/plan."""
        path = self.decider.planned_path(world)
        if path is None or len(path) == 0:
            return
        step = -(-len(path) // PLAN_POSES)
        self.plan_pub.publish_raw(path_cdr(np.vstack([world.attacker_pos, path[step - 1 :: step]]), world.stamp_ns))
        self.plan_published = self.last_decision

    def publish_diagnostics(self) -> None:
        span = self.last_decision - self.first_decision if self.first_decision is not None else 0.0
        counts = {**self.counts, **self.decider.counts, **self.episode.counts()}
        counts["dropped.undecodable"] = self.undecodable()
        values = {
            "planner": self.kind,
            **counts,
            "decisions_per_s": (self.counts["decisions"] - 1) / span if span > 0 else 0.0,
            **self.cycle.summary("cycle_ms"),
        }
        if self.decider.sequence is not None:
            values.update(self.decider.sequence_diagnostics())
            values.update(self.candidates.summary("candidates"))
        level = WARN if counts["naive_fallbacks"] or counts["states_dropped"] else OK
        stamp = self.state.stamp_ns if self.state is not None else 0
        self.diag_pub.publish(diagnostic_array(stamp, f"planner: {self.kind}", values, level))


def main(args: list[str] | None = None) -> int:
    return run_node(PlannerNode, prog="planner", description=__doc__.splitlines()[0], parameters=PARAMETERS, args=args)


if __name__ == "__main__":
    sys.exit(main())
