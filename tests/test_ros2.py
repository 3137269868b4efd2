"""The graph as a ROS 2 Jazzy user sees it (issue 20), checked with a real ROS 2: its ``ros2`` CLI, rclpy and
colcon with the rosidl generators, against our processes on a private domain, loopback only.

ROS 2 is found when ``ROS_DISTRO`` is ``jazzy`` with ``ros2`` on PATH (a sourced installation), or at
``$SWARM_ROS2_SETUP`` or ``/opt/ros/jazzy/env.sh`` (where ``.ci/run`` installs ``../shared/ros2-jazzy``);
without one every test here is skipped with that reason. The project never needs ROS 2 at run time.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml

from swarm_msgs_py.definitions import custom_type_names, type_hash
from swarm_msgs_py.runtime import QOS_LATCHED
from swarm_msgs_py.topics import TOPICS
from swarm_sim.scenario import load_scenario

from conftest import REPO, start

pytestmark = pytest.mark.slow


def ros2(
    env: dict[str, str],
    domain_id: int | None,
    *args: str,
    timeout: float = 60,
    check: bool = True,
    errors: bool = False,
) -> str:
    """Run a ``ros2`` command on ``domain_id``; its stdout (and stderr with ``errors``; with ``check``: an
    assertion unless it succeeds)."""
    env = dict(env)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    proc = subprocess.run(["ros2", *args], env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0 or not check, f"ros2 {' '.join(args)}: {proc.stdout[-2000:]}{proc.stderr[-2000:]}"
    return proc.stdout + proc.stderr if errors else proc.stdout


def wait_for_graph(env: dict[str, str], domain_id: int, nodes: tuple[str, ...], subscribers: dict[str, int]) -> None:
    """Until ``ros2 node list`` shows ``nodes`` and each topic of ``subscribers`` has that many subscriptions
    (nodes take seconds to start on a busy machine)."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        ready = set(nodes) <= set(ros2(env, domain_id, "node", "list", "--no-daemon").split())
        for topic, count in subscribers.items():
            info = ros2(env, domain_id, "topic", "info", "--no-daemon", topic, check=False) if ready else ""
            ready = ready and f"Subscription count: {count}" in info
        if ready:
            return
    raise AssertionError(f"nodes {nodes} and subscriptions {subscribers} not seen in 120 s")


def stop_launch(launch: subprocess.Popen) -> None:
    """End a ``ros2 launch`` started in its own session and every node it started: SIGINT to the group (what
    launch shuts down on), then SIGKILL to whatever of the group is left, so that no node outlives the test."""
    group = os.getpgid(launch.pid)
    os.killpg(group, signal.SIGINT)
    with contextlib.suppress(subprocess.TimeoutExpired):
        launch.wait(timeout=20)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(group, signal.SIGKILL)
    launch.wait()


def stop(*procs: subprocess.Popen) -> None:
    for proc in procs:
        proc.terminate()
    for proc in procs:
        try:
            proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


@pytest.mark.parametrize("name", custom_type_names())
def test_ros2_interface_show_reads_our_types(workspace, name):
    shown = ros2(workspace, None, "interface", "show", name)
    msg = REPO / "src/swarm_msgs/msg" / f"{name.rsplit('/', 1)[1]}.msg"
    fields = [line.split("#")[0].strip() for line in msg.read_text().splitlines()]
    assert all(f in shown for f in fields if f), shown


@pytest.mark.parametrize("name", custom_type_names())
def test_our_type_hashes_equal_the_ones_rosidl_computes(workspace, name):
    base = name.rsplit("/", 1)[1]
    description = Path(workspace["INSTALL_BASE"]) / "swarm_msgs/share/swarm_msgs/msg" / f"{base}.json"
    hashes = {h["type_name"]: h["hash_string"] for h in json.loads(description.read_text())["type_hashes"]}
    assert hashes[name] == type_hash(name)


def test_ros2_topic_echo_reads_the_world_state(workspace, node_env, domain_id):
    sim = start(["swarm-sim", "--ros-args", "-p", "defenders:=12", "-p", "time_limit_s:=600.0"], node_env)
    echo = ("topic", "echo", "--once", "--no-daemon")
    try:  # with the type named, echo waits for the publisher (without, it gives up if discovery is not done)
        state = ros2(workspace, domain_id, *echo, "/swarm/state", "swarm_msgs/msg/WorldState", timeout=90)
        status = ros2(workspace, domain_id, *echo, "/episode/status", "swarm_msgs/msg/EpisodeStatus", timeout=90)
    finally:
        stop(sim)
    assert "tick:" in state and "defender_x:" in state and "capture_radius: 6.0" in state, state
    assert "phase:" in status and "outcome:" in status, status


SUBSCRIBER = textwrap.dedent(
    """
    import importlib, json, sys, time
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
    topics, latched = json.loads(sys.argv[1]), json.loads(sys.argv[3])
    # a latched topic is published once: a late joiner reads it as ROS users do, transient local
    late_joiner = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    rclpy.init()
    node = rclpy.create_node("ros_user")
    seen = {name: 0 for name in topics}
    def counter(name):
        def on_message(msg):
            seen[name] += 1
        return on_message
    for name, kind in topics.items():
        pkg, _, base = kind.split("/")
        cls = getattr(importlib.import_module(f"{pkg}.msg"), base)
        qos = late_joiner if name in latched else qos_profile_sensor_data
        node.create_subscription(cls, name, counter(name), qos)
    deadline = time.monotonic() + float(sys.argv[2])
    while time.monotonic() < deadline and not all(seen.values()):
        rclpy.spin_once(node, timeout_sec=0.1)
    print(json.dumps(seen))
    """
)


def test_an_rclpy_node_subscribes_to_every_topic_of_the_graph(workspace, node_env, domain_id):
    """A simulator (with the robot-style topics of sensing mode, ARCHITECTURE.md section 11), both models (HAS and
    DSS, as two nodes) and a planner (also on /attacker/cmd_vel); an rclpy node subscribes to every topic of
    ARCHITECTURE.md sections 4 and 11 with our types and receives each of them. The simulator starts once
    every other node is in the graph: an episode can end (the attacker reaches the target) before a node that
    starts late on a busy machine has seen a state."""
    common = ["-p", "observe_ticks:=120"]
    nodes = [
        start(["swarm-model", "--ros-args", "-p", "model:=has", *common], node_env),
        start(["swarm-model", "--ros-args", "-r", "__node:=dss_model", "-p", "model:=dss1", *common], node_env),
        start(["swarm-planner", "--ros-args", "-p", "planner:=has_cem", "-p", "cmd_vel:=true"], node_env),
    ]
    env = dict(workspace, ROS_DOMAIN_ID=str(domain_id))
    topics = json.dumps({t.name: t.type for t in TOPICS})
    subscriber = subprocess.Popen(
        [sys.executable, "-c", SUBSCRIBER, topics, "150", json.dumps([t.name for t in TOPICS if t.qos is QOS_LATCHED])],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for_graph(
            workspace, domain_id, ("/swarm_model", "/dss_model", "/planner", "/ros_user"), {"/swarm/state": 4}
        )
        sim = ["swarm-sim", "--ros-args", "-p", "defenders:=12", "-p", "time_limit_s:=600.0"]
        sim += ["-p", "sensing.profile:=perfect"]
        nodes.append(start([*sim, *common], node_env))
        out, err = subscriber.communicate(timeout=200)
    finally:
        stop(subscriber, *nodes)
    assert subscriber.returncode == 0, err[-3000:]
    seen = json.loads(out.strip().splitlines()[-1])
    assert all(seen.values()), seen


def test_ros2_param_lists_gets_describes_dumps_and_sets_on_every_node(workspace, node_env, domain_id):
    nodes = [
        start(["swarm-sim", "--ros-args", "-p", "defenders:=12", "-p", "time_limit_s:=600.0"], node_env),
        start(["swarm-model", "--ros-args", "-p", "model:=has"], node_env),
        start(["swarm-planner", "--ros-args", "-p", "planner:=dss1_cem"], node_env),
    ]

    def param(*args: str) -> str:  # ros2 param set reports a refusal on stderr, with status 0
        return ros2(
            workspace, domain_id, "param", args[0], "--no-daemon", *args[1:], timeout=90, errors=args[0] == "set"
        )

    try:
        wait_for_graph(workspace, domain_id, ("/simulator", "/swarm_model", "/planner"), {})
        for node, name, shown in [
            ("/simulator", "defenders", "Integer value is: 12"),
            ("/swarm_model", "model", "String value is: has"),
            ("/planner", "budget_ms", "Double value is: 12.0"),
        ]:
            assert name in param("list", node).split()
            assert shown in param("get", node, name)
            assert f"Parameter name: {name}" in param("describe", node, name)
            dumped = yaml.safe_load(param("dump", node))
            assert name in dumped[node]["ros__parameters"] and "use_sim_time" in dumped[node]["ros__parameters"]
        # every rclpy node (the ros2 CLI's own included) announces its parameters there: take the planner's
        echo = [
            "ros2",
            "topic",
            "echo",
            "--once",
            "--no-daemon",
            "--filter",
            "m.node == '/planner'",
            "/parameter_events",
        ]
        events = subprocess.Popen(
            [*echo, "rcl_interfaces/msg/ParameterEvent"],
            env=dict(workspace, ROS_DOMAIN_ID=str(domain_id)),
            stdout=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 90
        while events.poll() is None and time.monotonic() < deadline:  # each set publishes an event
            assert "Set parameter successful" in param("set", "/planner", "budget_ms", "8.0")
        if events.poll() is None:
            events.kill()
        heard = events.communicate(timeout=15)[0]
        assert events.returncode == 0 and "node: /planner" in heard, heard
        assert "Double value is: 8.0" in param("get", "/planner", "budget_ms")
        assert "Read only: true" in param("describe", "/simulator", "defenders")
        refused = param("set", "/simulator", "defenders", "20")
        assert "Setting parameter failed" in refused and "read-only while the node runs" in refused
        invalid = param("set", "/planner", "budget_ms", "abc")
        assert "Setting parameter failed" in invalid and "expected a float >= 0" in invalid
        assert "Integer value is: 12" in param("get", "/simulator", "defenders")
        assert all(n.poll() is None for n in nodes), "a node exited"
    finally:
        stop(*nodes)


def test_ros2_bag_info_reads_our_recording_and_bag_play_drives_our_nodes(workspace, node_env, domain_id, tmp_path):
    bag = tmp_path / "episode.mcap"
    run = [sys.executable, "-m", "swarm_infiltration.cli", "run", "--planner", "naive", "--defenders", "12"]
    run += ["--time-limit-s", "5", "--record", str(bag), "--domain-id", str(domain_id)]
    proc = subprocess.run(run, env=node_env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    info = ros2(workspace, None, "bag", "info", str(bag))
    assert "ROS Distro:        jazzy" in info and "swarm_msgs/msg/WorldState" in info, info
    nodes = [
        start(["swarm-model", "--ros-args", "-p", "model:=has", "-p", "window:=10"], node_env),
        start(["swarm-planner", "--ros-args", "-p", "planner:=naive"], node_env),
    ]
    env = dict(workspace, ROS_DOMAIN_ID=str(domain_id))
    echoes: list[subprocess.Popen] = []
    try:
        wait_for_graph(workspace, domain_id, ("/swarm_model", "/planner"), {"/swarm/state": 2})
        heard_topics = {"/swarm_model/ellipses": "swarm_msgs/msg/EllipseForecast"}
        heard_topics["/attacker/cmd_accel"] = "geometry_msgs/msg/AccelStamped"
        for topic, kind in heard_topics.items():
            echo = ["ros2", "topic", "echo", "--once", "--no-daemon", topic, kind]
            echoes.append(subprocess.Popen(echo, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
        wait_for_graph(workspace, domain_id, (), dict.fromkeys(heard_topics, 1))
        play = ["bag", "play", "--disable-keyboard-controls", str(bag), "--topics", "/swarm/state"]
        ros2(workspace, domain_id, *play, "/episode/status", "/clock", timeout=60)
        deadline = time.monotonic() + 60
        while any(e.poll() is None for e in echoes) and time.monotonic() < deadline:
            time.sleep(0.1)  # the echoes print what they heard and exit
    finally:
        for echo in echoes:
            if echo.poll() is None:
                echo.kill()
        heard = [echo.communicate(timeout=15)[0] for echo in echoes]
        stop(*nodes)
    assert all(e.returncode == 0 for e in echoes), heard
    assert "observed_xc:" in heard[0] and "accel:" in heard[1], heard


def test_a_bag_recorded_by_ros2_bag_record_is_read_by_report_and_replay(workspace, node_env, domain_id, tmp_path):
    topics = ["/clock", "/swarm/state", "/episode/status", "/attacker/cmd_accel", "/swarm/defender_poses"]
    env = dict(workspace, ROS_DOMAIN_ID=str(domain_id))
    recorder = subprocess.Popen(
        ["ros2", "bag", "record", "-s", "mcap", "-o", str(tmp_path / "bag"), *topics],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    sim = start(["swarm-sim", "--ros-args", "-p", "defenders:=12", "-p", "time_limit_s:=4.0"], node_env)
    planner = start(["swarm-planner", "--ros-args", "-p", "planner:=naive"], node_env)
    try:
        sim.communicate(timeout=120)  # the simulator exits after the episode's outcome
    finally:
        recorder.send_signal(2)  # SIGINT: rosbag2 closes the file and writes metadata.yaml
        log = recorder.communicate(timeout=60)[0]
        stop(planner)
    assert recorder.returncode == 0, log[-2000:]
    bag = tmp_path / "bag" / "bag_0.mcap"
    cli = [sys.executable, "-m", "swarm_infiltration.cli"]
    reported = subprocess.run([*cli, "report", str(bag), "--json"], env=node_env, capture_output=True, text=True)
    assert reported.returncode == 0, reported.stderr
    summary = json.loads(reported.stdout)
    assert summary["outcome"] == "timeout" and summary["defenders_seen"] == 12 and not summary["configured"]
    replay = [*cli, "replay", str(bag), "--rate", "10", "--domain-id", str(domain_id)]
    replayed = subprocess.run(replay, env=node_env, capture_output=True, text=True, timeout=120)
    assert replayed.returncode == 0 and "replayed" in replayed.stdout, replayed.stderr


def test_ros2_launch_runs_an_episode_and_records_it(workspace, node_env, domain_id, tmp_path):
    args = ["planner:=naive", "defenders:=12", "time_limit_s:=4.0", f"record:={tmp_path / 'bag'}"]
    env = dict(workspace, ROS_DOMAIN_ID=str(domain_id))
    proc = subprocess.run(
        ["ros2", "launch", "attacker_planner", "episode.launch.py", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    cli = [sys.executable, "-m", "swarm_infiltration.cli"]
    bag = tmp_path / "bag" / "bag_0.mcap"
    reported = subprocess.run([*cli, "report", str(bag), "--json"], env=node_env, capture_output=True, text=True)
    assert reported.returncode == 0, reported.stderr
    summary = json.loads(reported.stdout)
    assert summary["outcome"] == "timeout" and summary["defenders_seen"] == 12


def test_an_rclpy_robot_is_driven_to_the_target_by_our_model_and_planner(workspace, domain_id, tmp_path):
    """Our DSS model and sequence search, wired to a robot by ``ros2 launch attacker_planner robot.launch.py``
    (ARCHITECTURE.md section 11): an rclpy program (``tests/ros2_robot.py``) plays the robot under its own topic
    names and frame, in metres, at its own 50 Hz and with its own clock (wall time), publishing noisy, lossy,
    unordered detections and its odometry and taking velocity commands; it reaches the target. Nobody publishes
    /swarm/state."""
    scenario = load_scenario("medium")
    args = ["frame_id:=map", "metres_per_px:=0.05", "sensor_sigma_px:=1.0", "goal:=/goal_pose"]
    args += [f"target_radius_px:={scenario.target_radius}", f"capture_radius_px:={scenario.capture_radius}"]
    args += ["detections:=/robot/tracker/detections", "odom:=/robot/odom", "cmd_vel:=/robot/cmd_vel"]
    env = dict(workspace, ROS_DOMAIN_ID=str(domain_id))
    with (tmp_path / "launch.log").open("w") as log:
        launch = subprocess.Popen(
            ["ros2", "launch", "attacker_planner", "robot.launch.py", *args],
            env=env,
            stdout=log,
            stderr=log,
            start_new_session=True,
        )
    try:
        wait_for_graph(workspace, domain_id, ("/swarm_model", "/planner"), {"/robot/tracker/detections": 2})
        robot = subprocess.run(
            [sys.executable, str(REPO / "tests" / "ros2_robot.py"), "medium", "30", "0", "120"],
            env=env,
            capture_output=True,
            text=True,
            timeout=200,
        )
    finally:
        stop_launch(launch)
    assert robot.returncode == 0, robot.stderr[-3000:] + (tmp_path / "launch.log").read_text()[-3000:]
    result = json.loads(robot.stdout.strip().splitlines()[-1])
    assert result["outcome"] == "reached" and result["cmd_vel"] > 100, result
