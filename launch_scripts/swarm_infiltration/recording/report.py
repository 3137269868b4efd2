"""``swarm-infiltration report``: the outcome, tick timing, planner decisions and command latency, HAS ellipse
coverage and DSS parameter errors of a recording, as text, JSON or a picture of the run."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from swarm_infiltration.recording.bag import Recording, RecordingError, read_recording
from swarm_models.outputs import estimate_of
from swarm_models.quality import dss_errors, has_coverage
from swarm_msgs_py.convert import (
    EpisodeStatus,
    stamp_ns,
    unpack_ellipse_forecast,
)
from swarm_msgs_py.diagnostics import values_of
from swarm_sim.params import BoidsParams
from swarm_sim.scenario import scenario_from_dict, stamp_tick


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
        from swarm_infiltration.recording.render import render  # matplotlib: a second to import, only for --png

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
