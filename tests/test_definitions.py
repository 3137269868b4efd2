"""The message definitions are the single source: custom .msg files plus rosbags' Jazzy standard types."""

import pytest

from swarm_msgs_py.definitions import (
    custom_type_names,
    dds_type_name,
    normalize_type_name,
    schema_text,
    type_hash,
)


def test_every_custom_type_comes_from_a_msg_file():
    assert custom_type_names() == [
        "swarm_msgs/msg/EllipseForecast",
        "swarm_msgs/msg/EpisodeStatus",
        "swarm_msgs/msg/SwarmEstimate",
        "swarm_msgs/msg/TrackedDefenders",
        "swarm_msgs/msg/WorldState",
    ]


def test_type_hash_matches_ros2_jazzy_for_standard_types():
    # Values computed by ROS 2 Jazzy itself (ARCHITECTURE.md section 3 records the check).
    assert type_hash("std_msgs/msg/String") == (
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    )
    assert type_hash("swarm_msgs/msg/WorldState").startswith("RIHS01_")
    assert len(type_hash("swarm_msgs/msg/WorldState")) == len("RIHS01_") + 64


def test_dds_type_names_follow_rmw_cyclonedds():
    assert dds_type_name("swarm_msgs/msg/WorldState") == "swarm_msgs::msg::dds_::WorldState_"
    assert dds_type_name("geometry_msgs/AccelStamped") == "geometry_msgs::msg::dds_::AccelStamped_"


def test_schema_text_includes_dependencies_in_ros2msg_form():
    text = schema_text("swarm_msgs/msg/WorldState")
    assert text.startswith("std_msgs/Header header\n")
    assert "MSG: std_msgs/Header" in text and "MSG: builtin_interfaces/Time" in text
    assert "float64[] defender_x" in text
    status = schema_text("swarm_msgs/msg/EpisodeStatus")
    assert "uint8 PHASE_CAPTURED=3" in status


def test_unknown_type_is_refused():
    with pytest.raises(KeyError, match="no_such_pkg/msg/Nothing"):
        normalize_type_name("no_such_pkg/msg/Nothing")
