"""The graph as a ROS 2 Jazzy user sees it (issue 20), checked with a real ROS 2: its ``ros2`` CLI, rclpy and
colcon with the rosidl generators, against our processes on a private domain, loopback only.

ROS 2 is found when ``ROS_DISTRO`` is ``jazzy`` with ``ros2`` on PATH (a sourced installation), or at
``$SWARM_ROS2_SETUP`` or ``/opt/ros/jazzy/env.sh`` (where ``.ci/run`` installs ``../shared/ros2-jazzy``);
without one every test here is skipped with that reason. The project never needs ROS 2 at run time.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from swarm_msgs_py.definitions import custom_type_names, type_hash
from swarm_msgs_py.topics import TOPICS

from conftest import REPO, start

pytestmark = pytest.mark.slow
SETUP_CANDIDATES = (os.environ.get("SWARM_ROS2_SETUP"), "/opt/ros/jazzy/env.sh")


def sourced(script: Path | str, env: dict[str, str]) -> dict[str, str]:
    """The environment after ``source script`` in bash."""
    proc = subprocess.run(
        ["bash", "-c", 'source "$1" >/dev/null 2>&1 && env -0', "_", str(script)],
        env=env,
        capture_output=True,
        timeout=60,
        check=True,
    )
    return dict(item.split("=", 1) for item in proc.stdout.decode().split("\0") if "=" in item)


@pytest.fixture(scope="module")
def ros_env() -> dict[str, str]:
    """The environment of a ROS 2 Jazzy installation, or a skip that says why there is none."""
    if os.environ.get("ROS_DISTRO") and shutil.which("ros2"):
        env = dict(os.environ)
    else:
        setup = next((c for c in SETUP_CANDIDATES if c and Path(c).is_file()), None)
        if setup is None:
            pytest.skip(
                "no ROS 2: ROS_DISTRO is not set and neither $SWARM_ROS2_SETUP nor /opt/ros/jazzy/env.sh exists "
                "(.ci/run installs ../shared/ros2-jazzy there)"
            )
        env = sourced(setup, dict(os.environ))
    if env.get("ROS_DISTRO") != "jazzy":
        pytest.skip(f"ROS 2 {env.get('ROS_DISTRO')!r} found; these checks need Jazzy (type hashes, rosbag2 0.26)")
    return env


@pytest.fixture(scope="module")
def workspace(ros_env, tmp_path_factory) -> dict[str, str]:
    """Every package of src/ built by colcon (swarm_msgs through rosidl), and the environment with the
    workspace sourced, as ``source install/setup.bash`` gives it."""
    base = tmp_path_factory.mktemp("ros_ws")
    colcon = Path(sys.executable).parent / "colcon"
    cmd = [str(colcon), "--log-base", str(base / "log"), "build", "--base-paths", str(REPO / "src")]
    cmd += ["--build-base", str(base / "build"), "--install-base", str(base / "install")]
    proc = subprocess.run(cmd, cwd=base, env=ros_env, capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    assert "5 packages finished" in proc.stdout, proc.stdout
    env = sourced(base / "install/setup.bash", ros_env)
    env["INSTALL_BASE"] = str(base / "install")
    return env


def ros2(env: dict[str, str], domain_id: int | None, *args: str, timeout: float = 60) -> str:
    """Run a ``ros2`` command (no daemon) on ``domain_id``; its stdout, or an assertion with its output."""
    env = dict(env)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    proc = subprocess.run(["ros2", *args], env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"ros2 {' '.join(args)}: {proc.stdout[-2000:]}{proc.stderr[-2000:]}"
    return proc.stdout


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
    try:
        state = ros2(workspace, domain_id, "topic", "echo", "--once", "--no-daemon", "/swarm/state", timeout=90)
        status = ros2(workspace, domain_id, "topic", "echo", "--once", "--no-daemon", "/episode/status", timeout=90)
    finally:
        stop(sim)
    assert "tick:" in state and "defender_x:" in state and "capture_radius: 6.0" in state, state
    assert "phase:" in status and "outcome:" in status, status


SUBSCRIBER = textwrap.dedent(
    """
    import importlib, json, sys, time
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    topics = json.loads(sys.argv[1])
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
        node.create_subscription(cls, name, counter(name), qos_profile_sensor_data)
    deadline = time.monotonic() + float(sys.argv[2])
    while time.monotonic() < deadline and not all(seen.values()):
        rclpy.spin_once(node, timeout_sec=0.1)
    print(json.dumps(seen))
    """
)


def test_an_rclpy_node_subscribes_to_every_topic_of_the_graph(workspace, node_env, domain_id):
    """A simulator, both models (HAS and DSS, as two nodes) and a planner; an rclpy node subscribes to every
    topic of ARCHITECTURE.md section 4 with our types and receives each of them."""
    common = ["-p", "observe_ticks:=120"]
    nodes = [
        start(["swarm-sim", "--ros-args", "-p", "defenders:=12", "-p", "time_limit_s:=600.0", *common], node_env),
        start(["swarm-model", "--ros-args", "-p", "model:=has", *common], node_env),
        start(["swarm-model", "--ros-args", "-r", "__node:=dss_model", "-p", "model:=dss1", *common], node_env),
        start(["swarm-planner", "--ros-args", "-p", "planner:=has", "-p", "search:=cem"], node_env),
    ]
    env = dict(workspace, ROS_DOMAIN_ID=str(domain_id))
    topics = json.dumps({t.name: t.type for t in TOPICS})
    try:
        proc = subprocess.run(
            [sys.executable, "-c", SUBSCRIBER, topics, "120"], env=env, capture_output=True, text=True, timeout=180
        )
    finally:
        stop(*nodes)
    assert proc.returncode == 0, proc.stderr[-3000:]
    seen = json.loads(proc.stdout.strip().splitlines()[-1])
    assert all(seen.values()), seen
