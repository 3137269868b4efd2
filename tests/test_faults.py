"""Faults in running episodes, as real processes on DDS: a hostile peer publishing malformed and out-of-episode
messages of every type the nodes take in, a node killed with SIGKILL, with and without ``--respawn``, a planner
stopped with SIGSTOP for 3 s (the world keeps its rate, the planner goes on from the newest state), and a live
view killed with SIGKILL (reported; the episode goes on and succeeds)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarm_infiltration.faults.hostile import HUGE, KINDS, HostilePeer
from swarm_msgs_py.convert import AccelStamped, WorldState, stamp_ns
from swarm_msgs_py.runtime import QOS_RELIABLE_LATEST, Node, spin_once
from swarm_sim.scenario import stamp_tick

from conftest import spin_until, swarm_processes

pytestmark = pytest.mark.slow
CLI = str(Path(sys.executable).parent / "swarm-infiltration")


def launch(args: list[str], env: dict[str, str]) -> subprocess.Popen:
    return subprocess.Popen(
        [CLI, "run", *args, "--json"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def deciding(context, args: list[str], env: dict[str, str]) -> tuple[subprocess.Popen, list]:
    """A naive episode on easy (20 defenders, 120 Hz) started with ``args``, once its planner is deciding;
    the commands seen so far and from now on."""
    proc = launch(["--planner", "naive", "--scenario", "easy", "--defenders", "20", "--rate-hz", "120", *args], env)
    commands: list = []
    node = Node("watcher", context=context)
    node.create_subscription(AccelStamped, "/attacker/cmd_accel", commands.append, QOS_RELIABLE_LATEST)
    assert spin_until(context, lambda: len(commands) > 30, timeout=120)
    return proc, commands


def test_a_hostile_peer_on_the_domain_is_dropped_and_counted_and_the_episode_ends(context, node_env, domain_id):
    proc = launch(
        ["--planner", "dss1_cem", "--scenario", "easy", "--defenders", "20", "--rate-hz", "120"]
        + ["--time-limit-s", "25", "--domain-id", str(domain_id)],
        node_env,
    )
    node = Node("hostile", context=context)
    peer = HostilePeer(node, huge_every=30)
    deadline, due = time.monotonic() + 240, 0.0
    while proc.poll() is None and time.monotonic() < deadline:
        spin_once(node, timeout_sec=0.002)
        if time.monotonic() >= due:  # 30 rounds a second: 780 messages, a new one every 1.3 ms
            due = time.monotonic() + 1 / 30
            peer.publish_round()
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    summary = json.loads(out)
    assert summary["outcome"] in ("reached", "captured", "timeout") and summary["ticks"] > 1000
    topics = {topic for topic, _ in (*KINDS.values(), *HUGE.values())}
    assert peer.rounds > 300 and set(peer.sent) == set(KINDS) | set(HUGE) | {f"{t}_bad_utf8" for t in topics}
    model, planner, sim = summary["model"], summary["planner_status"], summary["simulator_status"]
    causes = ("stamp", "not_newer", "tick_jump", "swarm_size", "non_finite", "lengths", "too_large")
    for cause in causes:  # the model reads every state (a deep queue); the planner only the newest of each take
        assert int(model.get(f"dropped.state.{cause}", 0)) > 0, (cause, json.dumps(model))
    dropped = {k.removeprefix("dropped.state."): int(v) for k, v in planner.items() if k.startswith("dropped.state.")}
    assert set(dropped) <= set(causes) and sum(dropped.values()) > 100
    for cause in ("stamp", "no_state", "non_finite", "lengths", "invalid", "too_large"):
        assert int(planner[f"dropped.model.{cause}"]) > 0, cause
    assert int(planner["status_dropped"]) > 0 and int(model["cycles"]) > 50 and int(planner["decisions"]) > 100
    for status in (model, planner, sim):  # the frame_ids that are not UTF-8
        assert int(status["dropped.undecodable"]) > 10
    assert int(sim["commands_dropped"]) > 100 and int(sim["commands_received"]) > 100
    assert float(summary["decisions_per_s"]) > 0  # the forged diagnostics hid only the keys they forged


@pytest.mark.parametrize("respawn", [True, False], ids=["respawn", "no respawn"])
def test_a_planner_killed_with_sigkill(context, node_env, domain_id, tmp_path, respawn):
    args = ["--time-limit-s", "60", "--domain-id", str(domain_id), "--log-dir", str(tmp_path)]
    proc, commands = deciding(context, args + (["--respawn"] if respawn else []), node_env)
    (planner,) = swarm_processes(domain_id, b"attacker_planner.planner_node")
    os.kill(planner, signal.SIGKILL)
    before = len(commands)
    assert spin_until(context, lambda: proc.poll() is not None, timeout=180)
    out, err = proc.communicate(timeout=60)
    summary = json.loads(out)
    assert summary["outcome"] in ("reached", "captured", "timeout")
    assert summary["node_failures"][0]["node"] == "planner"
    assert summary["node_failures"][0]["exit"] == "was killed by SIGKILL"
    if respawn:  # the respawned planner drives the attacker again
        assert proc.returncode == 0 and summary["respawns"] == {"planner": 1} and len(commands) - before > 30
        assert "node 'planner' was killed by SIGKILL; respawned (1 of 5)" in err
    else:  # without commands the attacker coasts: the episode still ends, and fails
        assert proc.returncode == 1 and len(commands) - before <= 2
        assert "node 'planner' was killed by SIGKILL and was not respawned; the episode ended:" in err
    assert swarm_processes(domain_id) == []


def test_a_planner_stopped_with_sigstop_recovers_while_the_world_keeps_its_rate(context, node_env, domain_id, tmp_path):
    args = ["--time-limit-s", "60", "--domain-id", str(domain_id), "--log-dir", str(tmp_path)]
    proc, commands = deciding(context, args, node_env)
    states: list = []
    context.nodes[0].create_subscription(
        WorldState, "/swarm/state", lambda m: states.append(m.tick), QOS_RELIABLE_LATEST
    )
    assert spin_until(context, lambda: len(states) > 10, timeout=60)
    (planner,) = swarm_processes(domain_id, b"attacker_planner.planner_node")
    os.kill(planner, signal.SIGSTOP)
    stopped, first = time.monotonic(), states[-1]
    spin_until(context, lambda: False, timeout=3.0)  # spinning: the states of the stopped span arrive
    last, before = states[-1], len(commands)
    os.kill(planner, signal.SIGCONT)
    resumed = time.monotonic()
    assert last - first >= 0.9 * 120 * (resumed - stopped - 0.2)  # the simulator kept its 120 Hz
    assert spin_until(context, lambda: len(commands) - before > 30, timeout=30)
    assert stamp_tick(stamp_ns(commands[-1].header)) > last  # decided on states after the stop, not the backlog
    out, err = proc.communicate(timeout=180)
    summary = json.loads(out)
    assert proc.returncode == 0, err
    assert summary["outcome"] in ("reached", "captured", "timeout") and summary["node_failures"] == []
    assert swarm_processes(domain_id) == []


def test_a_live_view_killed_with_sigkill_is_reported_and_the_episode_goes_on(context, node_env, domain_id, tmp_path):
    args = ["--live", "--live-port", "0", "--time-limit-s", "30", "--domain-id", str(domain_id)]
    proc, _ = deciding(context, args + ["--log-dir", str(tmp_path)], node_env)
    (view,) = swarm_processes(domain_id, b"swarm_infiltration.view.live")
    os.kill(view, signal.SIGKILL)
    out, err = proc.communicate(timeout=180)
    summary = json.loads(out)
    assert proc.returncode == 0 and summary["outcome"] in ("reached", "captured", "timeout")
    assert summary["node_failures"] == [] and "node 'live' was killed by SIGKILL; the episode goes on" in err
    assert swarm_processes(domain_id) == []
