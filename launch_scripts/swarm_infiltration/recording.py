"""Reading recordings back: ``replay`` republishes one with its original timing, ``report`` measures it.

A recording that is missing, not MCAP, or truncated (a recorder killed before it wrote its summary) gets a
one-line error or warning, never a traceback: a truncated file is read up to its last complete chunk. A
message that cannot be decoded, or that a node would not admit (:mod:`swarm_sim.admission`), is skipped and
counted per topic (``skipped``).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import struct
import subprocess
import sys
import time
from collections import Counter, defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from swarm_infiltration.launcher import exit_description
from swarm_infiltration.live import live_warning
from swarm_infiltration.recorder import METADATA_NAME
from swarm_models.outputs import estimate_of
from swarm_models.quality import dss_errors, has_coverage
from swarm_msgs_py.convert import (
    EpisodeStatus,
    MalformedMessageError,
    WorldArrays,
    stamp_ns,
    unpack_ellipse_forecast,
)
from swarm_msgs_py.diagnostics import values_of
from swarm_msgs_py.runtime import Context, Node, message_type
from swarm_msgs_py.runtime.discovery import discovery_from_env
from swarm_msgs_py.topics import BY_NAME
from swarm_sim.admission import Episode
from swarm_sim.params import BoidsParams
from swarm_sim.scenario import scenario_from_dict, stamp_tick

MCAP_MAGIC = b"\x89MCAP0\r\n"

_CUT_OFF = (McapError, EOFError, ValueError, AssertionError, OSError, struct.error)
"""What the mcap reader raises on a file that ends early (OSError: too short to seek back from its end)."""


class RecordingError(ValueError):
    """A file that cannot be read as a recording (one line, for the user)."""


@dataclass
class Recording:
    """Messages by topic as (log_time_ns, publish_time_ns, cdr bytes), the schema names and the metadata."""

    path: Path
    messages: dict[str, list[tuple[int, int, bytes]]] = field(default_factory=lambda: defaultdict(list))
    types: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, str] = field(default_factory=dict)
    truncated: bool = False
    skipped: Counter[str] = field(default_factory=Counter)

    def _decode(self, topic: str) -> list[tuple[int, int, Any]]:
        """The topic's messages as (log time, publish time, message); undecodable ones skipped and counted."""
        if topic not in self.types:
            return []
        cls, out = message_type(self.types[topic]), []
        for log, pub, data in self.messages[topic]:
            try:
                out.append((log, pub, cls.deserialize(data, has_header=True)))
            except Exception:  # any CDR the type cannot hold: the decoder's error types are not specified
                self.skipped[topic] += 1
        return out

    def decoded(self, topic: str) -> list[tuple[int, Any]]:
        """The topic's messages as (log time, message); undecodable ones are skipped and counted."""
        return [(log, msg) for log, _pub, msg in self._decode(topic)]

    def read(self, topic: str, unpack: Callable[[Any], Any]) -> list[tuple[int, Any]]:
        """The topic's messages through ``unpack``; those it rejects as malformed are skipped and counted."""
        out = []
        for log, msg in self.decoded(topic):
            try:
                out.append((log, unpack(msg)))
            except MalformedMessageError:
                self.skipped[topic] += 1
        return out

    @cached_property
    def world_states(self) -> list[tuple[int, WorldArrays]]:
        """The states of /swarm/state that a node of the episode would admit, as (log time, arrays)."""
        episode, worlds = Episode(), []
        for log, pub, msg in self._decode("/swarm/state"):
            world = episode.admit_state(msg, pub / 1e9)
            if world is not None:
                worlds.append((log, world))
        self.skipped["/swarm/state"] += sum(episode.dropped.values())
        return worlds

    def config(self) -> dict[str, Any]:
        return json.loads(self.metadata.get("config", "{}"))


def _complete_records(stream: Any, rec: Recording) -> list[tuple[Any, Any, Any]]:
    """The messages of a file without a summary, record by record, up to the first incomplete record."""
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    out = []
    try:
        for record in StreamReader(stream, skip_magic=False).records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message) and record.channel_id in channels:
                channel = channels[record.channel_id]
                out.append((schemas[channel.schema_id], channel, record))
            elif isinstance(record, Metadata) and record.name == METADATA_NAME:
                rec.metadata = dict(record.metadata)
    except _CUT_OFF:
        pass  # the cut-off tail
    return sorted(out, key=lambda item: item[2].log_time)


def read_recording(path: str) -> Recording:
    file = Path(path)
    if not file.is_file():
        raise RecordingError(f"{path!r}: no such file")
    with file.open("rb") as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise RecordingError(f"{path!r} is not an MCAP file")
        stream.seek(0)
        rec = Recording(file)
        try:
            reader = make_reader(stream)
            reader.get_summary()
            records = list(reader.iter_messages(log_time_order=True))
            rec.metadata = next((m.metadata for m in reader.iter_metadata() if m.name == METADATA_NAME), {})
        except _CUT_OFF:
            stream.seek(0)
            rec.truncated = True
            records = _complete_records(stream, rec)
    for schema, channel, message in records:
        rec.types[channel.topic] = schema.name
        rec.messages[channel.topic].append((message.log_time, message.publish_time, message.data))
    if not records:
        raise RecordingError(f"{path!r} holds no complete message")
    return rec


# replay ---------------------------------------------------------------------------------------------------------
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


def replay_command(args: argparse.Namespace) -> int:
    try:
        rec = read_recording(args.file)
        if args.topics:
            unknown = sorted(set(args.topics) - set(rec.types))
            if unknown:
                raise RecordingError(
                    f"--topics {unknown[0]!r} is not in the recording; it has {', '.join(sorted(rec.types))}"
                )
            rec.types = {t: rec.types[t] for t in args.topics}
            rec.messages = defaultdict(list, {t: rec.messages[t] for t in args.topics})
        if args.domain_id is not None:
            os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
        context = Context(args=[], discovery=discovery_from_env())
    except (RecordingError, ValueError) as exc:
        print(f"swarm-infiltration replay: error: {exc}", file=sys.stderr)
        return 2
    if rec.truncated:
        print(
            f"swarm-infiltration replay: warning: {args.file!r} is truncated; replaying its complete chunks",
            file=sys.stderr,
        )
    signal.signal(signal.SIGINT, lambda *_: context.request_stop())
    signal.signal(signal.SIGTERM, lambda *_: context.request_stop())
    viewer = _start_live_view(args) if args.live else None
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


def _start_live_view(args: argparse.Namespace) -> subprocess.Popen:
    """``swarm-foxglove`` on the replay's domain (its log goes to this process's stderr)."""
    live_warning("swarm-infiltration replay", args)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    cmd = [sys.executable, "-m", "swarm_infiltration.live", "--ros-args"]
    cmd += ["-p", f"host:={json.dumps(args.live_host)}", "-p", f"port:={args.live_port}"]
    return subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL)


# report ---------------------------------------------------------------------------------------------------------
def _percentiles(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    arr = np.asarray(values, dtype=np.float64)
    return {"p50": float(np.median(arr)), "p95": float(np.percentile(arr, 95)), "max": float(arr.max())}


def report(rec: Recording) -> dict[str, Any]:
    cfg = rec.config()
    statuses = [m for _, m in rec.decoded("/episode/status")]
    final = next((s for s in reversed(statuses) if s.outcome), None)
    worlds = rec.world_states
    if final is not None:  # what a peer publishes after the episode's end is not of the episode
        worlds = [(log, w) for log, w in worlds if w.tick <= final.tick]
    states = {w.tick: w.defender_pos for _, w in worlds}
    intervals = np.diff([log for log, _ in worlds]) / 1e6 if len(worlds) > 1 else np.array([])
    period_ms = 1000.0 / float(cfg.get("rate_hz", 60.0))
    # command latency: ticks between the state a command was computed from and the newest state at its arrival
    latencies, state_idx = [], 0
    commands = rec.decoded("/attacker/cmd_accel")
    for log, cmd in commands:
        while state_idx + 1 < len(worlds) and worlds[state_idx + 1][0] <= log:
            state_idx += 1
        if worlds and worlds[state_idx][0] <= log:
            latencies.append(worlds[state_idx][1].tick - stamp_tick(stamp_ns(cmd.header)))
    # decisions/s over the acting phase: the commands that hold the attacker still while models observe are
    # not decisions
    acting_from = min((s.tick for s in statuses if s.phase == EpisodeStatus.PHASE_RUNNING), default=0)
    acting = [log for log, cmd in commands if stamp_tick(stamp_ns(cmd.header)) >= acting_from]
    span_s = (acting[-1] - acting[0]) / 1e9 if len(acting) > 1 else 0.0
    diagnostics: dict[str, dict[str, str]] = {}
    for _, d in rec.decoded("/diagnostics"):
        if d.status:
            diagnostics[d.status[0].hardware_id] = values_of(d)
    out: dict[str, Any] = {
        "file": str(rec.path),
        "truncated": rec.truncated,
        "outcome": final.outcome if final else None,
        "ticks": final.tick if final else (worlds[-1][1].tick if worlds else None),
        "time_to_target_s": final.elapsed_s if final and final.outcome == "reached" else None,
        "config": {k: cfg.get(k) for k in ("planner", "scenario", "defenders", "seed", "rate_hz")},
        "configured": bool(cfg),
        "defenders_seen": len(worlds[0][1].defender_pos) if worlds else None,
        "states": {"count": len(worlds), "first_tick": worlds[0][1].tick, "last_tick": worlds[-1][1].tick}
        if worlds
        else None,
        "tick_interval_ms": _percentiles(intervals.tolist()),
        "tick_jitter_ms_p99": float(np.percentile(np.abs(intervals - period_ms), 99)) if len(intervals) else None,
        "simulator": diagnostics.get("simulator", {}),
        "decisions_per_s": (len(acting) - 1) / span_s if span_s > 0 else None,
        "command_latency_ticks": _percentiles(latencies),
        "messages": {topic: len(items) for topic, items in rec.messages.items()},
    }
    forecasts = [f for _, f in rec.read("/swarm_model/ellipses", unpack_ellipse_forecast)]
    if forecasts:
        out["has_coverage"] = has_coverage(states, forecasts)
    estimates = [m for _, m in rec.read("/swarm_model/estimate", _consistent_estimate)]
    if estimates:
        truth = (
            scenario_from_dict(cfg["scenario_definition"], "recording metadata").boids
            if "scenario_definition" in cfg
            else BoidsParams()
        )
        out["dss_errors"] = dss_errors(estimates, truth)
    out["skipped"] = dict(rec.skipped)
    return out


def _consistent_estimate(msg: Any) -> Any:
    estimate_of(msg)
    return msg


def report_command(args: argparse.Namespace) -> int:
    try:
        rec = read_recording(args.file)
    except RecordingError as exc:
        print(f"swarm-infiltration report: error: {exc}", file=sys.stderr)
        return 2
    if args.png:
        out = Path(args.png)
        if not out.resolve().parent.is_dir():
            print(f"swarm-infiltration report: error: --png {args.png!r}: folder does not exist", file=sys.stderr)
            return 2
    result = report(rec)
    if args.png:
        from swarm_infiltration.render import render  # matplotlib: a second to import, only for --png

        render(rec, result, Path(args.png))
        result["png"] = args.png
    if args.json:
        print(json.dumps(result))
    else:
        print(format_report(result))
    return 0


def format_report(r: dict[str, Any]) -> str:
    outcome = f"{r['outcome']} at tick {r['ticks']}" if r["outcome"] else f"no outcome (last tick {r['ticks']})"
    lines = [
        f"{r['file']}{' (truncated)' if r['truncated'] else ''}: {outcome}"
        + (f", time to target {r['time_to_target_s']:.2f} s" if r["time_to_target_s"] else "")
    ]
    cfg = r["config"]
    if r["configured"]:
        lines.append(
            f"planner {cfg['planner']}, scenario {cfg['scenario']}, {cfg['defenders']} defenders, seed {cfg['seed']}"
        )
    else:
        lines.append(
            f"no episode configuration in the file (not written by swarm-record); "
            f"{r['defenders_seen']} defenders in /swarm/state"
        )
    sim = r["simulator"]
    if sim:
        lines.append(
            f"simulator: {float(sim.get('rate_hz_achieved', 0)):.3f} Hz, tick jitter p99 "
            f"{float(sim.get('jitter_ms_p99', 0)):.3f} ms, {sim.get('overruns', '?')} overruns"
        )
    if r["tick_interval_ms"]:
        lines.append(
            f"states arrived at the recorder every {r['tick_interval_ms']['p50']:.3f} ms (p50), "
            f"arrival jitter p99 {r['tick_jitter_ms_p99']:.3f} ms"
        )
    if r["decisions_per_s"]:
        lat = r["command_latency_ticks"]
        lines.append(
            f"planner {r['decisions_per_s']:.1f} decisions/s, command latency p50 {lat['p50']:.0f} "
            f"p95 {lat['p95']:.0f} ticks"
        )
    if "has_coverage" in r:
        c = r["has_coverage"]
        lines.append(
            "HAS coverage: observed min {:.2f} mean {:.2f}; predicted 1 s {}, 5 s {}, 13 s {}".format(
                c["observed_min"],
                c["observed_mean"],
                *(
                    f"{c[k]:.2f}" if c[k] is not None else "-"
                    for k in ("predicted_1s_mean", "predicted_5s_mean", "predicted_13s_mean")
                ),
            )
        )
    if "dss_errors" in r:
        for name, v in r["dss_errors"].items():
            if isinstance(v, dict):
                lines.append(
                    f"DSS {name}: {v['final']:.2f} (true {v['true']:g}), normalised squared error "
                    f"{v['nse_first']:.4f} -> {v['nse_final']:.4f}"
                )
    if r["skipped"]:
        lines.append(
            "skipped (undecodable or not of this episode): "
            + ", ".join(f"{n} on {topic}" for topic, n in sorted(r["skipped"].items()))
        )
    return "\n".join(lines)
