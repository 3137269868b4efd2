"""Discovery stays on the loopback interface unless the user opts into SUBNET."""

import xml.etree.ElementTree as ET

import pytest

from swarm_msgs_py.runtime import UsageError
from swarm_msgs_py.runtime.discovery import discovery_from_env

NS = {"c": "https://cdds.io/config"}


def test_default_is_localhost_loopback_only_without_multicast():
    config = discovery_from_env({"ROS_DOMAIN_ID": "17"})
    assert (config.domain_id, config.discovery_range) == (17, "LOCALHOST")
    root = ET.fromstring(config.cyclonedds_xml())
    interfaces = root.findall(".//c:Interfaces/c:NetworkInterface", NS)
    assert [i.attrib for i in interfaces] == [{"address": "127.0.0.1", "multicast": "false"}]
    assert root.find(".//c:AllowMulticast", NS).text == "false"
    assert [p.attrib["address"] for p in root.findall(".//c:Peers/c:Peer", NS)] == ["127.0.0.1"]


def test_static_peers_are_added_and_off_has_no_peers():
    config = discovery_from_env({"ROS_STATIC_PEERS": "127.0.0.2; 127.0.0.3"})
    root = ET.fromstring(config.cyclonedds_xml())
    assert [p.attrib["address"] for p in root.findall(".//c:Peer", NS)] == ["127.0.0.1", "127.0.0.2", "127.0.0.3"]
    off = ET.fromstring(discovery_from_env({"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"}).cyclonedds_xml())
    assert off.findall(".//c:Peer", NS) == []
    assert off.find(".//c:AllowMulticast", NS).text == "false"


def test_subnet_is_opt_in_and_system_default_defers_to_cyclonedds():
    subnet = ET.fromstring(discovery_from_env({"ROS_AUTOMATIC_DISCOVERY_RANGE": "subnet"}).cyclonedds_xml())
    assert subnet.findall(".//c:NetworkInterface", NS) == []
    assert discovery_from_env({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT"}).cyclonedds_xml() is None


@pytest.mark.parametrize(
    ("env", "message"),
    [
        ({"ROS_DOMAIN_ID": "300"}, "ROS_DOMAIN_ID='300' is invalid: expected an integer in [0, 232]"),
        ({"ROS_DOMAIN_ID": "x"}, "ROS_DOMAIN_ID='x' is invalid"),
        ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "WORLD"}, "expected one of LOCALHOST, SUBNET, OFF, SYSTEM_DEFAULT"),
    ],
)
def test_bad_environment_is_a_usage_error(env, message):
    with pytest.raises(UsageError, match=message.replace("[", r"\[").replace("]", r"\]")):
        discovery_from_env(env)
