"""Shared fixtures: a unique ROS_DOMAIN_ID per test (0-101), loopback-only discovery, condition waits, and a real
ROS 2 Jazzy's environment where one is installed (``ros_env``: sourced, at ``$SWARM_ROS2_SETUP`` or
``/opt/ros/jazzy/env.sh``, where ``.ci/run`` installs ``../shared/ros2-jazzy``; a skip that says why otherwise)."""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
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


@pytest.fixture(scope="session")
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


@pytest.fixture(scope="session")
def workspace(ros_env, tmp_path_factory) -> dict[str, str]:
    """Every package of src/ built by colcon (swarm_msgs through rosidl), and the environment with the
    workspace sourced, as ``source install/setup.bash`` gives it (built once per test run)."""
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


SECURE_BINDING = REPO / ".secure-binding"
"""Where ``.ci/run`` installs the secure mode's binding beside the plain one (``launch_scripts/install-secure``)."""


@pytest.fixture(scope="session")
def secure_pythonpath() -> str:
    """A PYTHONPATH under which this interpreter runs our nodes secure: empty where its own cyclonedds binding
    has the DDS Security plugins, else :data:`SECURE_BINDING`; a skip that says why where neither has them."""
    check = [sys.executable, "-c", "from swarm_msgs_py.runtime.security import plugins; plugins()"]
    for path in ("", str(SECURE_BINDING)):
        env = {**os.environ, "PYTHONPATH": path}
        usable = not path or SECURE_BINDING.is_dir()
        if usable and subprocess.run(check, env=env, capture_output=True, timeout=60).returncode == 0:
            return path
    pytest.skip(
        "no cyclonedds binding with DDS Security here: `bash launch_scripts/install-secure .venv .secure-binding` "
        "installs one (.ci/run does)"
    )


def pytest_configure(config: pytest.Config) -> None:
    """One BLAS thread in the test process, as in the nodes (swarm_msgs_py.runtime.spin): on small matrices
    a second one only spins, taking a core from the node processes a test runs beside it."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)


# Domains 0-101 as ARCHITECTURE.md asks; offset by the pid so that two test runs on one host rarely meet.
_DOMAINS = itertools.cycle([(os.getpid() + k) % 100 + 1 for k in range(100)])


@pytest.fixture
def domain_id() -> int:
    return next(_DOMAINS)


@pytest.fixture
def another_domain_id(domain_id: int) -> int:
    """A second domain for the same test, never ``domain_id`` (a recording made on one, replayed on the other)."""
    return next(_DOMAINS)


@pytest.fixture(scope="module")
def module_domain_id() -> int:
    """A domain for a module-scoped fixture's episode."""
    return next(_DOMAINS)


@pytest.fixture
def node_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.pop("CYCLONEDDS_URI", None)
    return env


@pytest.fixture
def context(domain_id: int):
    from swarm_msgs_py.runtime import Context
    from swarm_msgs_py.runtime.discovery import DiscoveryConfig

    ctx = Context(args=[], discovery=DiscoveryConfig(domain_id, "LOCALHOST", ()))
    yield ctx
    ctx.shutdown()


def spin_until(ctx, condition: Callable[[], bool], timeout: float = 20.0) -> bool:
    """Spin ``ctx`` until ``condition()`` holds; False when ``timeout`` seconds pass first."""
    from swarm_msgs_py.runtime import spin_once

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        if ctx.nodes:
            spin_once(ctx.nodes[0], timeout_sec=0.01)
        else:
            time.sleep(0.01)
    return condition()


def start(cmd: list[str], env: dict[str, str], **kwargs) -> subprocess.Popen:
    """Start a node executable from the installed console scripts (same interpreter as the tests)."""
    exe = Path(sys.executable).parent / cmd[0]
    return subprocess.Popen(
        [str(exe), *cmd[1:]], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs
    )


def swarm_processes(domain_id: int, mark: bytes | None = None) -> list[int]:
    """Node processes (of this project) running on a ROS domain; with ``mark``, those whose command line
    holds it (e.g. the planner's module name)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            environ = (entry / "environ").read_bytes().split(b"\0")
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        ours = any(m in cmdline for m in (b"swarm_", b"swarm-infiltration", b"attacker_planner"))
        ours = ours and (mark is None or mark in cmdline)
        if f"ROS_DOMAIN_ID={domain_id}".encode() in environ and ours and b"pytest" not in cmdline:
            found.append(int(entry.name))
    return found


def protobuf_class(descriptor_set: bytes, name: str) -> type:
    """The protobuf message class ``name`` of a serialized FileDescriptorSet (a Foxglove channel's schema)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(descriptor_set).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
