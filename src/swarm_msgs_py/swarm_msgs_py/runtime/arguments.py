"""ROS 2 command-line arguments: ``--ros-args -p name:=value -r from:=to --params-file file.yaml --enclave /name``.

Parsing follows rcl: everything between ``--ros-args`` and ``--`` (or the end) is a ROS argument, values of
``-p`` are YAML, parameter files use the ROS 2 layout (node name, or a ``/**`` wildcard, as top key, then
``ros__parameters``), and later arguments override earlier ones. Any mistake is a :class:`UsageError`,
which :func:`swarm_msgs_py.runtime.run_node` turns into one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
_TOPIC = re.compile(r"^(~/?|/)?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
_NODE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_NAMESPACE = re.compile(r"^/([A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*)?$")


class UsageError(Exception):
    """Bad user input (argument, parameter, file, environment): reported in one line, exit status 2."""


@dataclass(frozen=True)
class ParameterOverride:
    """One parameter value from the command line or a parameter file, and where it came from."""

    name: str
    value: Any
    source: str
    node_key: str = "/**"


@dataclass
class RosArguments:
    """The parsed ROS arguments of a process and the arguments left for the program itself."""

    overrides: list[ParameterOverride] = field(default_factory=list)
    remaps: dict[str, str] = field(default_factory=dict)
    node_name: str | None = None
    namespace: str | None = None
    log_level: str = "info"
    enclave: str | None = None
    user_args: list[str] = field(default_factory=list)

    def overrides_for(self, node_name: str, namespace: str) -> dict[str, ParameterOverride]:
        """The overrides that apply to one node, later ones winning."""
        fqn = f"{namespace.rstrip('/')}/{node_name}"
        keys = {"/**", node_name, fqn, f"/**/{node_name}", fqn.lstrip("/")}
        return {o.name: o for o in self.overrides if o.node_key in keys}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse would print usage and exit; we want one line
        raise UsageError(f"--ros-args: {message}")


class _Ordered(argparse.Action):
    """Keep -p, -r and --params-file in one list, in the order given (later ones override)."""

    def __call__(self, parser, namespace, values, option_string=None):
        namespace.items.append((self.dest, values))


def _ros_parser() -> _Parser:
    parser = _Parser(prog="--ros-args", add_help=False, exit_on_error=False)
    parser.set_defaults(items=[])
    parser.add_argument("-p", "--param", dest="param", action=_Ordered, metavar="NAME:=VALUE")
    parser.add_argument("-r", "--remap", dest="remap", action=_Ordered, metavar="FROM:=TO")
    parser.add_argument("--params-file", dest="params_file", action=_Ordered, metavar="FILE")
    parser.add_argument("-e", "--enclave", dest="enclave", default=None, metavar="/NAME")
    parser.add_argument(
        "--log-level",
        dest="log_level",
        default="info",
        type=str.lower,
        choices=["debug", "info", "warn", "error", "fatal"],
    )
    return parser


def _split_assignment(text: str, option: str) -> tuple[str, str]:
    name, sep, value = text.partition(":=")
    if not sep or not name:
        raise UsageError(f"{option} {text!r} is invalid: expected NAME:=VALUE")
    return name, value


def parse_parameter_value(text: str) -> Any:
    """A ``-p`` value is YAML, as in rcl: ``3`` is an integer, ``3.0`` a float, ``[1, 2]`` a list."""
    try:
        return yaml.safe_load(text) if text.strip() else ""
    except yaml.YAMLError:
        return text


def _flatten(prefix: str, values: dict, source: str, node_key: str) -> list[ParameterOverride]:
    out = []
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.extend(_flatten(f"{name}.", value, source, node_key))
        else:
            out.append(ParameterOverride(name, value, source, node_key))
    return out


def load_params_file(path: str) -> list[ParameterOverride]:
    """Read a ROS 2 parameter file: ``{node: {ros__parameters: {name: value}}}``, nested names joined by '.'."""
    file = Path(path)
    if not file.is_file():
        raise UsageError(f"--params-file {path!r}: no such file")
    try:
        data = yaml.safe_load(file.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        where = getattr(exc, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        raise UsageError(f"--params-file {path!r}: not valid YAML{line}") from None
    if not isinstance(data, dict) or not data:
        raise UsageError(f"--params-file {path!r}: expected a mapping of node names to {{ros__parameters: {{...}}}}")
    out = []
    for node_key, body in data.items():
        if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
            raise UsageError(f"--params-file {path!r}: entry {node_key!r} must contain a 'ros__parameters' mapping")
        out.extend(_flatten("", body["ros__parameters"], f"params file {path}", str(node_key)))
    return out


def parse_ros_arguments(argv: list[str]) -> RosArguments:
    """Split ``argv`` (without the program name) into ROS arguments and the program's own arguments."""
    user: list[str] = []
    ros: list[str] = []
    in_ros = False
    for arg in argv:
        if arg == "--ros-args":
            in_ros = True
        elif arg == "--" and in_ros:
            in_ros = False
        else:
            (ros if in_ros else user).append(arg)
    try:
        ns = _ros_parser().parse_args(ros)
    except argparse.ArgumentError as exc:
        raise UsageError(f"--ros-args: {exc}") from None
    if ns.enclave is not None and not _NAMESPACE.match(ns.enclave):
        raise UsageError(f"--enclave {ns.enclave!r} is invalid: expected an absolute name like /simulator")
    result = RosArguments(log_level=ns.log_level, enclave=ns.enclave, user_args=user)
    for kind, value in ns.items:
        if kind == "params_file":
            result.overrides.extend(load_params_file(value))
        elif kind == "param":
            name, text = _split_assignment(value, "-p")
            if not _NAME.match(name):
                raise UsageError(f"-p {value!r}: parameter name {name!r} is invalid")
            result.overrides.append(ParameterOverride(name, parse_parameter_value(text), "command line"))
        else:
            _apply_remap(result, value)
    return result


def _apply_remap(result: RosArguments, text: str) -> None:
    source, target = _split_assignment(text, "-r")
    if source == "__node" or source == "__name":
        if not _NODE.match(target):
            raise UsageError(f"-r {text!r}: node name {target!r} is invalid: expected [A-Za-z_][A-Za-z0-9_]*")
        result.node_name = target
    elif source == "__ns":
        if not _NAMESPACE.match(target):
            raise UsageError(f"-r {text!r}: namespace {target!r} is invalid: expected an absolute name like /robot1")
        result.namespace = target
    elif _TOPIC.match(source) and _TOPIC.match(target):
        result.remaps[source] = target
    else:
        raise UsageError(f"-r {text!r} is invalid: expected __node:=NAME, __ns:=/NS or TOPIC:=TOPIC")


def resolve_topic(name: str, node_name: str, namespace: str, remaps: dict[str, str]) -> str:
    """Expand a topic name to its fully qualified form (``~`` is the node's, relative is the namespace's)."""

    def expand(topic: str) -> str:
        if topic.startswith("~"):
            return f"{namespace.rstrip('/')}/{node_name}{topic[1:]}".replace("//", "/")
        if topic.startswith("/"):
            return topic
        return f"{namespace.rstrip('/')}/{topic}"

    if not _TOPIC.match(name):
        raise ValueError(f"topic name {name!r} is invalid")
    full = expand(name)
    for source, target in remaps.items():
        if expand(source) == full:
            return expand(target)
    return full
