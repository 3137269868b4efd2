"""A secure episode (issue "A graph no stranger can join"): ``swarm-infiltration run --keystore`` starts every
node in its enclave under Enforce. A real rclpy node (ROS 2 Jazzy) in an enclave of the same keystore receives
/swarm/state; an rclpy node without security and one whose identity comes from another CA receive nothing; our
HostilePeer, without security and with another CA's identity that may publish anything, gets nothing admitted
anywhere, and the outcome is that of the same episode without them; an enclave of the keystore whose permissions lack
/attacker/cmd_accel cannot even create its writer. Needs the secure mode's binding (``secure_pythonpath``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO

pytestmark = pytest.mark.slow
EPISODE = ["--planner", "naive", "--scenario", "easy", "--defenders", "10", "--rate-hz", "60", "--time-limit-s", "25"]
"""At most 20 s of wall time. The naive attacker's way to the target meets none of these defenders, so it reaches
the target on the same tick in every run, whatever the timing (1165): anything a stranger got in (a state, a
command) would change that tick."""
STRANGER_NICENESS = 19
"""Above the launcher's planner and model (10), for every process outside the graph: their messages, not their
CPU, are what is tested."""
RCLPY_PEER = REPO / "tests" / "ros2_secure_peer.py"
STRANGER = REPO / "tests" / "secure_stranger.py"


def keystore(*args: str) -> None:
    cmd = [sys.executable, "-m", "swarm_infiltration.cli", "keystore", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr


def secured(env: dict[str, str], root: Path | None, enclave: str | None) -> dict[str, str]:
    """``env`` with rcl's security variables for ``enclave`` of the keystore at ``root`` (None: none)."""
    env = {k: v for k, v in env.items() if not k.startswith("ROS_SECURITY_")}
    if root is not None:
        env.update(
            ROS_SECURITY_ENABLE="true",
            ROS_SECURITY_STRATEGY="Enforce",
            ROS_SECURITY_KEYSTORE=str(root),
            ROS_SECURITY_ENCLAVE_OVERRIDE=enclave,
        )
    return env


def popen(cmd: list[str], env: dict[str, str], niceness: int = 0) -> subprocess.Popen:
    """``cmd`` started with ``env``; ``niceness``: a stranger's, so that its CPU (on a 2-core machine) does not
    delay the episode's nodes, whose outcome must not depend on anything but their messages."""
    return subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=lambda: os.nice(niceness)
    )


def finished(proc: subprocess.Popen, timeout: float = 120) -> dict:
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, err[-3000:]
    return json.loads(out.strip().splitlines()[-1])


def admitted_nothing_foreign(summary: dict) -> list[str]:
    """The counters of the summary's nodes that show a message from outside the graph (none in a plain
    episode without faults either)."""
    nodes = {"model": summary["model"], "planner": summary["planner_status"], "simulator": summary["simulator_status"]}
    return [
        f"{node}.{key}={value}"
        for node, values in nodes.items()
        for key, value in values.items()
        if (key.startswith("dropped.") or key in ("commands_dropped", "status_dropped")) and float(value) != 0
    ]


def test_a_secure_episode_is_heard_only_in_its_keystore_and_nothing_from_outside_gets_in(
    workspace, node_env, domain_id, tmp_path, secure_pythonpath
):
    ours, theirs = tmp_path / "ours", tmp_path / "theirs"
    for root in (ours, theirs):
        keystore("create", str(root), "--domain-id", str(domain_id))
        keystore("enclave", str(root), "/listener", "--subscribe", "/swarm/state", "--node", "listener")
    keystore("enclave", str(theirs), "/hostile", "--publish", "*", "--subscribe", "*", "--node", "stranger_hostile")
    keystore("enclave", str(theirs), "/talker", "--publish", "/attacker/cmd_accel", "--node", "talker")
    env = {**node_env, "PYTHONPATH": secure_pythonpath}
    cli = [sys.executable, "-m", "swarm_infiltration.cli", "run", *EPISODE, "--domain-id", str(domain_id), "--json"]
    cli += ["--keystore", str(ours)]

    # the episode with rclpy listeners: in our keystore, without security, and with another CA's identity
    heard_episode = popen(cli, env)
    ros = {**workspace, "ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    ros["RMW_IMPLEMENTATION"] = "rmw_cyclonedds_cpp"
    listen = [sys.executable, str(RCLPY_PEER), "listen", "/swarm/state", "14", "swarm_msgs/msg/WorldState"]
    listeners = {
        "ours": popen(listen, secured(ros, ours, "/listener"), STRANGER_NICENESS),
        "plain": popen(listen, secured(ros, None, None), STRANGER_NICENESS),
        "other CA": popen(listen, secured(ros, theirs, "/listener"), STRANGER_NICENESS),
    }
    alone = finished(heard_episode)
    heard = {name: finished(proc) for name, proc in listeners.items()}
    assert heard["ours"].get("swarm_msgs/msg/WorldState", 0) > 200, heard
    assert heard["plain"] == {} and heard["other CA"] == {}, heard

    # the same episode with hostile peers: without security, and another CA's identity allowed everything by
    # that CA; rclpy nodes commanding (plain and another CA's); and an enclave of our keystore whose
    # permissions lack /attacker/cmd_accel trying to command
    episode = popen(cli, env)
    hostile = [sys.executable, str(STRANGER), "hostile", "15", "10"]
    strangers = {
        "plain": popen(hostile, secured(env, None, None), STRANGER_NICENESS),
        "other CA": popen(hostile, secured(env, theirs, "/hostile"), STRANGER_NICENESS),
    }
    command = [sys.executable, str(STRANGER), "command", "5"]
    commander = popen(command, secured(env, ours, "/swarm_model"), STRANGER_NICENESS)
    talk = [sys.executable, str(RCLPY_PEER), "talk", "/attacker/cmd_accel", "14", "geometry_msgs/msg/AccelStamped"]
    talkers = [popen(talk, secured(ros, None, None), STRANGER_NICENESS)]
    talkers.append(popen(talk, secured(ros, theirs, "/talker"), STRANGER_NICENESS))
    summary = finished(episode)
    for proc in talkers:
        finished(proc)
    sent = {name: finished(proc) for name, proc in strangers.items()}
    refused = finished(commander)
    assert all(s["sent"] > 5000 for s in sent.values()), sent  # 30 rounds a second of every malformed kind
    assert "NOT_ALLOWED_BY_SECURITY" in refused.get("refused", ""), refused  # the writer is refused
    for run in (alone, summary):
        assert admitted_nothing_foreign(run) == [], run
        assert run["ticks"] > 1000 and int(run["simulator_status"]["commands_received"]) > 1000, run
    late = [run["simulator_status"]["command_latency_ticks_max"] for run in (summary, alone)]
    assert (summary["outcome"], summary["ticks"]) == (alone["outcome"], alone["ticks"]), (summary, alone, late)


def test_a_secure_episode_records_and_its_recording_replays_secure_to_the_keystore_only(
    workspace, node_env, domain_id, tmp_path, secure_pythonpath
):
    from swarm_infiltration.recording.bag import read_recording
    from swarm_infiltration.security.policy import COMMANDS

    ours = tmp_path / "ours"
    keystore("create", str(ours), "--domain-id", str(domain_id))
    keystore("enclave", str(ours), "/listener", "--subscribe", "/swarm/state", "--node", "listener")
    env = {**node_env, "PYTHONPATH": secure_pythonpath}
    bag = tmp_path / "secure.mcap"
    cli = [sys.executable, "-m", "swarm_infiltration.cli"]
    run = [*cli, "run", *EPISODE[:-1], "10", "--domain-id", str(domain_id), "--keystore", str(ours), "--json"]
    summary = finished(popen([*run, "--record", str(bag)], env))
    recording = read_recording(bag)
    states = recording.messages["/swarm/state"]
    assert len(states) >= summary["ticks"] and "/attacker/cmd_accel" in recording.types, summary

    replay = popen(
        [*cli, "replay", str(bag), "--rate", "2", "--domain-id", str(domain_id), "--keystore", str(ours)], env
    )
    ros = {**workspace, "ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    ros["RMW_IMPLEMENTATION"] = "rmw_cyclonedds_cpp"
    listen = [sys.executable, str(RCLPY_PEER), "listen", "/swarm/state", "7", "swarm_msgs/msg/WorldState"]
    listeners = {
        "ours": popen(listen, secured(ros, ours, "/listener")),
        "plain": popen(listen, secured(ros, None, None)),
    }
    out, err = replay.communicate(timeout=120)
    kept = sum(len(items) for topic, items in recording.messages.items() if topic not in COMMANDS)
    assert replay.returncode == 0 and f"replayed {kept} messages" in out, (out, err)
    assert "a secure replay leaves out /attacker/cmd_accel" in err, err
    heard = {name: finished(proc) for name, proc in listeners.items()}
    assert heard["ours"].get("swarm_msgs/msg/WorldState", 0) > 100 and heard["plain"] == {}, heard
