"""The robot-facing messages of sensing mode (ARCHITECTURE.md section 11) as arrays, in the robot's units.

A robot's tracker, or the simulator's sensing model, reports the defenders it sees as a ``geometry_msgs/PoseArray``
(and, with identities, a ``swarm_msgs/TrackedDefenders``), the attacker's own state as a ``nav_msgs/Odometry`` and
the target as a ``geometry_msgs/PoseStamped``; all in metres (and metres per second) in one world frame, stamped in
ROS time. The readers here check what a message itself must satisfy (equal lengths, finite values, bounded sizes,
a stamp ``builtin_interfaces/Time`` can hold, the expected frame) and raise :class:`MalformedMessageError` with
the cause otherwise; whether it fits the episode (stamps moving forward) is :mod:`swarm_sim.admission`'s job.
Only x and y are read: the game is planar.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from swarm_msgs_py.convert import MalformedMessageError, at_most, check_stamp, finite, stamp_ns
from swarm_msgs_py.runtime import message_type

PoseArray = message_type("geometry_msgs/msg/PoseArray")
PoseStamped = message_type("geometry_msgs/msg/PoseStamped")
Odometry = message_type("nav_msgs/msg/Odometry")
Twist = message_type("geometry_msgs/msg/Twist")
TrackedDefenders = message_type("swarm_msgs/msg/TrackedDefenders")


class Sighting(NamedTuple):
    """Defenders seen at ``stamp_ns``: ``positions`` (k, 2) in metres, ``ids`` (k,) when identities are kept, and
    ``velocities`` (k, 2) in metres per second when the sensor measures them."""

    stamp_ns: int
    positions: np.ndarray
    ids: np.ndarray | None
    velocities: np.ndarray | None = None


class Odom(NamedTuple):
    """The attacker at ``stamp_ns``: position (2,) in metres and velocity (2,) in metres per second."""

    stamp_ns: int
    position: np.ndarray
    velocity: np.ndarray


class Goal(NamedTuple):
    """The target at ``stamp_ns``, in metres."""

    stamp_ns: int
    position: np.ndarray


def _frame(msg_header: Any, frame_id: str) -> int:
    if msg_header.frame_id != frame_id:
        raise MalformedMessageError(f"frame {msg_header.frame_id!r} is not the world frame {frame_id!r}", "frame")
    return check_stamp(stamp_ns(msg_header))


def read_detections(msg: Any, frame_id: str, max_poses: int) -> Sighting:
    """The positions of a PoseArray of detections (no identities; an empty one is normal input)."""
    stamp = _frame(msg.header, frame_id)
    at_most("the detections", len(msg.poses), max_poses)
    positions = np.array([(p.position.x, p.position.y) for p in msg.poses], dtype=np.float64).reshape(-1, 2)
    return Sighting(stamp, finite("detection positions", positions), None)


def read_tracked(msg: Any, frame_id: str, max_poses: int) -> Sighting:
    """The ids, positions and (when given) velocities of a TrackedDefenders (its optional variances are not
    needed: the attacker's own tracker estimates them)."""
    stamp = _frame(msg.header, frame_id)
    n = len(msg.ids)
    at_most("the tracked defenders", n, max_poses)
    lengths = (len(msg.x), len(msg.y))
    optional = (len(msg.vx), len(msg.vy), len(msg.position_variance))
    if lengths != (n, n) or any(length not in (0, n) for length in optional) or len(msg.vx) != len(msg.vy):
        raise MalformedMessageError(
            f"tracked defender arrays have lengths {n}, {lengths}, {optional}; expected x and y as long as ids, "
            "vx, vy and position_variance as long or empty",
            "lengths",
        )
    ids = np.asarray(msg.ids, dtype=np.int64)
    if len(np.unique(ids)) != n:
        raise MalformedMessageError("tracked defender ids repeat", "invalid")
    positions = np.column_stack([np.asarray(msg.x, dtype=np.float64), np.asarray(msg.y, dtype=np.float64)])
    velocities = None
    if len(msg.vx):
        velocities = np.column_stack([np.asarray(msg.vx, dtype=np.float64), np.asarray(msg.vy, dtype=np.float64)])
        velocities = finite("tracked defender velocities", velocities.reshape(-1, 2))
    return Sighting(stamp, finite("tracked defender positions", positions.reshape(-1, 2)), ids, velocities)


def yaw(q: Any) -> float:
    """The rotation about +z of a quaternion (x, y, z, w)."""
    return float(np.arctan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z)))


def read_odometry(msg: Any, frame_id: str) -> Odom:
    """The attacker's position and its velocity in the world frame from an Odometry whose pose is in the world
    frame. The twist is in ``child_frame_id`` (REP 105): the body frame, rotated here by the pose's yaw, unless
    ``child_frame_id`` is the world frame itself (or empty)."""
    stamp = _frame(msg.header, frame_id)
    p, v, q = msg.pose.pose.position, msg.twist.twist.linear, msg.pose.pose.orientation
    values = finite("odometry", np.array([p.x, p.y, v.x, v.y, q.x, q.y, q.z, q.w], dtype=np.float64))
    velocity = values[2:4].copy()
    if msg.child_frame_id not in ("", frame_id):
        c, s = np.cos(yaw(q)), np.sin(yaw(q))
        velocity = np.array([c * velocity[0] - s * velocity[1], s * velocity[0] + c * velocity[1]])
    return Odom(stamp, values[:2].copy(), velocity)


def read_goal(msg: Any, frame_id: str) -> Goal:
    """The target of a PoseStamped goal."""
    stamp = _frame(msg.header, frame_id)
    p = msg.pose.position
    return Goal(stamp, finite("goal", np.array([p.x, p.y], dtype=np.float64)))
