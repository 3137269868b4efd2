"""Parameter services (rcl_interfaces/srv, as rclpy serves them) of the node runtime, without ROS 2: the
handlers' answers, and a request/reply round trip over DDS framed as rmw_cyclonedds_cpp frames it (header,
then the message). ``tests/test_ros2.py`` checks the same services with ``ros2 param``."""

from __future__ import annotations

from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader

from swarm_msgs_py.runtime import Node, ParameterDescriptor
from swarm_msgs_py.runtime.binding import subscription_count
from swarm_msgs_py.runtime.parameter_services import parameter_value, python_value
from swarm_msgs_py.runtime.qos import to_dds_qos
from swarm_msgs_py.runtime.services import QOS_SERVICES
from swarm_msgs_py.runtime.types import message_type, service_wire_type

from conftest import spin_until

Parameter = message_type("rcl_interfaces/msg/Parameter")
ParameterType = message_type("rcl_interfaces/msg/ParameterType")


def request(srv: str, **fields):
    return service_wire_type(f"rcl_interfaces/srv/{srv}_Request")(**fields)


def probe(context):
    node = Node("probe", context=context)
    node.declare_parameter("rollouts", 300, ParameterDescriptor("live", from_value=1))
    node.declare_parameter("mode", "paper", ParameterDescriptor("fixed", choices=("paper", "cem")))
    node.declare_parameter("group.gain", 0.5, ParameterDescriptor("bounded", from_value=0.0, to_value=2.0))
    node.declare_parameter("margin", None, ParameterDescriptor("unset"), kind=float)
    applied = []
    node.allow_live_change("rollouts", applied.append)
    return node, node.start_parameter_services(), applied


def test_values_map_to_ros_parameter_types_and_back():
    for value, kind in [(True, 1), (3, 2), (0.5, 3), ("x", 4), ([1, 2], 7), ([1, 2.5], 8), (["a"], 9), (None, 0)]:
        msg = parameter_value(value)
        assert msg.type == kind and python_value(msg) == value


def test_list_get_types_and_describe(context):
    _, services, _ = probe(context)
    names = services.list_parameters(request("ListParameters", prefixes=[], depth=0))["result"].names
    assert names == ["use_sim_time", "rollouts", "mode", "group.gain", "margin"]
    grouped = services.list_parameters(request("ListParameters", prefixes=["group"], depth=0))["result"]
    assert grouped.names == ["group.gain"] and grouped.prefixes == ["group"]
    values = services.get_parameters(request("GetParameters", names=["rollouts", "mode", "margin", "nope"]))
    assert [python_value(v) for v in values["values"]] == [300, "paper", None, None]
    types = services.get_parameter_types(request("GetParameterTypes", names=["rollouts", "group.gain", "margin"]))
    double = ParameterType.PARAMETER_DOUBLE
    assert types["types"] == [ParameterType.PARAMETER_INTEGER, double, double]
    rollouts, mode, gain = services.describe_parameters(
        request("DescribeParameters", names=["rollouts", "mode", "group.gain"])
    )["descriptors"]
    assert not rollouts.read_only and mode.read_only and gain.read_only
    assert rollouts.integer_range[0].from_value == 1 and rollouts.integer_range[0].to_value == 2**63 - 1
    assert (gain.floating_point_range[0].from_value, gain.floating_point_range[0].to_value) == (0.0, 2.0)
    assert "one of paper, cem" in mode.additional_constraints and mode.description == "fixed"


def test_set_applies_live_parameters_and_refuses_the_rest_with_a_reason(context):
    node, services, applied = probe(context)
    events = []
    watcher = Node("watcher", context=context)
    event_type = message_type("rcl_interfaces/msg/ParameterEvent")
    watcher.create_subscription(event_type, "/parameter_events", events.append, 10)

    def setting(name, value):
        return Parameter(name=name, value=parameter_value(value))

    results = services.set_parameters(
        request(
            "SetParameters",
            parameters=[setting("rollouts", 50), setting("mode", "cem"), setting("rollouts", 0), setting("nope", 1)],
        )
    )["results"]
    assert [r.successful for r in results] == [True, False, False, False]
    assert "read-only while the node runs" in results[1].reason and "rollouts" in results[1].reason
    assert "expected an integer >= 1" in results[2].reason and "not declared" in results[3].reason
    assert applied == [50] and node.get_parameter("rollouts") == 50 and node.get_parameter("mode") == "paper"
    atomic = services.set_parameters_atomically(
        request("SetParametersAtomically", parameters=[setting("rollouts", 70), setting("group.gain", 3.0)])
    )["result"]
    assert not atomic.successful and node.get_parameter("rollouts") == 50 and applied == [50]
    assert spin_until(context, lambda: any(e.changed_parameters for e in events), timeout=20)
    changed = next(e for e in events if e.changed_parameters)
    assert changed.node == "/probe" and changed.changed_parameters[0].name == "rollouts"
    assert python_value(changed.changed_parameters[0].value) == 50
    assert changed.stamp.sec > 0


def test_a_request_is_answered_on_the_reply_topic_with_its_header(context):
    """A client as rmw_cyclonedds_cpp makes one: a writer on rq/<service>Request, a reader on
    rr/<service>Reply; the reply repeats the request's client id and sequence number."""
    node, _, _ = probe(context)
    req_cls = service_wire_type("rcl_interfaces/srv/GetParameters_Request")
    rep_cls = service_wire_type("rcl_interfaces/srv/GetParameters_Response")
    writer = DataWriter(
        context.participant,
        context.topic("rq/probe/get_parametersRequest", req_cls),
        qos=to_dds_qos(QOS_SERVICES, b"clientid=01.2.3;"),
    )
    reader = DataReader(
        context.participant,
        context.topic("rr/probe/get_parametersReply", rep_cls),
        qos=to_dds_qos(QOS_SERVICES, b"clientid=01.2.3;"),
    )
    assert spin_until(context, lambda: subscription_count(writer) > 0, timeout=20)
    writer.write(req_cls(client_id=0xABCDEF, sequence_number=7, names=["rollouts", "mode"]))
    replies = []
    assert spin_until(context, lambda: replies.extend(reader.take()) or replies, timeout=20)
    reply = replies[0]
    assert (reply.client_id, reply.sequence_number) == (0xABCDEF, 7)
    assert [python_value(v) for v in reply.values] == [300, "paper"]
    service = next(s for s in node.services if s.name == "/probe/get_parameters")
    assert service.served == 1 and service.dropped == 0


def test_a_client_gets_and_sets_the_parameters_of_a_running_simulator(context, node_env):
    from swarm_msgs_py.runtime.services import Client

    from conftest import start

    sim = start(["swarm-sim", "--ros-args", "-p", "defenders:=7", "-p", "time_limit_s:=600.0"], node_env)
    try:
        node = Node("caller", context=context)
        get = Client(node, "rcl_interfaces/srv/GetParameters", "/simulator/get_parameters")
        put = Client(node, "rcl_interfaces/srv/SetParameters", "/simulator/set_parameters")
        assert spin_until(context, lambda: get.service_is_ready() and put.service_is_ready(), timeout=30)
        reply = get.call(timeout_s=10, names=["defenders", "scenario", "nope"])
        assert reply is not None and [python_value(v) for v in reply.values] == [7, "medium", None]
        refused = put.call(timeout_s=10, parameters=[Parameter(name="defenders", value=parameter_value(9))])
        assert refused is not None and not refused.results[0].successful
        assert "read-only while the node runs" in refused.results[0].reason
        assert sim.poll() is None
    finally:
        sim.terminate()
        sim.communicate(timeout=20)
