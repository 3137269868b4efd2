"""Layout rules of ARCHITECTURE.md sections 2-3: ament_python packages; only the runtime imports cyclonedds."""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET

import pytest

from conftest import REPO

PACKAGES = ["swarm_msgs_py", "swarm_sim", "swarm_models", "attacker_planner"]


@pytest.mark.parametrize("pkg", PACKAGES)
def test_each_package_is_ament_python(pkg):
    root = REPO / "src" / pkg
    manifest = ET.parse(root / "package.xml").getroot()
    assert manifest.attrib["format"] == "3" and manifest.findtext("name") == pkg
    assert manifest.find("export/build_type").text == "ament_python"
    assert (root / "resource" / pkg).is_file() and (root / "setup.py").is_file()
    assert f"install_scripts=$base/lib/{pkg}" in (root / "setup.cfg").read_text()
    assert (REPO / "colcon.meta").is_file()


def test_the_interface_package_generates_every_msg_file():
    root = REPO / "src/swarm_msgs"
    manifest = ET.parse(root / "package.xml").getroot()
    assert manifest.findtext("name") == "swarm_msgs" and manifest.find("export/build_type").text == "ament_cmake"
    assert manifest.findtext("member_of_group") == "rosidl_interface_packages"
    cmake = (root / "CMakeLists.txt").read_text()
    files = sorted(path.name for path in (root / "msg").glob("*.msg"))
    assert files and all(f'"msg/{name}"' in cmake for name in files)
    # swarm_msgs_py ships the same files (a link, not a copy)
    assert (REPO / "src/swarm_msgs_py/msg").resolve() == (root / "msg").resolve()


def _imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


def test_only_the_node_runtime_imports_cyclonedds():
    runtime = REPO / "src/swarm_msgs_py/swarm_msgs_py/runtime"
    offenders = [
        str(path.relative_to(REPO))
        for folder in ("src", "launch_scripts", "benchmarks")
        for path in (REPO / folder).rglob("*.py")
        if runtime not in path.parents and any(m.split(".")[0] == "cyclonedds" for m in _imports(path))
    ]
    assert offenders == []
