"""The world in messages: the swarm_msgs/WorldState snapshot, and standard-type views for ROS tools and other
robots (geometry_msgs poses with orientation = heading, visualization_msgs markers for RViz and Foxglove).

The defenders' PoseArray is encoded by rosbags' CDR serializer from the ROS 2 Jazzy definition and sent as
raw bytes: 240 poses take about 0.5 ms there against 2-4.5 ms through cyclonedds-python's serializer (the
same bytes), which left the simulator no slack to publish it at its rate."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from swarm_msgs_py.convert import FRAME_ID, MalformedMessageError, WorldArrays, header, pack_world_state
from swarm_msgs_py.definitions import typestore
from swarm_msgs_py.runtime import message_type
from swarm_sim.scenario import Scenario
from swarm_sim.world import World

PoseArray = message_type("geometry_msgs/msg/PoseArray")
PoseStamped = message_type("geometry_msgs/msg/PoseStamped")
Pose = message_type("geometry_msgs/msg/Pose")
Point = message_type("geometry_msgs/msg/Point")
Quaternion = message_type("geometry_msgs/msg/Quaternion")
Vector3 = message_type("geometry_msgs/msg/Vector3")
ColorRGBA = message_type("std_msgs/msg/ColorRGBA")
Marker = message_type("visualization_msgs/msg/Marker")
MarkerArray = message_type("visualization_msgs/msg/MarkerArray")


def world_arrays(world: World, scenario: Scenario, stamp_ns: int) -> WorldArrays:
    return WorldArrays(
        tick=world.tick,
        stamp_ns=stamp_ns,
        defender_pos=world.defender_pos,
        defender_vel=world.defender_vel,
        attacker_pos=world.attacker_pos,
        attacker_vel=world.attacker_vel,
        target=np.array(scenario.target),
        target_radius=scenario.target_radius,
        capture_radius=scenario.capture_radius,
    )


def world_state(world: World, scenario: Scenario, stamp_ns: int) -> Any:
    return pack_world_state(world_arrays(world, scenario, stamp_ns))


def _poses(pos: np.ndarray, vel: np.ndarray, types: Any) -> list[Any]:
    """Poses (orientation = heading, about +z) as instances of ``types``' Pose, Point and Quaternion."""
    half = np.arctan2(vel[:, 1], vel[:, 0]) / 2.0
    return [
        types.Pose(position=types.Point(x=x, y=y, z=0.0), orientation=types.Quaternion(x=0.0, y=0.0, z=z, w=w))
        for x, y, z, w in zip(
            pos[:, 0].tolist(), pos[:, 1].tolist(), np.sin(half).tolist(), np.cos(half).tolist(), strict=True
        )
    ]


class _RosbagsTypes:
    """The geometry_msgs classes of rosbags' type store (for its CDR serializer)."""

    def __init__(self) -> None:
        store = typestore()
        self.store = store
        self.Pose = store.types["geometry_msgs/msg/Pose"]
        self.Point = store.types["geometry_msgs/msg/Point"]
        self.Quaternion = store.types["geometry_msgs/msg/Quaternion"]
        self.PoseArray = store.types["geometry_msgs/msg/PoseArray"]
        self.PoseStamped = store.types["geometry_msgs/msg/PoseStamped"]
        self.Path = store.types["nav_msgs/msg/Path"]
        self.Header = store.types["std_msgs/msg/Header"]
        self.Time = store.types["builtin_interfaces/msg/Time"]


_ROSBAGS = _RosbagsTypes()
_DDS = SimpleNamespace(Pose=Pose, Point=Point, Quaternion=Quaternion)


def poses_cdr(pos: np.ndarray, vel: np.ndarray, stamp_ns: int) -> bytes:
    """geometry_msgs/PoseArray of ``pos`` (orientation = heading of ``vel``; none where it is zero), as CDR bytes
    with the encapsulation header (module docstring)."""
    t = _ROSBAGS
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    msg = t.PoseArray(
        header=t.Header(stamp=t.Time(sec=sec, nanosec=nanosec), frame_id=FRAME_ID), poses=_poses(pos, vel, t)
    )
    return bytes(t.store.serialize_cdr(msg, "geometry_msgs/msg/PoseArray"))


def defender_poses_cdr(world: World, stamp_ns: int) -> bytes:
    """geometry_msgs/PoseArray of the defenders, as CDR bytes."""
    return poses_cdr(world.defender_pos, world.defender_vel, stamp_ns)


def path_cdr(points: np.ndarray, stamp_ns: int) -> bytes:
    """nav_msgs/Path through ``points`` (T, 2) (orientation = the heading to the next point), as CDR bytes
    with the encapsulation header; every pose carries the path's stamp."""
    t = _ROSBAGS
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    stamp = t.Header(stamp=t.Time(sec=sec, nanosec=nanosec), frame_id=FRAME_ID)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    heading = np.zeros_like(points)
    heading[:-1] = np.diff(points, axis=0)
    heading[-1:] = heading[-2:-1] if len(points) > 1 else 0.0
    poses = [t.PoseStamped(header=stamp, pose=pose) for pose in _poses(points, heading, t)]
    return bytes(t.store.serialize_cdr(t.Path(header=stamp, poses=poses), "nav_msgs/msg/Path"))


def path_points(msg: Any) -> np.ndarray:
    """The (T, 2) points of a nav_msgs/Path (as :func:`path_cdr` writes it); one that holds NaN or inf is
    malformed."""
    points = np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses], dtype=np.float64).reshape(-1, 2)
    if not np.all(np.isfinite(points)):
        raise MalformedMessageError("the path holds NaN or inf", "non_finite")
    return points


def attacker_pose(world: World, stamp_ns: int) -> Any:
    """geometry_msgs/PoseStamped of the attacker."""
    pose = _poses(world.attacker_pos[None], world.attacker_vel[None], _DDS)[0]
    return PoseStamped(header=header(stamp_ns), pose=pose)


def _marker(
    stamp_ns: int, ns: str, kind: int, scale: float, rgba: tuple[float, float, float, float], points: np.ndarray
) -> Any:
    return Marker(
        header=header(stamp_ns),
        ns=ns,
        id=0,
        type=kind,
        action=Marker.ADD,
        pose=Pose(orientation=Quaternion(w=1.0)),
        scale=Vector3(x=scale, y=scale, z=scale),
        color=ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
        points=[Point(x=x, y=y) for x, y in np.asarray(points).reshape(-1, 2).tolist()],
    )


def world_markers(world: World, scenario: Scenario, stamp_ns: int) -> Any:
    """Defenders, attacker, target and true waypoints as a MarkerArray (frame "world", pixels)."""
    return MarkerArray(
        markers=[
            _marker(stamp_ns, "defenders", Marker.SPHERE_LIST, 6.0, (0.1, 0.7, 0.2, 1.0), world.defender_pos),
            _marker(stamp_ns, "attacker", Marker.SPHERE_LIST, 8.0, (0.9, 0.1, 0.1, 1.0), world.attacker_pos),
            _marker(
                stamp_ns,
                "target",
                Marker.CUBE_LIST,
                2 * scenario.target_radius,
                (1.0, 0.4, 0.7, 0.8),
                np.array(scenario.target),
            ),
            _marker(stamp_ns, "waypoints", Marker.CUBE_LIST, 8.0, (0.8, 0.0, 0.0, 0.6), scenario.waypoint_array),
        ]
    )
