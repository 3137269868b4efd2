"""Layout rules of ARCHITECTURE.md sections 2-3: ament_python packages; only the runtime imports cyclonedds;
imports point only downward through the layers and form no cycle."""

from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET

import pytest

from conftest import REPO

PACKAGES = ["swarm_msgs_py", "swarm_sim", "swarm_models", "attacker_planner"]
ROOTS = {
    **{pkg: REPO / "src" / pkg / pkg for pkg in PACKAGES},
    "swarm_infiltration": REPO / "launch_scripts/swarm_infiltration",
}
LAYERS = [
    *PACKAGES,
    "swarm_infiltration.security",
    "swarm_infiltration.launch",
    "swarm_infiltration.view",
    "swarm_infiltration.recording",
    "swarm_infiltration.experiments",
    "swarm_infiltration.rl",
    "swarm_infiltration.faults",
    "swarm_infiltration",
]
"""Bottom to top: a module may import its own layer's modules and those of the layers before it, never after."""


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


def _modules() -> dict[str, object]:
    found = {}
    for pkg, root in ROOTS.items():
        for path in root.rglob("*.py"):
            parts = [pkg, *path.relative_to(root).with_suffix("").parts]
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def _graph() -> dict[str, set[str]]:
    """Module -> the modules of ours it imports (anywhere in it: lazy imports count too)."""
    modules = _modules()

    def ours(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for module, path in modules.items():
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                # "from package import module" needs that module; "from module import name" that module
                submodules = {f"{node.module}.{alias.name}" for alias in node.names} & modules.keys()
                names |= submodules or {node.module}
            elif isinstance(node, ast.Import):
                names |= {alias.name for alias in node.names}
            else:
                assert not (isinstance(node, ast.ImportFrom) and node.level), f"{module}: relative import"
        graph[module] = {target for name in names if (target := ours(name)) and target != module}
    return graph


def _layer(module: str) -> int:
    """The index of the most specific layer that holds ``module``."""
    held = [layer for layer in LAYERS if module == layer or module.startswith(layer + ".")]
    return LAYERS.index(max(held, key=len))


def test_imports_point_only_downward_through_the_layers():
    graph = _graph()
    assert {_layer(m) for m in graph} == set(range(len(LAYERS)))  # every layer has modules
    upward = sorted(f"{m} -> {t}" for m, targets in graph.items() for t in targets if _layer(t) > _layer(m))
    assert upward == []


def test_imports_form_no_cycle():
    graph = _graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for target in sorted(graph[module]):
            if state.get(target) == 1:
                cycles.append(" -> ".join([*path[path.index(target) :], target]))
            elif target not in state:
                visit(target, [*path, target])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert cycles == []


def test_the_layout_rules_see_a_cycle_and_an_upward_import(monkeypatch):
    graph = {m: set() for m in LAYERS} | {
        "swarm_sim.a": {"swarm_sim.b"},
        "swarm_sim.b": {"swarm_sim.a"},
        "swarm_msgs_py.c": {"swarm_sim.a"},
    }
    monkeypatch.setattr(sys.modules[__name__], "_graph", lambda: graph)
    with pytest.raises(AssertionError, match=re.escape("swarm_sim.a -> swarm_sim.b -> swarm_sim.a")):
        test_imports_form_no_cycle()
    with pytest.raises(AssertionError, match=re.escape("swarm_msgs_py.c -> swarm_sim.a")):
        test_imports_point_only_downward_through_the_layers()
