"""``input:=detections`` on the model and planner nodes (ARCHITECTURE.md section 11): the robot-style topics in,
sensed snapshots out, through :class:`swarm_models.perception.Perception`.

The node subscribes to /attacker/detections (``geometry_msgs/PoseArray``; with ``tracked:=true``
/attacker/tracked_defenders, ``swarm_msgs/TrackedDefenders``), /attacker/odom (``nav_msgs/Odometry``) and
/attacker/goal (``geometry_msgs/PoseStamped``, latched as nav2 publishes goals) and never /swarm/state. Arrival
times are the writer's source timestamps, as for the states; every snapshot goes to the node's callback.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from swarm_models.perception import Perception, PerceptionParams
from swarm_msgs_py.robot import Odometry, PoseArray, PoseStamped, TrackedDefenders
from swarm_msgs_py.runtime import QOS_LATCHED, QOS_SENSOR_DATA, Node, ParameterDescriptor, ParameterSpec
from swarm_msgs_py.runtime.parameters import specs_of
from swarm_msgs_py.runtime.qos import QoSProfile, Reliability

INPUTS = ("state", "detections")
FRAME_QUEUE = QoSProfile(depth=64, reliability=Reliability.BEST_EFFORT)
"""Deep enough for every frame that arrives while a cycle runs (the tracker takes each, in order); best effort,
so that a sensor's best-effort publisher (the usual sensor-data QoS) matches as well as a reliable one."""


def input_parameters() -> tuple[ParameterSpec, ...]:
    """The parameters of a node's input: which input, and how the robot-style topics map onto the game."""
    return (
        ParameterSpec(
            "input",
            "state",
            ParameterDescriptor(
                "state: the simulator's /swarm/state; detections: what a robot senses (/attacker/detections, "
                "/attacker/odom, /attacker/goal)",
                choices=INPUTS,
            ),
        ),
        ParameterSpec(
            "tracked",
            False,
            ParameterDescriptor("input detections: read /attacker/tracked_defenders (identities kept) instead"),
        ),
        *specs_of(PerceptionParams),
    )


def subscribe_sensed(
    node: Node,
    values: dict[str, Any],
    on_snapshot: Callable[[Any], None],
    on_moved: Callable[[Any], None] | None = None,
) -> Perception:
    """Subscribe ``node`` to the robot-style topics; each admitted frame's snapshot goes to ``on_snapshot``, and
    with ``on_moved`` each admitted odometry's (the last frame's tracks moved on to it,
    :meth:`~swarm_models.perception.Perception.moved_on`). Returns the perception (its counts go to the node's
    /diagnostics)."""
    perception = Perception(PerceptionParams(**{name: values[name] for name in PerceptionParams.__dataclass_fields__}))
    tracked = bool(values["tracked"])

    def frame(msg: Any, sent_ns: int) -> None:
        snapshot = perception.on_detections(msg, sent_ns / 1e9, tracked)
        if snapshot is not None:
            on_snapshot(snapshot)

    topic, kind = ("/attacker/tracked_defenders", TrackedDefenders) if tracked else ("/attacker/detections", PoseArray)
    node.create_subscription(kind, topic, frame, FRAME_QUEUE, sent_at=True)

    def odometry(msg: Any, sent_ns: int) -> None:
        perception.on_odometry(msg, sent_ns / 1e9)
        snapshot = perception.moved_on() if on_moved is not None else None
        if snapshot is not None:
            on_moved(snapshot)

    node.create_subscription(Odometry, "/attacker/odom", odometry, QOS_SENSOR_DATA, sent_at=True)
    node.create_subscription(
        PoseStamped, "/attacker/goal", lambda m, t: perception.on_goal(m, t / 1e9), QOS_LATCHED, sent_at=True
    )
    return perception
