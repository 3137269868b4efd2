"""Sensing mode as real processes over DDS (ARCHITECTURE.md section 11): the simulator publishes what the attacker
senses as a robot would, and an episode whose model and planner take only that runs without /swarm/state."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from swarm_msgs_py.convert import stamp_ns
from swarm_msgs_py.robot import Odometry, PoseArray, PoseStamped, read_detections, read_goal, read_odometry
from swarm_msgs_py.runtime import QOS_LATCHED, QOS_RELIABLE_LATEST, Node, message_type
from swarm_sim.scenario import PX_S2_PER_ACCEL, PX_S_PER_VELOCITY, load_scenario
from swarm_sim.sensing import PROFILES

from conftest import spin_until, start

pytestmark = pytest.mark.slow
CLI = str(Path(sys.executable).parent / "swarm-infiltration")
EpisodeStatus = message_type("swarm_msgs/msg/EpisodeStatus")
WorldState = message_type("swarm_msgs/msg/WorldState")
AccelStamped = message_type("geometry_msgs/msg/AccelStamped")
METRES = 0.05
ACCEL_PX = 0.004
"""The robot's command in the world's unit (px per tick, per tick): far below the clip, so what it does shows."""
RANGE_PX = 3400.0
"""Nearer than the attacker's start to the target: some of the swarm in range, some not."""


class Robot(Node):
    """What a robot's planner would subscribe to, read as the nodes read it; it commands ``ACCEL_PX`` along +y
    in m/s² on every odometry."""

    def __init__(self, context) -> None:
        super().__init__("robot", context=context)
        self.frames, self.odoms, self.goals, self.states, self.statuses = [], [], [], [], []
        self.cmd = self.create_publisher(AccelStamped, "/attacker/cmd_accel", QOS_RELIABLE_LATEST)
        self.create_subscription(PoseArray, "/attacker/detections", self.frames.append, QOS_RELIABLE_LATEST)
        self.create_subscription(Odometry, "/attacker/odom", self.on_odom, QOS_RELIABLE_LATEST)
        self.create_subscription(PoseStamped, "/attacker/goal", self.goals.append, QOS_LATCHED)
        self.create_subscription(WorldState, "/swarm/state", self.states.append, QOS_RELIABLE_LATEST)
        self.create_subscription(EpisodeStatus, "/episode/status", self.statuses.append, QOS_LATCHED)

    def on_odom(self, msg) -> None:
        self.odoms.append(msg)
        cmd = AccelStamped(header=msg.header)
        cmd.accel.linear.y = ACCEL_PX * PX_S2_PER_ACCEL * METRES
        self.cmd.publish(cmd)


def test_the_simulator_publishes_what_a_field_sensor_sees_in_metres_and_takes_si_commands(context, node_env):
    field = PROFILES["field"]
    robot = Robot(context)
    args = ["swarm-sim", "--ros-args", "-p", "scenario:=medium", "-p", "defenders:=120", "-p", "time_limit_s:=3.0"]
    args += ["-p", "sensing.profile:=field", "-p", f"metres_per_px:={METRES}", "-p", "publish_state:=false"]
    args += ["-p", "expected_sensing_subscribers:=1", "-p", "linger_s:=0.2", "-p", f"sensing.range_px:={RANGE_PX}"]
    sim = start(args, node_env)
    done = spin_until(context, lambda: any(s.outcome for s in robot.statuses) and sim.poll() is not None, 60)
    _out, err = sim.communicate(timeout=30)
    assert done and sim.returncode == 0, err
    frames = [read_detections(f, "world", 1000) for f in robot.frames]
    odoms = {o.stamp_ns: o for o in (read_odometry(m, "world") for m in robot.odoms)}
    stamps = np.array([f.stamp_ns for f in frames])
    assert not robot.states  # no ground truth on the wire
    assert 80 <= len(frames) <= 92  # 30 Hz over 3 s of sim time, less the latency's frame or two
    assert np.median(np.diff(stamps)) == pytest.approx(1e9 / field.rate_hz, rel=0.05)
    goal = read_goal(robot.goals[-1], "world")
    np.testing.assert_allclose(goal.position, np.asarray(load_scenario("medium").target) * METRES)
    seen = 0
    for frame in frames:
        attacker = odoms[frame.stamp_ns].position  # the odometry of the tick the frame was measured at
        distance_px = np.hypot(*(frame.positions - attacker).T) / METRES
        assert np.all(distance_px <= RANGE_PX + 5 * field.sigma_px)
        seen += len(frame.positions)
    assert 0 < seen < 0.95 * 120 * len(frames)
    assert robot.odoms[0].child_frame_id == "attacker" and len(odoms) >= 170
    assert stamp_ns(robot.frames[0].header) in odoms
    final = odoms[max(odoms)]  # the commands in m/s² moved the attacker by ACCEL_PX per tick, per tick
    most = ACCEL_PX * len(odoms) * PX_S_PER_VELOCITY * METRES
    assert 0.5 * most < final.velocity[1] <= most and abs(final.velocity[0]) < 1e-6


def test_an_episode_on_field_sensing_runs_without_the_ground_truth(tmp_path, domain_id):
    """The model and the planner take only the robot-style topics: with /swarm/state not published at all, the graph
    still tracks, learns, plans and commands the attacker to an outcome, and the recording holds what it sensed.
    The field sensor in full view (``--sensing-range-px 0``): the attacker sees the swarm from its start and
    holds there while the model learns, so the model has learned whatever the outcome."""
    record = tmp_path / "sensed.mcap"
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    run = ["run", "--sensing", "field", "--scenario", "medium", "--defenders", "30", "--time-limit-s", "60"]
    run += ["--sensing-range-px", "0", "--sim-param", "publish_state:=false", "--record", str(record), "--json"]
    proc = subprocess.run([CLI, *run], env=env, capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    planner, model = summary["planner_status"], summary["model"]
    assert summary["outcome"] in ("reached", "captured", "timeout") and summary["sensing"] == "field"
    assert float(planner["decisions"]) > 100 and float(planner["approach_decisions"]) > 0
    assert float(planner["inputs_dropped"]) == 0 == float(model["inputs_dropped"])
    assert float(model["cycles"]) > 10 and float(model["tracks"]) > 0 and float(planner["tracks"]) > 0
    with AnyReader([record]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts.get("/swarm/state", 0) == 0
    assert counts["/attacker/detections"] > 100 and counts["/attacker/odom"] > 200
    assert counts["/attacker/goal"] == 1 and counts["/attacker/cmd_accel"] > 100


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--sensing", "lidar"], "invalid choice: 'lidar'"),
        (["--sensing-detection-probability", "1.5"], "expected a probability in [0, 1]"),
        (["--sensing-sigma-px", "nan"], "expected a finite number >= 0"),
        (["--sensing-identities", "maybe"], "expected on or off"),
        (["--metres-per-px", "0.1"], "--metres-per-px 0.1 needs --sensing perfect or field"),
    ],
)
def test_sensing_usage_errors_exit_2(args, message):
    proc = subprocess.run([CLI, "run", *args], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr
