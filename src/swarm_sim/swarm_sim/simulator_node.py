"""``ros2 run swarm_sim simulator`` (``swarm-sim``): the world, ticking on the wall clock (ARCHITECTURE.md 4-6).

Every tick, on absolute monotonic deadlines (a late tick is served at once and counted as an overrun, so the
simulation never drifts from the wall clock), the latest attacker command is applied (zero during the
observation phase, or when it is older than ``cmd_timeout_s``), the world advances one tick and the state
goes out on /clock and /swarm/state. Poses, markers, diagnostics and garbage collection run in the slack between
ticks, never delaying one. When the episode ends, the outcome stays latched on /episode/status for
``linger_s`` and the node exits 0.

With ``sensing.profile:=perfect|field`` (ARCHITECTURE.md section 11; each other ``sensing.*`` parameter overrides
the profile's) the simulator also publishes what the attacker senses, as a robot would, in metres
(``metres_per_px``) and sim time (:mod:`swarm_sim.robot_views`): every tick the attacker's /attacker/odom, each
frame of the sensing model (:mod:`swarm_sim.sensing`) on /attacker/detections (and /attacker/tracked_defenders with
identities) once its latency has passed, and the target on /attacker/goal (latched). It then takes
/attacker/cmd_accel in m/s², as a robot does. /swarm/state stays the ground truth for recording and evaluation;
``publish_state:=false`` leaves it out altogether.
"""

from __future__ import annotations

import gc
import sys
import time
from dataclasses import replace
from typing import Any

import numpy as np

from swarm_msgs_py.convert import AccelStamped, EpisodeStatus, WorldState, header, stamp_ns
from swarm_msgs_py.diagnostics import OK, WARN, DiagnosticArray, RollingStats, diagnostic_array
from swarm_msgs_py.robot import Odometry, PoseStamped, TrackedDefenders
from swarm_msgs_py.runtime import (
    QOS_BEST_EFFORT_LATEST,
    QOS_DEFAULT,
    QOS_LATCHED,
    QOS_RELIABLE_LATEST,
    Node,
    ParameterDescriptor,
    ParameterSpec,
    UsageError,
    message_type,
    run_node,
)
from swarm_msgs_py.runtime.graph import NodeGraph
from swarm_sim import robot_views, views
from swarm_sim.admission import MAX_DEFENDERS
from swarm_sim.idle import IdleJob, IdleWork
from swarm_sim.params import PARAMETER_NAMES
from swarm_sim.scenario import (
    PX_S2_PER_ACCEL,
    PX_S_PER_VELOCITY,
    TICKS_PER_SECOND,
    ScenarioError,
    load_scenario,
    stamp_tick,
    tick_stamp_ns,
)
from swarm_sim.sensing import SENSING_MODES, SENSING_STREAM, SensingModel, SensingParams, sensor_of
from swarm_sim.world import Outcome, World, reset, step

Clock = message_type("rosgraph_msgs/msg/Clock")

PHASES = {
    None: EpisodeStatus.PHASE_RUNNING,
    Outcome.REACHED: EpisodeStatus.PHASE_REACHED,
    Outcome.CAPTURED: EpisodeStatus.PHASE_CAPTURED,
    Outcome.TIMEOUT: EpisodeStatus.PHASE_TIMEOUT,
}

SENSING_SETTINGS = {
    "sigma_px": ("Gaussian noise per axis on each detected position, px", float, None),
    "detection_probability": ("probability that a defender in range is detected in a frame", float, 1.0),
    "range_px": ("detections only within this of the attacker, px (0: unlimited)", float, None),
    "rate_hz": ("frames per second of sim time (0: every tick)", float, None),
    "latency_ms": ("a frame reaches the attacker this long after it was measured, ms of sim time", float, None),
    "identities": ("frames keep the defenders' identities (also on /attacker/tracked_defenders)", bool, None),
}
SENSING_PARAMETERS = (
    ParameterSpec(
        "sensing.profile",
        "off",
        ParameterDescriptor(
            "what the attacker senses, published on /attacker/*: off, or a profile (ARCHITECTURE.md section 11)",
            choices=SENSING_MODES,
        ),
    ),
    *(
        ParameterSpec(
            f"sensing.{name}",
            None,
            ParameterDescriptor(f"{text}; the profile's when unset", 0.0 if kind is float else None, high),
            kind,
        )
        for name, (text, kind, high) in SENSING_SETTINGS.items()
    ),
    ParameterSpec(
        "metres_per_px", 1.0, ParameterDescriptor("sensing: metres of the robot-style topics per game pixel", 1e-9)
    ),
    ParameterSpec(
        "publish_state",
        True,
        ParameterDescriptor("publish the ground truth on /swarm/state (a sensing-mode graph runs without it)"),
    ),
    ParameterSpec(
        "expected_sensing_subscribers",
        0,
        ParameterDescriptor(
            "sensing: tick 0 also waits until /attacker/detections and /attacker/tracked_defenders have this many "
            "subscribers together",
            from_value=0,
        ),
    ),
)

PARAMETERS = (
    ParameterSpec("scenario", "medium", ParameterDescriptor("easy, medium, hard or a YAML scenario file")),
    ParameterSpec("defenders", 60, ParameterDescriptor("number of defenders", from_value=0, to_value=MAX_DEFENDERS)),
    ParameterSpec("seed", 0, ParameterDescriptor("seed of the episode's random draws", from_value=0)),
    ParameterSpec(
        "rate_hz", 60.0, ParameterDescriptor("ticks per wall-clock second", from_value=1.0, to_value=10000.0)
    ),
    ParameterSpec("time_limit_s", 300.0, ParameterDescriptor("episode limit in sim time", from_value=0.01)),
    ParameterSpec(
        "cmd_timeout_s", 0.5, ParameterDescriptor("a command older than this counts as none", from_value=0.001)
    ),
    ParameterSpec(
        "start_bearing_deg",
        None,
        ParameterDescriptor(
            "attacker start bearing seen from the target (0 = +x); random when unset", from_value=-90.0, to_value=90.0
        ),
        float,
    ),
    ParameterSpec(
        "observe_ticks", 0, ParameterDescriptor("ticks the attacker is held still while models observe", from_value=0)
    ),
    ParameterSpec(
        "max_accel",
        None,
        ParameterDescriptor("clip of the commanded acceleration; scenario's when unset", from_value=0.0),
        float,
    ),
    ParameterSpec("pose_rate_hz", 30.0, ParameterDescriptor("rate of the standard-type poses", from_value=0.0)),
    ParameterSpec("markers_rate_hz", 10.0, ParameterDescriptor("rate of the RViz markers", from_value=0.0)),
    ParameterSpec(
        "expected_subscribers",
        0,
        ParameterDescriptor("tick 0 waits until /swarm/state has this many subscribers", from_value=0),
    ),
    ParameterSpec(
        "expected_nodes",
        "",
        ParameterDescriptor(
            "comma-separated nodes (by name, as on ros_discovery_info) whose readers of /swarm/state or of the "
            "detections tick 0 also waits for, so that a reader from outside the graph cannot start it early"
        ),
    ),
    ParameterSpec(
        "start_timeout_s",
        180.0,
        ParameterDescriptor(
            "give up waiting for subscribers after this (a fresh install's nodes first compile their kernels, "
            "about 50 s on 2 cores)",
            from_value=0.0,
        ),
    ),
    ParameterSpec(
        "linger_s", 1.0, ParameterDescriptor("keep the final status latched this long before exiting", from_value=0.0)
    ),
    *(
        ParameterSpec(
            f"boids.{name}", None, ParameterDescriptor(f"true {name}; scenario's when unset", from_value=0.0), float
        )
        for name in PARAMETER_NAMES
    ),
    *SENSING_PARAMETERS,
)


class Simulator(Node):
    """The infiltration game as a ROS node; the world itself is :mod:`swarm_sim.world`."""

    def __init__(self) -> None:
        super().__init__("simulator")
        p = self.declare_parameters(PARAMETERS)
        try:
            scenario = load_scenario(p["scenario"])
        except ScenarioError as exc:
            raise UsageError(f"parameter 'scenario': {exc}") from None
        try:
            sensor = sensor_of(p["sensing.profile"], {name: p[f"sensing.{name}"] for name in SENSING_SETTINGS})
        except ValueError as exc:
            raise UsageError(f"parameter {exc}") from None
        boids = {name: p[f"boids.{name}"] for name in PARAMETER_NAMES if p[f"boids.{name}"] is not None}
        self.scenario = replace(
            scenario,
            boids=scenario.boids.with_values(**boids),
            max_accel=scenario.max_accel if p["max_accel"] is None else p["max_accel"],
        )
        self.p = p
        self.time_limit_ticks = round(p["time_limit_s"] * TICKS_PER_SECOND)
        self.world: World = reset(
            self.scenario, p["defenders"], np.random.default_rng(p["seed"]), p["start_bearing_deg"]
        )
        self.state_pub = (
            self.create_publisher(WorldState, "/swarm/state", QOS_RELIABLE_LATEST) if p["publish_state"] else None
        )
        self.clock_pub = self.create_publisher(Clock, "/clock", QOS_BEST_EFFORT_LATEST)
        self.status_pub = self.create_publisher(EpisodeStatus, "/episode/status", QOS_LATCHED)
        self.poses_pub = self.create_publisher(views.PoseArray, "/swarm/defender_poses", QOS_DEFAULT)
        self.attacker_pub = self.create_publisher(views.PoseStamped, "/attacker/pose", QOS_DEFAULT)
        self.markers_pub = self.create_publisher(views.MarkerArray, "/visualization/markers", QOS_DEFAULT)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", QOS_DEFAULT)
        self.create_subscription(AccelStamped, "/attacker/cmd_accel", self.on_command, QOS_RELIABLE_LATEST)
        self.sensor: SensingModel | None = None
        self.accel_per_unit = 1.0 if sensor is None else 1.0 / (p["metres_per_px"] * PX_S2_PER_ACCEL)
        if sensor is not None:
            self.start_sensing(sensor)
        self.command = np.zeros(2)
        self.command_received_ns: int | None = None
        self.counts = {"commands_received": 0, "commands_dropped": 0, "ticks_without_command": 0}
        self.jitter = RollingStats(TICKS_PER_SECOND * 10)
        self.tick_cost = RollingStats(TICKS_PER_SECOND * 10)
        self.started_ns = time.monotonic_ns()
        self.tick_timer = None
        self.first_tick_ns = 0
        self.ended_ns: int | None = None
        self.last_phase: int | None = None
        self.idle = IdleWork(
            {
                "poses": IdleJob(lambda: self.p["pose_rate_hz"], self.publish_poses),
                "markers": IdleJob(lambda: self.p["markers_rate_hz"], self.publish_markers),
                "diagnostics": IdleJob(lambda: 1.0, self.publish_diagnostics),
                "young_garbage": IdleJob(lambda: self.p["rate_hz"], lambda: gc.collect(0)),
                "old_garbage": IdleJob(lambda: 0.2, gc.collect),
            }
        )
        self.command_latency = RollingStats(TICKS_PER_SECOND * 10)
        self.command_tick = 0
        self.expected_nodes = tuple(name.strip() for name in p["expected_nodes"].split(",") if name.strip())
        self.graph = NodeGraph(self) if self.expected_nodes else None
        self.warm_up()
        self.publish_status()
        self.start_timer = self.create_timer(0.01, self.wait_for_start)

    def warm_up(self) -> None:
        """Load the compiled kernel and build each message once, so that the first ticks are not late."""
        stamp = self.sim_stamp_ns()
        step(self.world, np.zeros(2), self.scenario, self.time_limit_ticks)
        for build in (
            lambda: views.world_state(self.world, self.scenario, stamp),
            lambda: views.world_markers(self.world, self.scenario, stamp),
        ):
            build().serialize()
        views.defender_poses_cdr(self.world, stamp)

    def start_sensing(self, sensor: SensingParams) -> None:
        """The robot-style publishers, the sensing model (its own random stream beside the episode's seed) and
        the latched goal."""
        self.sensor = SensingModel(sensor, np.random.default_rng([self.p["seed"], SENSING_STREAM]))
        self.odom_pub = self.create_publisher(Odometry, "/attacker/odom", QOS_RELIABLE_LATEST)
        self.detections_pub = self.create_publisher(views.PoseArray, "/attacker/detections", QOS_RELIABLE_LATEST)
        self.tracked_pub = self.create_publisher(TrackedDefenders, "/attacker/tracked_defenders", QOS_RELIABLE_LATEST)
        goal_pub = self.create_publisher(PoseStamped, "/attacker/goal", QOS_LATCHED)
        goal_pub.publish(robot_views.goal(self.scenario, self.sim_stamp_ns(), self.p["metres_per_px"]))

    def publish_sensed(self, stamp: int) -> None:
        """The attacker's odometry at ``stamp``, then every frame that has reached it by then."""
        metres = self.p["metres_per_px"]
        w = self.world
        self.sensor.sense(stamp, w.attacker_pos, w.defender_pos, w.defender_vel * PX_S_PER_VELOCITY)
        self.odom_pub.publish(robot_views.odometry(self.world, stamp, metres))
        for frame in self.sensor.arrived(stamp):
            self.detections_pub.publish_raw(robot_views.detections_cdr(frame, metres))
            if frame.ids is not None:
                self.tracked_pub.publish(robot_views.tracked_defenders(frame, metres))

    def subscribers_ready(self) -> bool:
        """Whether every expected subscriber of /swarm/state (when it is published) and of the detections has
        matched, and each expected node has a reader matched with one of them."""
        if self.state_pub is not None and self.state_pub.get_subscription_count() < self.p["expected_subscribers"]:
            return False
        world = [] if self.state_pub is None else [self.state_pub]
        if self.sensor is not None:
            sensed = self.detections_pub.get_subscription_count() + self.tracked_pub.get_subscription_count()
            if sensed < self.p["expected_sensing_subscribers"]:
                return False
            world += [self.detections_pub, self.tracked_pub]
        if self.graph is None:
            return True
        matched = set().union(*(pub.matched_reader_gids() for pub in world))
        return all(self.graph.readers(name) & matched for name in self.expected_nodes)

    # commands -------------------------------------------------------------------------------------------------
    def on_command(self, msg: Any) -> None:
        """A command counts if it is finite and computed from a published state no older than the command in
        effect (a command stamped in the future, or from an older state, comes from no planner of this
        episode). In sensing mode commands come as a robot's, in m/s² (``metres_per_px``)."""
        accel = np.array([msg.accel.linear.x, msg.accel.linear.y]) * self.accel_per_unit
        tick = stamp_tick(stamp_ns(msg.header))
        if not np.all(np.isfinite(accel)) or not self.command_tick <= tick <= self.world.tick:
            self.counts["commands_dropped"] += 1
            return
        self.counts["commands_received"] += 1
        self.command = accel
        self.command_received_ns = time.monotonic_ns()
        self.command_tick = tick

    def current_command(self, now_ns: int) -> np.ndarray:
        if self.world.tick < self.p["observe_ticks"]:
            return np.zeros(2)
        if self.command_received_ns is None or now_ns - self.command_received_ns > self.p["cmd_timeout_s"] * 1e9:
            self.counts["ticks_without_command"] += 1
            return np.zeros(2)
        self.command_latency.add(self.world.tick - self.command_tick)
        return self.command

    # ticking ---------------------------------------------------------------------------------------------------
    def wait_for_start(self) -> None:
        """Tick 0 waits until the expected subscribers are matched, so that nobody gets a head start."""
        if self.tick_timer is not None or self.ended_ns is not None:
            return
        if self.subscribers_ready():
            self.start_timer.cancel()
            # The garbage collector runs in the slack between ticks (idle_work), not at random inside one.
            gc.collect()
            gc.freeze()
            gc.disable()
            self.tick_timer = self.create_timer(1.0 / self.p["rate_hz"], self.tick, catch_up=True)
            self.started_ns = time.monotonic_ns()
            self.publish_state()
        elif time.monotonic_ns() - self.started_ns > self.p["start_timeout_s"] * 1e9:
            self.get_logger().error(
                f"the expected subscribers ({self.p['expected_subscribers']} of /swarm/state, "
                f"{self.p['expected_sensing_subscribers']} of the detections) did not all match after "
                f"{self.p['start_timeout_s']:g} s; giving up"
            )
            self.context.request_stop(1)

    def sim_stamp_ns(self) -> int:
        return tick_stamp_ns(self.world.tick)

    def publish_state(self) -> None:
        stamp = self.sim_stamp_ns()
        self.clock_pub.publish(Clock(clock=header(stamp).stamp))
        if self.state_pub is not None:
            self.state_pub.publish(views.world_state(self.world, self.scenario, stamp))
        if self.sensor is not None:
            self.publish_sensed(stamp)

    def tick(self) -> None:
        if self.ended_ns is not None:
            if time.monotonic_ns() - self.ended_ns >= self.p["linger_s"] * 1e9:
                self.context.request_stop(0)
            return
        timer = self.tick_timer
        t0 = time.monotonic_ns()
        if timer.calls == 1:
            self.first_tick_ns = t0
        self.jitter.add((timer.actual_call_time_ns - timer.expected_call_time_ns) / 1e6)
        self.world = step(self.world, self.current_command(t0), self.scenario, self.time_limit_ticks)
        self.publish_state()
        self.tick_cost.add((time.monotonic_ns() - t0) / 1e6)
        if self.world.outcome is not None or self.phase() != self.last_phase or self.world.tick % 60 == 0:
            self.publish_status()
        if self.world.outcome is not None:
            self.ended_ns = time.monotonic_ns()
            self.publish_diagnostics()
            self.get_logger().info(
                f"episode over: {self.world.outcome.value} at tick {self.world.tick} ({self.world.elapsed_s:.2f} s)"
            )
            return
        self.idle_work(timer)

    def idle_work(self, timer: Any) -> None:
        """Poses, markers, diagnostics and garbage collection, each only when it fits before the next deadline
        (:class:`swarm_sim.idle.IdleWork`)."""
        self.idle.run(time.monotonic_ns, timer.next_call_ns)

    # outputs --------------------------------------------------------------------------------------------------
    def phase(self) -> int:
        if self.world.outcome is None and self.world.tick < self.p["observe_ticks"]:
            return EpisodeStatus.PHASE_OBSERVING
        if self.world.outcome is None and self.tick_timer is None:
            return EpisodeStatus.PHASE_OBSERVING
        return PHASES[self.world.outcome]

    def publish_status(self) -> None:
        self.last_phase = self.phase()
        self.status_pub.publish(
            EpisodeStatus(
                header=header(self.sim_stamp_ns()),
                phase=self.last_phase,
                tick=self.world.tick,
                elapsed_s=self.world.elapsed_s,
                outcome=self.world.outcome.value if self.world.outcome else "",
            )
        )

    def publish_poses(self) -> None:
        stamp = self.sim_stamp_ns()
        self.poses_pub.publish_raw(views.defender_poses_cdr(self.world, stamp))
        self.attacker_pub.publish(views.attacker_pose(self.world, stamp))

    def publish_markers(self) -> None:
        self.markers_pub.publish(views.world_markers(self.world, self.scenario, self.sim_stamp_ns()))

    def publish_diagnostics(self) -> None:
        timer = self.tick_timer
        span = (timer.actual_call_time_ns - self.first_tick_ns) / 1e9 if timer and timer.calls > 1 else 0.0
        values: dict[str, Any] = {
            "tick": self.world.tick,
            "rate_hz_target": self.p["rate_hz"],
            "rate_hz_achieved": (timer.calls - 1) / span if span > 0 else 0.0,
            "overruns": timer.overruns if timer else 0,
            **self.jitter.summary("jitter_ms"),
            **self.tick_cost.summary("tick_cost_ms"),
            **self.command_latency.summary("command_latency_ticks"),
            **self.counts,
            "dropped.undecodable": self.undecodable(),
            **{f"idle_skipped.{name}": self.idle.skipped_.get(name, 0) for name in self.idle.jobs},
        }
        level = WARN if values["overruns"] or self.counts["commands_dropped"] else OK
        self.diag_pub.publish(diagnostic_array(self.sim_stamp_ns(), "simulator: ticks", values, level))


def main(args: list[str] | None = None) -> int:
    return run_node(Simulator, prog="simulator", description=__doc__.splitlines()[0], parameters=PARAMETERS, args=args)


if __name__ == "__main__":
    sys.exit(main())
