"""``swarm-infiltration replay``: republish a recording with its original timing (optionally to the live view);
with ``--secure`` in the ``/replay`` enclave, which may republish everything but the attacker's commands."""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from collections import defaultdict

from swarm_infiltration.launch.launcher import ENCLAVES, exit_description
from swarm_infiltration.recording.bag import Recording, RecordingError, read_recording
from swarm_infiltration.security.commands import secure_keystore, secure_problem
from swarm_infiltration.security.keystore import KeystoreError
from swarm_infiltration.security.policy import COMMANDS
from swarm_infiltration.view.live import live_port_problem, live_warning
from swarm_msgs_py.runtime import Context, Node, UsageError, message_type
from swarm_msgs_py.runtime.discovery import discovery_from_env
from swarm_msgs_py.runtime.security import enforced
from swarm_msgs_py.topics import BY_NAME

REPLAY_ENCLAVE = "/replay"
LIVE_ENCLAVE = ENCLAVES["live"]
VIEWER_WAIT_S = 30.0
"""Seconds a replay with ``--live`` waits for the live view to subscribe before it starts."""


def replay(rec: Recording, rate: float, context: Context, viewers: int = 0) -> int:
    """Publish every message at its original log time (scaled by ``rate``), once ``viewers`` subscribers of
    /swarm/state are matched (at most :data:`VIEWER_WAIT_S`); return how many were sent."""
    node = Node("replay", context=context)
    pubs = {
        topic: node.create_publisher(
            message_type(kind), topic, BY_NAME[topic].qos if topic in BY_NAME else BY_NAME["/diagnostics"].qos
        )
        for topic, kind in rec.types.items()
    }
    events = sorted((log, topic, data) for topic, items in rec.messages.items() for log, _p, data in items)
    if not events:
        return 0
    time.sleep(1.0)  # let subscribers discover the replay's writers before the first message
    state = pubs.get("/swarm/state")
    deadline = time.monotonic() + VIEWER_WAIT_S
    while state is not None and state.get_subscription_count() < viewers and time.monotonic() < deadline:
        time.sleep(0.05)
    start_wall, start_log = time.monotonic_ns(), events[0][0]
    for log, topic, data in events:
        due = start_wall + int((log - start_log) / rate)
        delay = due - time.monotonic_ns()
        if delay > 0:
            time.sleep(delay / 1e9)
        pubs[topic].publish_raw(data)
        if context.stop_requested:
            break
    time.sleep(0.5)
    return len(events)


def _keep(rec: Recording, topics: list[str]) -> None:
    """Replay only ``topics`` of ``rec``."""
    rec.types = {t: rec.types[t] for t in topics}
    rec.messages = defaultdict(list, {t: rec.messages[t] for t in topics})


def replay_command(args: argparse.Namespace) -> int:
    problem = live_port_problem(args.live_host, args.live_port) if args.live else None
    if problem:
        print(f"swarm-infiltration replay: error: {problem}", file=sys.stderr)
        return 2
    try:
        rec = read_recording(args.file)
        if args.topics:
            unknown = sorted(set(args.topics) - set(rec.types))
            if unknown:
                raise RecordingError(
                    f"--topics {unknown[0]!r} is not in the recording; it has {', '.join(sorted(rec.types))}"
                )
            _keep(rec, args.topics)
        if args.domain_id is not None:
            os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
        discovery = discovery_from_env()
    except (RecordingError, ValueError) as exc:
        print(f"swarm-infiltration replay: error: {exc}", file=sys.stderr)
        return 2
    try:
        keystore = secure_keystore(args, discovery.domain_id, [REPLAY_ENCLAVE, LIVE_ENCLAVE])
    except (UsageError, KeystoreError) as exc:
        print(f"swarm-infiltration replay: error: {secure_problem(args, exc)}", file=sys.stderr)
        return 2
    env = enforced(os.environ, keystore)
    if keystore:
        commands = sorted(set(rec.types) & set(COMMANDS))
        if commands:  # the /replay enclave may not publish them (security.policy.GRAPH)
            print(f"swarm-infiltration replay: a secure replay leaves out {', '.join(commands)}", file=sys.stderr)
        _keep(rec, [t for t in rec.types if t not in COMMANDS])
    try:
        context = Context(
            args=["--ros-args", "--enclave", REPLAY_ENCLAVE],
            discovery=discovery,
            env=env,
        )
    except UsageError as exc:
        print(f"swarm-infiltration replay: error: {exc}", file=sys.stderr)
        return 2
    if rec.truncated:
        print(
            f"swarm-infiltration replay: warning: {args.file!r} is truncated; replaying its complete chunks",
            file=sys.stderr,
        )
    signal.signal(signal.SIGINT, lambda *_: context.request_stop())
    signal.signal(signal.SIGTERM, lambda *_: context.request_stop())
    viewer = _start_live_view(args, env, keystore is not None) if args.live else None
    try:
        sent = replay(rec, args.rate, context, viewers=int(viewer is not None))
    finally:
        context.shutdown()
        if viewer is not None:
            viewer.send_signal(signal.SIGINT)
            viewer.wait(timeout=10)
    if viewer is not None and viewer.returncode not in (0, -signal.SIGINT):
        print(f"swarm-infiltration replay: error: the live view {exit_description(viewer.returncode)}", file=sys.stderr)
        return 2 if viewer.returncode == 2 else 1
    print(f"replayed {sent} messages from {args.file}")
    return 0


def _start_live_view(args: argparse.Namespace, env: dict[str, str], secure: bool) -> subprocess.Popen:
    """``swarm-foxglove`` on the replay's domain with the replay's environment ``env`` (its log goes to this
    process's stderr), in its enclave when ``secure``."""
    live_warning("swarm-infiltration replay", args)
    env = {**env, "PYTHONUNBUFFERED": "1"}
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    cmd = [sys.executable, "-m", "swarm_infiltration.view.live", "--ros-args"]
    cmd += ["-p", f"host:={json.dumps(args.live_host)}", "-p", f"port:={args.live_port}"]
    if secure:
        cmd += ["--enclave", LIVE_ENCLAVE]
    return subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL)
