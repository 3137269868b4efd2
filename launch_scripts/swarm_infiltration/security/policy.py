"""What a secure graph allows (issue "A graph no stranger can join"): the DDS Security governance and each
enclave's permissions, as the XML documents of the OMG DDS Security specification (1.1, sections 9.4.1.2 and
9.4.1.3) that SROS2 writes and rmw_cyclonedds_cpp and our own nodes load.

The governance rejects unauthenticated participants and encrypts discovery, liveliness and every topic's data
and metadata (SROS2's default). The permissions follow the graph (ARCHITECTURE.md section 4): only the simulator
publishes the world topics, only the model publishes its output, only the planner publishes the attacker's
commands (a replay republishes a recording's other topics); the recorder, the launcher's monitor and the live
view subscribe (the live view and every node also report on /diagnostics). Every node may also publish
``ros_discovery_info`` (the node graph ROS 2 tools read), /rosout, /parameter_events and the replies of its own
parameter services, and take their requests.

ROS names map onto DDS topic names as ROS 2 maps them: a topic ``/a/b`` is ``rt/a/b``, a service ``/n/s``
takes ``rq/n/sRequest`` and answers on ``rr/n/sReply``. Permission topics may hold the specification's
wildcards (``*``, ``?``, ``[...]``).
"""

from __future__ import annotations

import datetime
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from swarm_msgs_py.runtime.node import DISCOVERY_TOPIC
from swarm_msgs_py.runtime.parameter_services import PARAMETER_EVENTS
from swarm_msgs_py.topics import TOPICS

SCHEMA = "http://www.w3.org/2001/XMLSchema-instance"
SENSED_TOPICS = ("/attacker/detections", "/attacker/tracked_defenders", "/attacker/odom", "/attacker/goal")
"""The robot-style topics of sensing mode (ARCHITECTURE.md section 11)."""
WORLD_TOPICS = (
    "/clock",
    "/swarm/state",
    "/swarm/defender_poses",
    "/attacker/pose",
    "/episode/status",
    "/visualization/markers",
    *SENSED_TOPICS,
)
"""What the simulator publishes: the world, its views and the robot-style topics."""
MODEL_TOPICS = ("/swarm_model/ellipses", "/swarm_model/estimate")
COMMANDS = ("/attacker/cmd_accel", "/attacker/cmd_vel")
"""What moves the attacker: only the planner publishes them (a replay of a recording does not)."""
COMMAND_TOPICS = (*COMMANDS, "/attacker/plan")
ALL_TOPICS = tuple(t.name for t in TOPICS)
ROSOUT = "/rosout"
"""Where an rclpy or rclcpp node logs (each creates its writer at start-up)."""


@dataclass(frozen=True)
class Grant:
    """What one enclave may do: the ROS topics it may publish and subscribe to, and the node whose parameter
    services it answers (None: none)."""

    publish: tuple[str, ...] = ()
    subscribe: tuple[str, ...] = ()
    node: str | None = None


GRAPH = {
    "/simulator": Grant(WORLD_TOPICS + ("/diagnostics",), ("/attacker/cmd_accel",), "simulator"),
    "/swarm_model": Grant(MODEL_TOPICS + ("/diagnostics",), ("/clock", "/swarm/state", *SENSED_TOPICS), "swarm_model"),
    "/planner": Grant(
        COMMAND_TOPICS + ("/diagnostics",),
        ("/clock", "/swarm/state", "/episode/status", *MODEL_TOPICS, *SENSED_TOPICS),
        "planner",
    ),
    "/recorder": Grant((), ALL_TOPICS, "recorder"),
    "/foxglove": Grant(("/diagnostics",), ALL_TOPICS, "foxglove"),
    "/launcher": Grant((), ("/episode/status", "/diagnostics", "/swarm/state"), "launcher"),
    "/replay": Grant(tuple(t for t in ALL_TOPICS if t not in COMMANDS), (), "replay"),
}
"""The enclaves of the graph (each node runs in its own) and what each may do (module docstring)."""


def dds_topic(ros_name: str) -> str:
    """The DDS topic name of the ROS topic ``ros_name`` (``/swarm/state`` -> ``rt/swarm/state``)."""
    return "rt" + ros_name if ros_name.startswith("/") else "rt/" + ros_name


def _topics(grant: Grant) -> tuple[list[str], list[str]]:
    """The DDS topics ``grant`` lets its enclave publish and subscribe to, ROS's bookkeeping included."""
    publish = [*map(dds_topic, grant.publish), DISCOVERY_TOPIC, dds_topic(ROSOUT)]
    subscribe = [*map(dds_topic, grant.subscribe), DISCOVERY_TOPIC]
    if grant.node is not None:  # its parameter services
        publish += [dds_topic(PARAMETER_EVENTS), f"rr/{grant.node}/*Reply"]
        subscribe.append(f"rq/{grant.node}/*Request")
    return publish, subscribe


def _domains(parent: ET.Element, domain_id: int) -> None:
    ET.SubElement(ET.SubElement(parent, "domains"), "id").text = str(domain_id)


def _document(root: ET.Element) -> bytes:
    ET.indent(root)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n").encode()


def governance_xml(domain_id: int) -> bytes:
    """The governance of a secure graph on ``domain_id`` (module docstring)."""
    dds = ET.Element("dds", {"xmlns:xsi": SCHEMA})
    rule = ET.SubElement(ET.SubElement(dds, "domain_access_rules"), "domain_rule")
    _domains(rule, domain_id)
    for name, value in (
        ("allow_unauthenticated_participants", "false"),
        ("enable_join_access_control", "true"),
        ("discovery_protection_kind", "ENCRYPT"),
        ("liveliness_protection_kind", "ENCRYPT"),
        ("rtps_protection_kind", "SIGN"),
    ):
        ET.SubElement(rule, name).text = value
    topic = ET.SubElement(ET.SubElement(rule, "topic_access_rules"), "topic_rule")
    for name, value in (
        ("topic_expression", "*"),
        ("enable_discovery_protection", "true"),
        ("enable_liveliness_protection", "true"),
        ("enable_read_access_control", "true"),
        ("enable_write_access_control", "true"),
        ("metadata_protection_kind", "ENCRYPT"),
        ("data_protection_kind", "ENCRYPT"),
    ):
        ET.SubElement(topic, name).text = value
    return _document(dds)


def permissions_xml(
    enclave: str, grant: Grant, domain_id: int, not_before: datetime.datetime, not_after: datetime.datetime
) -> bytes:
    """The permissions of ``enclave`` (its certificate's subject is ``CN=enclave``) on ``domain_id``, valid
    over its certificate's validity: ``grant`` allowed, everything else denied."""
    dds = ET.Element("dds", {"xmlns:xsi": SCHEMA})
    element = ET.SubElement(ET.SubElement(dds, "permissions"), "grant", {"name": enclave})
    ET.SubElement(element, "subject_name").text = f"CN={enclave}"
    validity = ET.SubElement(element, "validity")
    ET.SubElement(validity, "not_before").text = not_before.strftime("%Y-%m-%dT%H:%M:%S")
    ET.SubElement(validity, "not_after").text = not_after.strftime("%Y-%m-%dT%H:%M:%S")
    allow = ET.SubElement(element, "allow_rule")
    _domains(allow, domain_id)
    for kind, names in zip(("publish", "subscribe"), _topics(grant), strict=True):
        topics = ET.SubElement(ET.SubElement(allow, kind), "topics")
        for name in sorted(set(names)):
            ET.SubElement(topics, "topic").text = name
    ET.SubElement(element, "default").text = "DENY"
    return _document(dds)
