"""The workspace builds with colcon, and an installed executable runs exactly where ``ros2 run`` finds it.

Without ROS 2: the four ament_python packages (the interface package ``swarm_msgs`` needs ament_cmake and
rosidl; ``tests/test_ros2.py`` builds all five against a real ROS 2)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from swarm_msgs_py.definitions import custom_type_names

from conftest import REPO

pytestmark = pytest.mark.slow
PACKAGES = ["attacker_planner", "swarm_models", "swarm_msgs_py", "swarm_sim"]


@pytest.fixture(scope="module")
def install_base(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("colcon")
    colcon = Path(sys.executable).parent / "colcon"
    proc = subprocess.run(
        [
            str(colcon),
            "--log-base",
            str(base / "log"),
            "build",
            "--base-paths",
            str(REPO / "src"),
            "--packages-skip",
            "swarm_msgs",
            "--build-base",
            str(base / "build"),
            "--install-base",
            str(base / "install"),
        ],
        cwd=base,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "4 packages finished" in proc.stdout
    return base / "install"


def test_every_package_is_in_the_ament_index(install_base):
    for pkg in PACKAGES:
        assert (install_base / pkg / "share/ament_index/resource_index/packages" / pkg).is_file()
        assert (install_base / pkg / "share" / pkg / "package.xml").is_file()
    assert (install_base / "swarm_msgs_py/share/swarm_msgs_py/msg/WorldState.msg").is_file()


def test_installed_executable_runs_as_ros2_run_finds_it(install_base, tmp_path):
    # ros2 run <pkg> <exe>: search AMENT_PREFIX_PATH for the package's ament index marker, then run
    # <prefix>/lib/<pkg>/<exe>. Done here in bash after sourcing the workspace, from an unrelated folder.
    script = (
        f"source {install_base}/setup.bash && "
        "for p in ${AMENT_PREFIX_PATH//:/ }; do "
        '[ -f "$p/share/ament_index/resource_index/packages/swarm_msgs_py" ] && '
        'exec "$p/lib/swarm_msgs_py/echo" --help; done; echo "swarm_msgs_py not in AMENT_PREFIX_PATH"; exit 9'
    )
    env = {k: v for k, v in os.environ.items() if k not in ("AMENT_PREFIX_PATH", "PYTHONPATH")}
    proc = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "usage: echo" in proc.stdout and "parameters (--ros-args -p NAME:=VALUE" in proc.stdout
    where = subprocess.run(
        [
            "bash",
            "-c",
            f"source {install_base}/setup.bash && {sys.executable} -c "
            "'import swarm_msgs_py.definitions as d; print(d.__file__); print(len(d.custom_type_names()))'",
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert where.returncode == 0, where.stderr
    module, count = where.stdout.split()
    assert module.startswith(str(install_base)) and count == str(len(custom_type_names()))
