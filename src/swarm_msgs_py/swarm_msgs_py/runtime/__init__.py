"""The DDS node runtime: an rclpy-shaped API over Eclipse Cyclone DDS (ARCHITECTURE.md section 3).

This package is the only place in the project that imports ``cyclonedds``. Node code uses it the way it
would use rclpy::

    from swarm_msgs_py.runtime import Node, QOS_DEFAULT, message_type, run_node

    WorldState = message_type("swarm_msgs/msg/WorldState")

    class Listener(Node):
        def __init__(self):
            super().__init__("listener")
            self.create_subscription(WorldState, "/swarm/state", self.on_state, QOS_DEFAULT)
"""

from swarm_msgs_py.runtime.arguments import RosArguments, UsageError, parse_ros_arguments
from swarm_msgs_py.runtime.node import (
    Clock,
    Context,
    Node,
    Publisher,
    Subscription,
    Time,
    Timer,
    init,
    shutdown,
)
from swarm_msgs_py.runtime.parameters import ParameterDescriptor, ParameterSpec
from swarm_msgs_py.runtime.qos import (
    QOS_BEST_EFFORT_LATEST,
    QOS_DEFAULT,
    QOS_LATCHED,
    QOS_RELIABLE_LATEST,
    QOS_SENSOR_DATA,
    QoSProfile,
)
from swarm_msgs_py.runtime.spin import run_node, spin, spin_once
from swarm_msgs_py.runtime.types import deserialize, message_type, serialize

__all__ = [
    "QOS_BEST_EFFORT_LATEST",
    "QOS_DEFAULT",
    "QOS_LATCHED",
    "QOS_RELIABLE_LATEST",
    "QOS_SENSOR_DATA",
    "Clock",
    "Context",
    "Node",
    "ParameterDescriptor",
    "ParameterSpec",
    "Publisher",
    "QoSProfile",
    "RosArguments",
    "Subscription",
    "Time",
    "Timer",
    "UsageError",
    "deserialize",
    "init",
    "message_type",
    "parse_ros_arguments",
    "run_node",
    "serialize",
    "shutdown",
    "spin",
    "spin_once",
]
