"""``ros2 run swarm_msgs_py echo``: print the messages of one topic, like ``ros2 topic echo``.

Useful without a ROS install: ``swarm-echo --ros-args -p topic:=/episode/status
-p type:=swarm_msgs/msg/EpisodeStatus -p count:=1``.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any

import yaml

from swarm_msgs_py.definitions import normalize_type_name
from swarm_msgs_py.runtime import (
    QOS_DEFAULT,
    QOS_LATCHED,
    QOS_SENSOR_DATA,
    Node,
    ParameterDescriptor,
    ParameterSpec,
    UsageError,
    message_type,
    run_node,
)

QOS_CHOICES = {"default": QOS_DEFAULT, "sensor_data": QOS_SENSOR_DATA, "latched": QOS_LATCHED}

PARAMETERS = (
    ParameterSpec("topic", "/episode/status", ParameterDescriptor("topic to print")),
    ParameterSpec("type", "swarm_msgs/msg/EpisodeStatus", ParameterDescriptor("message type, pkg/msg/Name")),
    ParameterSpec("count", 0, ParameterDescriptor("stop after this many messages (0: never)", from_value=0)),
    ParameterSpec("qos", "latched", ParameterDescriptor("QoS profile", choices=tuple(QOS_CHOICES))),
)


def to_plain(msg: Any) -> Any:
    """A message as plain dicts and lists (for printing as YAML or JSON)."""
    if dataclasses.is_dataclass(msg):
        return {f.name: to_plain(getattr(msg, f.name)) for f in dataclasses.fields(msg)}
    if isinstance(msg, list):
        return [to_plain(v) for v in msg]
    if isinstance(msg, bytes):
        return list(msg)
    return msg


class Echo(Node):
    """Subscribe to ``topic`` and print each message as YAML, separated by ``---``."""

    def __init__(self) -> None:
        super().__init__("echo")
        params = self.declare_parameters(PARAMETERS)
        try:
            cls = message_type(normalize_type_name(params["type"]))
        except KeyError:
            raise UsageError(
                f"parameter 'type' = {params['type']!r} is invalid: expected a known message type "
                "such as swarm_msgs/msg/WorldState or std_msgs/msg/String"
            ) from None
        self.count = params["count"]
        self.printed = 0
        self.create_subscription(cls, params["topic"], self.on_message, QOS_CHOICES[params["qos"]])

    def on_message(self, msg: Any) -> None:
        sys.stdout.write(yaml.safe_dump(to_plain(msg), sort_keys=False) + "---\n")
        sys.stdout.flush()
        self.printed += 1
        if self.count and self.printed >= self.count:
            self.context.request_stop()


def main(args: list[str] | None = None) -> int:
    return run_node(Echo, prog="echo", description=__doc__.splitlines()[0], parameters=PARAMETERS, args=args)


if __name__ == "__main__":
    sys.exit(main())
