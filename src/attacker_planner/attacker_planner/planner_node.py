"""``ros2 run attacker_planner planner`` (``swarm-planner``): decides the attacker's acceleration.

``planner:=NAME`` picks a planner of :mod:`attacker_planner.registry`. ``naive`` (paper 4.2.2) and
``naive_flee`` (the naive rule of the authors' released code) act from tick 0. The planners on a model
(``has``, ``dss1``, ``dss3``: the paper's Monte Carlo search, 3.3; ``has_cem``, ``dss1_cem``, ``dss3_cem``:
our sequence search, :mod:`attacker_planner.sequence`) subscribe to their model's output, hold the attacker
still while the episode is observing, then replan at once from the newest state after every cycle.

Every command is stamped with the stamp of the state it was computed from; the chosen plan's path goes out
on /attacker/plan (nav_msgs/Path, ``plan_rate_hz``) for viewers such as Foxglove and RViz. States and model
outputs that do not fit the episode (:mod:`swarm_sim.admission`) are dropped and counted by cause. The
parameters are the common ones and every registered planner's settings (one spec per name); those a planner
marks live can change while it runs (``ros2 param set``), the others are read at start.

``input:=detections`` plans from what a robot senses instead of /swarm/state (ARCHITECTURE.md section 11,
:mod:`swarm_models.sensed_input`): no still observation phase (a planner on a model approaches and holds until
the model's first output, :mod:`attacker_planner.approach`), commands in SI units (m/s², and m/s on
/attacker/cmd_vel with ``cmd_vel:=true``) through ``metres_per_px``.
"""

from __future__ import annotations

import math
import sys
import time
from functools import partial
from typing import Any

import numba
import numpy as np

from attacker_planner.approach import ApproachParams, SensedPlanner, steer_velocity
from attacker_planner.episode_graph import MODEL_ACCEL
from attacker_planner.registry import planner, planners
from swarm_models.perception import Perception
from swarm_models.sensed_input import input_parameters, subscribe_sensed
from swarm_msgs_py.convert import AccelStamped, EpisodeStatus, WorldState, header
from swarm_msgs_py.diagnostics import OK, WARN, DiagnosticArray, RollingStats, diagnostic_array
from swarm_msgs_py.robot import Twist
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
from swarm_msgs_py.runtime.parameters import specs_of, union_of
from swarm_msgs_py.settings import live_settings, with_values
from swarm_sim.admission import EpisodeAdmission
from swarm_sim.scenario import PX_S2_PER_ACCEL, PX_S_PER_VELOCITY
from swarm_sim.views import path_cdr


def parameters() -> tuple[ParameterSpec, ...]:
    """The node's parameters: which planner, its seed, the plan's publishing rate and threads, then every
    registered planner's settings (one spec per name; the chosen planner reads its own)."""
    common = (
        ParameterSpec("planner", "naive", ParameterDescriptor("decision method", choices=tuple(planners()))),
        ParameterSpec("seed", 0, ParameterDescriptor("seed of the sampled actions", from_value=0)),
        ParameterSpec(
            "plan_rate_hz",
            10.0,
            ParameterDescriptor("rate of the chosen plan's path on /attacker/plan (0: not published)", from_value=0.0),
        ),
        ParameterSpec(
            "threads",
            1,
            ParameterDescriptor(
                "numba threads of the swarm simulations (more than 1 only on idle cores: a parallel kernel waits "
                "for every thread at its end, and on cores the simulator and the model also use that wait cost "
                "2.2 ms simulations 80 ms)",
                from_value=1,
                to_value=numba.config.NUMBA_NUM_THREADS,
            ),
        ),
    )
    sensed = (
        *input_parameters(),
        ParameterSpec(
            "cmd_vel",
            False,
            ParameterDescriptor(
                "input detections: also publish /attacker/cmd_vel (geometry_msgs/Twist, m/s) for velocity-controlled "
                "robots"
            ),
        ),
        *specs_of(ApproachParams),
    )
    return union_of((*common, *sensed), planners().values(), "planner")


def defaults() -> dict[str, object]:
    """Every planner parameter's default, by name."""
    return {spec.name: spec.default for spec in parameters()}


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
        p = self.declare_parameters(parameters())
        numba.set_num_threads(p["threads"])
        self.kind = p["planner"]
        spec = planner(self.kind)
        self.learns = spec.learns
        self.sensed = p["input"] == "detections"
        self.decider = spec.build(p, p["seed"])
        if self.sensed and self.learns:
            self.decider = SensedPlanner(self.decider, with_values(ApproachParams, p), MODEL_ACCEL)
        self.decider.warm_up()  # before subscribing: the world's tick 0 waits for this node's subscription
        for name in live_settings(spec.params_class):
            self.allow_live_change(name, partial(self.decider.tune, name))
        self.cmd = self.create_publisher(AccelStamped, "/attacker/cmd_accel", QOS_RELIABLE_LATEST)
        self.cmd_vel = self.create_publisher(Twist, "/attacker/cmd_vel", QOS_RELIABLE_LATEST) if p["cmd_vel"] else None
        self.metres_per_px = p["metres_per_px"] if self.sensed else None
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", QOS_DEFAULT)
        self.plan_pub = self.create_publisher(Path, "/attacker/plan", QOS_DEFAULT)
        self.plan_every_s = 1.0 / p["plan_rate_hz"] if p["plan_rate_hz"] > 0 else math.inf
        self.plan_published = -math.inf
        self.perception: Perception | None = None
        if self.sensed:
            self.perception = subscribe_sensed(self, p, self.on_snapshot, self.on_moved)
        else:
            self.create_subscription(WorldState, "/swarm/state", self.on_state, QOS_RELIABLE_LATEST, sent_at=True)
            self.create_subscription(EpisodeStatus, "/episode/status", self.on_status, QOS_LATCHED.with_depth(16))
        model = spec.model_spec
        if model is not None:
            self.read_model = model.read
            self.create_subscription(
                message_type(model.message), model.topic, self.on_model, QOS_RELIABLE_LATEST, sent_at=True
            )
        self.state: Any = None
        self.model: Any = None
        self.phase = EpisodeStatus.PHASE_OBSERVING
        self.planned: Any = None  # the state planned from last
        self.episode = EpisodeAdmission()
        self.counts = {"decisions": 0, "holds": 0, "status_dropped": 0}
        self.candidates = RollingStats(300)
        self.cycle = RollingStats(300)
        self.first_decision: float | None = None  # monotonic times of the first and the latest decision
        self.last_decision = 0.0
        self.create_timer(0.001, self.decide)
        self.create_timer(1.0, self.publish_diagnostics)

    def on_state(self, msg: Any, sent_ns: int) -> None:
        world = self.episode.admit_state(msg, sent_ns / 1e9)
        if world is not None:
            self.on_state_admitted(world)

    def on_state_admitted(self, world: Any) -> None:
        self.state = world
        self.decider.observe(world)

    def on_snapshot(self, world: Any) -> None:
        """A sensed snapshot (``input:=detections``): planned from as a state is."""
        self.episode.sensed(world.tick, time.time())
        self.on_state_admitted(world)

    def on_moved(self, world: Any) -> None:
        """The last frame's tracks moved on to a newer odometry: planned from, not learned from, so that the
        planner decides at the odometry's rate (the robot's control rate) whatever the sensor's (at 30 Hz,
        replanning once a frame lost where replanning every tick on the moved tracks did not: docs/sensing.md)."""
        if self.state is None or world.stamp_ns > self.state.stamp_ns:
            self.state = world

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
        """One decision from the newest state (each state is planned from at most once: a frame's snapshot
        after the moved-on tracks of the same odometry too)."""
        world = self.state
        if world is None or world is self.planned:
            return
        self.planned = world
        t0 = time.perf_counter()
        holding = self.learns and not self.sensed and self.phase == EpisodeStatus.PHASE_OBSERVING
        accel = np.zeros(2) if holding else self.decider.plan(world, self.model, time.perf_counter)
        self.publish_command(world, np.asarray(accel, dtype=np.float64))
        if holding:  # holds are not decisions: rates and cycle times describe the acting phase only
            self.counts["holds"] += 1
            return
        self.counts["decisions"] += 1
        self.cycle.add((time.perf_counter() - t0) * 1e3)
        if self.decider.last_candidates is not None:
            self.candidates.add(self.decider.last_candidates)
        self.last_decision = time.monotonic()
        if self.first_decision is None:
            self.first_decision = self.last_decision
        if self.last_decision - self.plan_published >= self.plan_every_s:
            self.publish_plan(world)

    def publish_command(self, world: Any, accel: np.ndarray) -> None:
        """/attacker/cmd_accel (and /attacker/cmd_vel when asked): in the game's units from states, in the
        robot's SI units (metres_per_px) from sensed snapshots; stamped with the input's stamp."""
        scale = 1.0 if self.metres_per_px is None else self.metres_per_px * PX_S2_PER_ACCEL
        msg = AccelStamped(header=header(world.stamp_ns))
        msg.accel.linear.x, msg.accel.linear.y = float(accel[0] * scale), float(accel[1] * scale)
        self.cmd.publish(msg)
        if self.cmd_vel is not None:
            velocity = steer_velocity(world.attacker_vel, accel) * PX_S_PER_VELOCITY * (self.metres_per_px or 1.0)
            twist = Twist()
            twist.linear.x, twist.linear.y = float(velocity[0]), float(velocity[1])
            self.cmd_vel.publish(twist)

    def publish_plan(self, world: Any) -> None:
        """The chosen plan's path (at most :data:`PLAN_POSES` poses along it) on /attacker/plan."""
        path = self.decider.planned_path(world)
        if path is None or len(path) == 0:
            return
        step = -(-len(path) // PLAN_POSES)
        points = np.vstack([world.attacker_pos, path[step - 1 :: step]]) * (self.metres_per_px or 1.0)
        self.plan_pub.publish_raw(path_cdr(points, world.stamp_ns))
        self.plan_published = self.last_decision

    def publish_diagnostics(self) -> None:
        span = self.last_decision - self.first_decision if self.first_decision is not None else 0.0
        counts = {**self.counts, **self.decider.counts, **self.episode.counts()}
        if self.perception is not None:
            counts.update(self.perception.counts())
        counts["dropped.undecodable"] = self.undecodable()
        values = {
            "planner": self.kind,
            **counts,
            "decisions_per_s": (self.counts["decisions"] - 1) / span if span > 0 else 0.0,
            **self.cycle.summary("cycle_ms"),
        }
        values.update(self.decider.diagnostics())
        values.update(self.candidates.summary("candidates"))
        level = WARN if counts["naive_fallbacks"] or counts["states_dropped"] else OK
        stamp = self.state.stamp_ns if self.state is not None else 0
        self.diag_pub.publish(diagnostic_array(stamp, f"planner: {self.kind}", values, level))


def main(args: list[str] | None = None) -> int:
    return run_node(
        PlannerNode, prog="planner", description=__doc__.splitlines()[0], parameters=parameters(), args=args
    )


if __name__ == "__main__":
    sys.exit(main())
