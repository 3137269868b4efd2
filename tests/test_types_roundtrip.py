"""Every custom type and every standard type we publish round-trips through cyclonedds, and the bytes it
writes are decoded field for field by rosbags' CDR implementation (and the other way round)."""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

import numpy as np
import pytest
from rosbags.interfaces import Nodetype

from swarm_msgs_py.definitions import custom_type_names, typestore
from swarm_msgs_py.runtime import deserialize, message_type, serialize

PUBLISHED_STANDARD_TYPES = [
    "rosgraph_msgs/msg/Clock",
    "geometry_msgs/msg/PoseArray",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/AccelStamped",
    "diagnostic_msgs/msg/DiagnosticArray",
    "visualization_msgs/msg/MarkerArray",
    "rmw_dds_common/msg/ParticipantEntitiesInfo",
    "std_msgs/msg/String",
]
ALL_TYPES = custom_type_names() + PUBLISHED_STANDARD_TYPES

_counter = itertools.count(1)


def _value(desc: tuple) -> Any:
    """A distinct, non-default value for one field description (2 elements in every sequence)."""
    kind, detail = desc
    if kind == Nodetype.BASE:
        name = detail[0]
        n = next(_counter)
        if name == "string":
            return f"s{n}"
        if name == "bool":
            return n % 2 == 1
        if name.startswith("float"):
            return n + 0.25
        return n % 100
    if kind == Nodetype.NAME:
        return _populate(detail)
    sub, size = detail
    if kind == Nodetype.ARRAY and sub[0] == Nodetype.BASE and sub[1][0] in ("uint8", "char", "byte"):
        return bytes(range(1, size + 1))
    return [_value(sub) for _ in range(size if kind == Nodetype.ARRAY else 2)]


def _populate(name: str) -> Any:
    cls = message_type(name)
    _consts, fields = typestore().fielddefs[name]
    return cls(**{fname: _value(desc) for fname, desc in fields})


def _assert_same(ours: Any, theirs: Any, path: str) -> None:
    """Compare a cyclonedds message with a rosbags message, field by field."""
    if dataclasses.is_dataclass(ours):
        for f in dataclasses.fields(ours):
            _assert_same(getattr(ours, f.name), getattr(theirs, f.name), f"{path}.{f.name}")
    elif isinstance(ours, bytes):
        assert bytes(np.asarray(theirs, dtype=np.uint8)) == ours, path
    elif isinstance(ours, list):
        assert len(ours) == len(theirs), path
        if ours and not dataclasses.is_dataclass(ours[0]) and not isinstance(ours[0], str):
            np.testing.assert_array_equal(np.asarray(theirs), np.asarray(ours), err_msg=path)
        else:
            for i, (a, b) in enumerate(zip(ours, theirs, strict=True)):
                _assert_same(a, b, f"{path}[{i}]")
    else:
        assert ours == theirs, path


@pytest.mark.parametrize("name", ALL_TYPES)
def test_cyclonedds_bytes_decode_field_for_field_in_rosbags(name):
    msg = _populate(name)
    data = serialize(msg)
    assert data[:2] == b"\x00\x01", "XCDR1 little-endian encapsulation"
    assert deserialize(type(msg), data) == msg
    theirs = typestore().deserialize_cdr(data, name)
    _assert_same(msg, theirs, name)


@pytest.mark.parametrize("name", ALL_TYPES)
def test_rosbags_bytes_decode_in_cyclonedds(name):
    msg = _populate(name)
    theirs = typestore().deserialize_cdr(serialize(msg), name)
    assert deserialize(type(msg), bytes(typestore().serialize_cdr(theirs, name))) == msg


def test_message_classes_have_ros_defaults_and_constants():
    status = message_type("swarm_msgs/msg/EpisodeStatus")()
    assert (status.phase, status.outcome, status.header.frame_id) == (0, "", "")
    assert message_type("swarm_msgs/msg/EpisodeStatus").PHASE_TIMEOUT == 4
    assert message_type("rmw_dds_common/msg/Gid")().data == bytes(16)
    assert message_type("swarm_msgs/msg/WorldState")().defender_x == []
    assert message_type("swarm_msgs/msg/WorldState").__idl_typename__ == "swarm_msgs::msg::dds_::WorldState_"


def test_the_defender_poses_encoded_by_rosbags_decode_in_cyclonedds_as_the_world():
    from swarm_sim import views
    from swarm_sim.scenario import load_scenario
    from swarm_sim.world import reset

    world = reset(load_scenario("medium"), 40, np.random.default_rng(3))
    msg = deserialize(views.PoseArray, views.defender_poses_cdr(world, 12_345_678_901))
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (12, 345_678_901, "world")
    got = np.array([[p.position.x, p.position.y] for p in msg.poses])
    np.testing.assert_array_equal(got, world.defender_pos)
    heading = np.array([2 * np.arctan2(p.orientation.z, p.orientation.w) for p in msg.poses])
    expected = np.arctan2(world.defender_vel[:, 1], world.defender_vel[:, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (heading - expected))), 0.0, atol=1e-12)
