"""The simulator as a real process over DDS: ticks, outcomes, commands (clipped, NaN dropped, timeouts),
standard-type poses, markers and diagnostics, and usage errors."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_msgs_py.convert import header, unpack_world_state
from swarm_msgs_py.diagnostics import values_of
from swarm_msgs_py.runtime import (
    QOS_BEST_EFFORT_LATEST,
    QOS_DEFAULT,
    QOS_LATCHED,
    QOS_RELIABLE_LATEST,
    Node,
    message_type,
)
from swarm_sim.scenario import stamp_tick

from conftest import spin_until, start

pytestmark = pytest.mark.slow

WorldState = message_type("swarm_msgs/msg/WorldState")
EpisodeStatus = message_type("swarm_msgs/msg/EpisodeStatus")
AccelStamped = message_type("geometry_msgs/msg/AccelStamped")
PoseArray = message_type("geometry_msgs/msg/PoseArray")
PoseStamped = message_type("geometry_msgs/msg/PoseStamped")
MarkerArray = message_type("visualization_msgs/msg/MarkerArray")
DiagnosticArray = message_type("diagnostic_msgs/msg/DiagnosticArray")
Clock = message_type("rosgraph_msgs/msg/Clock")


class Observer(Node):
    """Records what the simulator publishes; ``steer`` turns each state into a command (a test planner)."""

    def __init__(self, context, steer=None) -> None:
        super().__init__("observer", context=context)
        self.states, self.statuses, self.poses, self.attacker, self.markers, self.diags, self.clock = (
            [] for _ in range(7)
        )
        self.steer = steer
        self.cmd = self.create_publisher(AccelStamped, "/attacker/cmd_accel", QOS_RELIABLE_LATEST)
        self.create_subscription(WorldState, "/swarm/state", self.on_state, QOS_RELIABLE_LATEST)
        self.create_subscription(EpisodeStatus, "/episode/status", self.statuses.append, QOS_LATCHED)
        self.create_subscription(PoseArray, "/swarm/defender_poses", self.poses.append, QOS_DEFAULT)
        self.create_subscription(PoseStamped, "/attacker/pose", self.attacker.append, QOS_DEFAULT)
        self.create_subscription(MarkerArray, "/visualization/markers", self.markers.append, QOS_DEFAULT)
        self.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, QOS_DEFAULT)
        self.create_subscription(Clock, "/clock", self.clock.append, QOS_BEST_EFFORT_LATEST)

    def on_state(self, msg) -> None:
        world = unpack_world_state(msg)
        self.states.append(world)
        command = None if self.steer is None else self.steer(world)
        if command is not None:
            ax, ay = command
            cmd = AccelStamped(header=header(world.stamp_ns))
            cmd.accel.linear.x, cmd.accel.linear.y = float(ax), float(ay)
            self.cmd.publish(cmd)

    def final(self):
        return next((s for s in self.statuses if s.outcome), None)


def run_episode(context, node_env, params, steer=None, timeout=60):
    observer = Observer(context, steer)
    args = ["swarm-sim", "--ros-args", "-p", "expected_subscribers:=1", "-p", "linger_s:=0.5"]
    for key, value in params.items():
        args += ["-p", f"{key}:={value}"]
    sim = start(args, node_env)
    finished = spin_until(context, lambda: observer.final() is not None and sim.poll() is not None, timeout)
    _out, err = sim.communicate(timeout=30)
    assert finished, f"no outcome; simulator said: {err}"
    assert sim.returncode == 0, err
    return observer, err


def towards_target(gain):
    def steer(world):
        d = world.target - world.attacker_pos
        return d / np.linalg.norm(d) * gain

    return steer


def test_reaches_the_target_with_commands_clipped(context, node_env):
    observer, _ = run_episode(
        context,
        node_env,
        {"defenders": 0, "rate_hz": 600.0, "max_accel": 0.1, "start_bearing_deg": 0.0},
        steer=towards_target(5.0),
    )
    final = observer.final()
    assert (final.outcome, final.phase) == ("reached", EpisodeStatus.PHASE_REACHED)
    speeds = [np.linalg.norm(w.attacker_vel) for w in observer.states[60:]]
    assert max(speeds) <= 1.1 + 1e-9  # commands of 5.0 clipped to max_accel 0.1
    # 3490 px at 2.2 px per tick, plus the first ticks of acceleration and a tick or two of command latency
    assert 3490 / 2.2 < final.tick < 3490 / 2.2 + 40
    ticks = [w.tick for w in observer.states]
    assert ticks == sorted(set(ticks)) and ticks[0] == 0  # keep-last 1: the newest state, in order
    last_clock = observer.clock[-1].clock
    assert stamp_tick(last_clock.sec * 10**9 + last_clock.nanosec) == final.tick


def test_times_out_with_no_commands_and_reports_diagnostics(context, node_env):
    observer, _ = run_episode(
        context, node_env, {"defenders": 30, "rate_hz": 300.0, "time_limit_s": 4.0, "scenario": "easy"}
    )
    final = observer.final()
    assert (final.outcome, final.tick, final.elapsed_s) == ("timeout", 240, 4.0)
    assert all(w.defender_pos.shape == (30, 2) for w in observer.states)
    assert observer.poses and len(observer.poses[-1].poses) == 30 and observer.attacker
    namespaces = {m.ns for m in observer.markers[-1].markers}
    assert namespaces == {"defenders", "attacker", "target", "waypoints"}
    values = values_of(observer.diags[-1])
    assert int(values["tick"]) == 240 and int(values["commands_received"]) == 0
    assert {"jitter_ms_p50", "jitter_ms_p99", "overruns", "rate_hz_achieved"} <= set(values)


def test_capture_ends_the_episode(context, node_env, tmp_path):
    trap = tmp_path / "trap.yaml"
    # The defenders' only waypoint is the attacker's start: they drive onto it.
    trap.write_text("waypoints: [[610, 500]]\nattacker_distance: 60\nspawn: [560, 500]\n")
    observer, _ = run_episode(
        context, node_env, {"defenders": 10, "rate_hz": 600.0, "scenario": str(trap), "start_bearing_deg": 0.0}
    )
    assert observer.final().outcome == "captured" and observer.final().tick < 120


def test_non_finite_commands_are_dropped_and_counted(context, node_env):
    sent = []

    def steer(world):  # NaN for the first 90 of 120 ticks: all of them arrive before the final diagnostics
        if world.tick < 90:
            sent.append(world.tick)
            return float("nan"), 0.0
        return None

    params = {"defenders": 0, "rate_hz": 60.0, "time_limit_s": 2.0, "observe_ticks": 0}  # commands apply at once
    observer, _ = run_episode(context, node_env, params, steer=steer)
    values = values_of(observer.diags[-1])
    assert int(values["commands_received"]) == 0
    # every command that arrived was dropped; a reliable keep-last-1 writer may overwrite one under load
    assert 0.9 * len(sent) <= int(values["commands_dropped"]) <= len(sent) and len(sent) > 45
    assert np.array_equal(observer.states[-1].attacker_vel, [0.0, 0.0])  # nothing reached the attacker


def test_bad_scenario_file_is_a_usage_error(node_env, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("waypoints: [[1, 2]]\ncapture_radius: zero\n")
    proc = start(["swarm-sim", "--ros-args", "-p", f"scenario:={bad}"], node_env)
    _out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and "field 'capture_radius' = 'zero' is invalid" in err
    assert err.strip().count("\n") == 0


def test_tick_0_waits_for_the_expected_nodes_however_many_readers_from_outside_have_matched(context, node_env):
    """An outside reader fills ``expected_subscribers`` at once; tick 0 still waits for the node named in
    ``expected_nodes`` (its reader's gid, on ros_discovery_info), so that node's first state is tick 0."""
    outsider, latecomer = Node("outsider", context=context), Node("latecomer", context=context)
    early: list = []
    outsider.create_subscription(WorldState, "/swarm/state", early.append, QOS_RELIABLE_LATEST)
    args = ["swarm-sim", "--ros-args", "-p", "expected_subscribers:=1", "-p", "expected_nodes:=latecomer"]
    sim = start([*args, "-p", "time_limit_s:=1.0", "-p", "linger_s:=0.5", "-p", "defenders:=5"], node_env)
    try:
        matched = spin_until(context, lambda: outsider.subscriptions[0].get_publisher_count() > 0, timeout=60)
        assert matched and not spin_until(context, lambda: bool(early), timeout=2.0), [s.tick for s in early]
        late: list = []
        latecomer.create_subscription(WorldState, "/swarm/state", late.append, QOS_RELIABLE_LATEST)
        assert spin_until(context, lambda: bool(late), timeout=30), "no state after the expected node subscribed"
        assert late[0].tick == 0 and early[0].tick == 0, (late[0].tick, early[0].tick)
    finally:
        sim.terminate()
        sim.communicate(timeout=30)
