"""Keystores for a secure graph (issue "A graph no stranger can join"; swarm_infiltration.security): SROS2's
layout, documents signed by the keystore's CA, the graph's permissions, and, with a real ROS 2 Jazzy
(``ros_env``), rclpy nodes that load our enclaves: a node in the keystore receives, a node without security or
with another CA's identity receives nothing and its samples reach nobody, and an enclave without the permission
cannot publish.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from conftest import REPO

CLI = [sys.executable, "-m", "swarm_infiltration.cli", "keystore"]
PEER = REPO / "tests" / "ros2_secure_peer.py"


def keystore(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=60)


def verified(signed: Path, ca: Path) -> bool:
    """Whether ``openssl smime -verify`` accepts ``signed`` as signed by ``ca`` (an independent check: the
    ``cryptography`` library that signs cannot verify S/MIME)."""
    if shutil.which("openssl") is None:
        pytest.skip("no openssl command to verify the signatures with (.ci/run installs it)")
    cmd = ["openssl", "smime", "-verify", "-in", str(signed), "-CAfile", str(ca), "-out", "/dev/null"]
    return subprocess.run(cmd, capture_output=True, timeout=30).returncode == 0


def permitted(enclave: Path, kind: str) -> set[str]:
    """The DDS topics ``enclave``'s permissions allow it to ``kind`` (publish or subscribe)."""
    root = ET.parse(enclave / "permissions.xml").getroot()
    return {t.text for t in root.iterfind(f"permissions/grant/allow_rule/{kind}/topics/topic")}


@pytest.fixture(scope="module")
def graph_keystore(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("keystore") / "ks"
    proc = keystore("create", str(root), "--domain-id", "7")
    assert proc.returncode == 0, proc.stderr
    return root


def test_a_keystore_has_sros2s_layout_and_documents_its_own_ca_signed(graph_keystore, tmp_path):
    root = graph_keystore
    for role in ("identity_ca", "permissions_ca"):
        assert (root / f"public/{role}.cert.pem").resolve() == (root / "public/ca.cert.pem").resolve()
        assert (root / f"private/{role}.key.pem").resolve() == (root / "private/ca.key.pem").resolve()
    assert (root / "private/ca.key.pem").stat().st_mode & 0o077 == 0
    ca = root / "public/ca.cert.pem"
    assert verified(root / "enclaves/governance.p7s", ca)
    for name in ("simulator", "swarm_model", "planner", "recorder", "foxglove", "launcher", "replay"):
        enclave = root / "enclaves" / name
        for file in ("cert.pem", "key.pem", "governance.p7s", "permissions.p7s", "identity_ca.cert.pem"):
            assert (enclave / file).is_file(), (name, file)
        assert (enclave / "governance.p7s").resolve() == (root / "enclaves/governance.p7s").resolve()
        assert verified(enclave / "permissions.p7s", ca)
        subject = subprocess.run(
            ["openssl", "x509", "-in", str(enclave / "cert.pem"), "-noout", "-subject", "-issuer"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        assert f"CN=/{name}" in subject.replace(" ", "") and "issuer=CN=sros2CA" in subject.replace(" ", "")
    other = tmp_path / "other"
    assert keystore("create", str(other), "--domain-id", "7").returncode == 0
    assert not verified(root / "enclaves/planner/permissions.p7s", other / "public/ca.cert.pem")
    governance = ET.parse(root / "enclaves/governance.xml").getroot()
    rule = governance.find("domain_access_rules/domain_rule")
    assert rule.findtext("domains/id") == "7"
    assert rule.findtext("allow_unauthenticated_participants") == "false"
    topic_rule = rule.find("topic_access_rules/topic_rule")
    assert topic_rule.findtext("topic_expression") == "*"
    assert topic_rule.findtext("data_protection_kind") == "ENCRYPT"


def test_the_graphs_permissions_let_each_topic_be_published_only_by_its_node(graph_keystore):
    enclaves = graph_keystore / "enclaves"
    writers: dict[str, set[str]] = {}
    for enclave in (p for p in enclaves.iterdir() if p.is_dir()):
        for topic in permitted(enclave, "publish"):
            writers.setdefault(topic, set()).add(enclave.name)
    assert writers["rt/attacker/cmd_accel"] == {"planner"}
    assert writers["rt/attacker/cmd_vel"] == {"planner"}
    assert writers["rt/swarm/state"] == {"simulator", "replay"}
    assert writers["rt/swarm_model/estimate"] == {"swarm_model", "replay"}
    assert writers["rt/attacker/detections"] == {"simulator", "replay"}
    bookkeeping = {"ros_discovery_info", "rt/rosout", "rt/parameter_events"}
    for reader in ("recorder", "launcher"):
        assert {t for t in permitted(enclaves / reader, "publish") if t.startswith("rt/")} <= bookkeeping
    assert {t for t in permitted(enclaves / "foxglove", "publish") if t.startswith("rt/")} <= bookkeeping | {
        "rt/diagnostics"
    }
    assert "rt/attacker/cmd_accel" in permitted(enclaves / "simulator", "subscribe")
    assert "rq/planner/*Request" in permitted(enclaves / "planner", "subscribe")
    assert "rt/swarm/state" in permitted(enclaves / "recorder", "subscribe")


def test_another_enclave_takes_the_topics_it_is_given(graph_keystore):
    proc = keystore(
        "enclave", str(graph_keystore), "/robot", "--publish", "/attacker/odom", "--subscribe", "/attacker/cmd_vel"
    )
    assert proc.returncode == 0, proc.stderr
    robot = graph_keystore / "enclaves/robot"
    assert "rt/attacker/odom" in permitted(robot, "publish")
    assert "rt/attacker/cmd_accel" not in permitted(robot, "publish")
    assert permitted(robot, "subscribe") >= {"rt/attacker/cmd_vel"}
    assert verified(robot / "permissions.p7s", graph_keystore / "public/ca.cert.pem")


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (("create", "{ks}"), "exists already"),
        (("create", "{tmp}/new", "--domain-id", "300"), "300 is not a domain id: expected 0-232"),
        (("enclave", "{tmp}/none", "/planner"), "is not a keystore"),
        (("enclave", "{ks}", "/robot"), "give its --publish and --subscribe topics"),
        (("enclave", "{ks}", "robot", "--publish", "/a"), "'robot' is not an enclave name"),
    ],
)
def test_a_keystore_that_cannot_be_made_is_one_line_and_status_2(graph_keystore, tmp_path, args, says):
    proc = keystore(*(a.format(ks=graph_keystore, tmp=tmp_path) for a in args))
    assert proc.returncode == 2
    assert says in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def _peer(env: dict[str, str], enclave: str | None, keystore_dir: Path, *args: str) -> subprocess.Popen:
    env = dict(env)
    if enclave is None:
        env.pop("ROS_SECURITY_ENABLE", None)
    else:
        env.update(
            ROS_SECURITY_ENABLE="true",
            ROS_SECURITY_STRATEGY="Enforce",
            ROS_SECURITY_KEYSTORE=str(keystore_dir),
            ROS_SECURITY_ENCLAVE_OVERRIDE=enclave,
        )
    cmd = [sys.executable, str(PEER), *args]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.slow
def test_rclpy_nodes_in_our_keystore_talk_and_strangers_neither_hear_nor_are_heard(ros_env, domain_id, tmp_path):
    ours, theirs = tmp_path / "ours", tmp_path / "theirs"
    for root in (ours, theirs):
        assert keystore("create", str(root), "--domain-id", str(domain_id)).returncode == 0
    assert keystore("enclave", str(ours), "/talker", "--publish", "/secret", "--node", "talker").returncode == 0
    assert keystore("enclave", str(ours), "/nosy", "--publish", "/other", "--node", "talker").returncode == 0
    for root in (ours, theirs):
        assert (
            keystore("enclave", str(root), "/listener", "--subscribe", "/secret", "--node", "listener").returncode == 0
        )
    env = dict(ros_env)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.update(RMW_IMPLEMENTATION="rmw_cyclonedds_cpp")
    talkers = [
        _peer(env, "/talker", ours, "talk", "/secret", "10", "secret"),
        _peer(env, None, ours, "talk", "/secret", "10", "forged"),
    ]
    nosy = _peer(env, "/nosy", ours, "talk", "/secret", "10", "nosy")
    listeners = {
        "ours": _peer(env, "/listener", ours, "listen", "/secret", "8"),
        "plain": _peer(env, None, ours, "listen", "/secret", "8"),
        "other CA": _peer(env, "/listener", theirs, "listen", "/secret", "8"),
    }
    heard = {}
    for name, proc in listeners.items():
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, (name, err[-2000:])
        heard[name] = json.loads(out.strip().splitlines()[-1])
    _, nosy_err = nosy.communicate(timeout=60)
    for proc in talkers:
        proc.communicate(timeout=60)
    assert heard["ours"].get("secret", 0) > 20, heard
    assert set(heard["ours"]) == {"secret"}, heard  # neither the plain talker's nor the nosy enclave's
    assert "secret" not in heard["plain"], heard
    assert heard["other CA"] == {}, heard
    assert nosy.returncode != 0 and "failed to create topic [rt/secret]" in nosy_err, nosy_err[-2000:]
