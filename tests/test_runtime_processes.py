"""Nodes as real processes over DDS on loopback: cross-process pub/sub of each custom type, ROS graph
presence (ros_discovery_info, typehash USER_DATA), clean signal handling and usage errors."""

from __future__ import annotations

import signal
import time

import pytest
import yaml
from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsParticipant, BuiltinTopicDcpsSubscription
from cyclonedds.qos import Policy
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from swarm_msgs_py.definitions import custom_type_names, type_hash
from swarm_msgs_py.echo import to_plain
from swarm_msgs_py.runtime import QOS_LATCHED, Node, message_type

from conftest import spin_until, start
from test_types_roundtrip import _populate

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", custom_type_names())
def test_each_custom_type_crosses_processes(name, context, node_env):
    node = Node("talker", context=context)
    msg = _populate(name)
    pub = node.create_publisher(type(msg), "/test/topic", QOS_LATCHED)
    pub.publish(msg)
    echo = start(
        [
            "swarm-echo",
            "--ros-args",
            "-p",
            "topic:=/test/topic",
            "-p",
            f"type:={name}",
            "-p",
            "count:=1",
            "-p",
            "qos:=latched",
        ],
        node_env,
    )
    out, err = echo.communicate(timeout=60)
    assert echo.returncode == 0, err
    printed = yaml.safe_load(out.split("---")[0])
    assert printed == yaml.safe_load(yaml.safe_dump(to_plain(msg), sort_keys=False))


def test_node_is_announced_to_ros_graph_with_gids_and_type_hashes(context, node_env):
    echo = start(
        [
            "swarm-echo",
            "--ros-args",
            "-r",
            "__node:=watcher",
            "-p",
            "topic:=/swarm/state",
            "-p",
            "type:=swarm_msgs/msg/WorldState",
            "-p",
            "qos:=default",
        ],
        node_env,
    )
    try:
        info_type = message_type("rmw_dds_common/msg/ParticipantEntitiesInfo")
        infos = DataReader(context.participant, Topic(context.participant, "ros_discovery_info", info_type), qos=None)
        subs = BuiltinDataReader(context.participant, BuiltinTopicDcpsSubscription)
        parts = BuiltinDataReader(context.participant, BuiltinTopicDcpsParticipant)
        seen: dict = {}
        endpoints: dict = {}
        participants: dict = {}

        def poll() -> bool:
            for sample in infos.take(16):
                for node in sample.node_entities_info_seq:
                    seen[node.node_name] = (sample.gid.data, node)
            for ep in subs.take(64):
                endpoints[ep.key.bytes] = ep
            for p in parts.take(64):
                participants[p.key.bytes] = p
            return (
                "watcher" in seen
                and seen["watcher"][1].reader_gid_seq
                and all(g.data in endpoints for g in seen["watcher"][1].reader_gid_seq)
                and seen["watcher"][0] in participants
            )

        assert spin_until(context, poll, timeout=30), f"seen {list(seen)}"
        participant_gid, node = seen["watcher"]
        assert node.node_namespace == "/"
        assert participants[participant_gid].qos[Policy.Userdata].data == b"enclave=/;"
        topics = {endpoints[g.data].topic_name: endpoints[g.data] for g in node.reader_gid_seq}
        state = topics["rt/swarm/state"]
        assert state.type_name == "swarm_msgs::msg::dds_::WorldState_"
        expected = f"typehash={type_hash('swarm_msgs/msg/WorldState')};".encode()
        assert state.qos[Policy.Userdata].data == expected
    finally:
        echo.send_signal(signal.SIGTERM)
        echo.communicate(timeout=30)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signals_end_a_node_cleanly(sig, node_env, context):
    echo = start(["swarm-echo"], node_env)
    # Wait until the node is up: its reader on /episode/status is matched by our writer.
    node = Node("probe", context=context)
    pub = node.create_publisher(message_type("swarm_msgs/msg/EpisodeStatus"), "/episode/status", QOS_LATCHED)
    assert spin_until(context, lambda: pub.get_subscription_count() > 0, timeout=30)
    echo.send_signal(sig)
    _out, err = echo.communicate(timeout=30)
    assert echo.returncode == 0
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--ros-args", "-p", "count:=many"], "parameter 'count' of node 'echo' = 'many'"),
        (["--ros-args", "-p", "nope:=1"], "unknown parameter 'nope'"),
        (["--ros-args", "-r", "__node"], "-r '__node' is invalid"),
        (["--ros-args", "--params-file", "/does/not/exist.yaml"], "no such file"),
    ],
)
def test_usage_errors_exit_2_with_one_line(args, message, node_env):
    proc = start(["swarm-echo", *args], node_env)
    _out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert err.strip().count("\n") == 0 and message in err and "Traceback" not in err


def test_timer_keeps_absolute_deadlines(context):
    node = Node("ticker", context=context)
    calls: list[int] = []
    timer = node.create_timer(0.005, lambda: calls.append(timer.expected_call_time_ns))
    start_ns = timer.next_call_ns
    assert spin_until(context, lambda: len(calls) >= 40, timeout=30)
    # Deadlines stay on the start + k*period grid however late each call is.
    assert all((c - start_ns) % timer.period_ns == 0 for c in calls)
    assert time.monotonic_ns() >= calls[-1]
