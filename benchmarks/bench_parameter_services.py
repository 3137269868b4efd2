"""Parameter services and the defenders' PoseArray against the simulator's clock (issue 20): one simulator
process (240 defenders, 60 Hz), first left alone, then polled by a client in this process that calls
``/simulator/get_parameters`` (rcl_interfaces/srv/GetParameters, framed as rmw_cyclonedds_cpp frames it, as
``ros2 param get`` does) back to back. Reports per phase the round trip (p50 / p99 / max), the simulator's tick
jitter p99 and overruns (its /diagnostics over the phase's last 10 s), and the rate at which
/swarm/defender_poses (asked for at 30 Hz) arrived; the ratio is the polled phase's jitter p99 over the
baseline's, measured in the same run.

    python benchmarks/bench_parameter_services.py [--phase-s 20] [--defenders 240]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from swarm_msgs_py.diagnostics import values_of
from swarm_msgs_py.runtime import QOS_DEFAULT, Context, Node, message_type, spin_once
from swarm_msgs_py.runtime.discovery import discovery_from_env
from swarm_msgs_py.runtime.services import Client

DiagnosticArray = message_type("diagnostic_msgs/msg/DiagnosticArray")
PoseArray = message_type("geometry_msgs/msg/PoseArray")


def phase(node: Node, seconds: float, client: Client | None, inbox: dict) -> dict[str, float]:
    """One phase: spin (and call, with a client) for ``seconds``; what the simulator and the client saw."""
    inbox["poses"], inbox["diag"] = 0, None
    overruns_before = int(inbox["last"]["overruns"]) if inbox["last"] else 0
    round_trips: list[float] = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if client is not None:
            t0 = time.perf_counter()
            reply = client.call(timeout_s=2.0, names=["defenders", "rate_hz"])
            if reply is not None:
                round_trips.append((time.perf_counter() - t0) * 1e3)
        spin_once(node, timeout_sec=0.0 if client is not None else 0.05)
    diag = inbox["last"]
    ms = np.array(round_trips) if round_trips else np.array([np.nan])
    return {
        "calls": len(round_trips),
        "rt_p50": float(np.median(ms)),
        "rt_p99": float(np.percentile(ms, 99)),
        "rt_max": float(ms.max()),
        "jitter_p99": float(diag["jitter_ms_p99"]),
        "overruns": int(diag["overruns"]) - overruns_before,
        "poses_hz": inbox["poses"] / seconds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--phase-s", type=float, default=20.0, help="seconds per phase (at least 10)")
    parser.add_argument("--defenders", type=int, default=240)
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", "79")
    ctx = Context(args=[], discovery=discovery_from_env())
    node = Node("bench_parameters", context=ctx)
    inbox: dict = {"poses": 0, "last": None}

    def on_diag(msg) -> None:
        values = values_of(msg)
        if "jitter_ms_p99" in values:
            inbox["last"] = values

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, QOS_DEFAULT)

    def on_poses(_msg) -> None:
        inbox["poses"] += 1

    node.create_subscription(PoseArray, "/swarm/defender_poses", on_poses, 10)
    client = Client(node, "rcl_interfaces/srv/GetParameters", "/simulator/get_parameters")
    exe = Path(sys.executable).parent / "swarm-sim"
    total_s = 3 * args.phase_s + 30
    sim = subprocess.Popen(
        [str(exe), "--ros-args", "-p", f"defenders:={args.defenders}", "-p", f"time_limit_s:={total_s}"]
    )
    try:
        deadline = time.monotonic() + 60
        while (not client.service_is_ready() or inbox["last"] is None) and time.monotonic() < deadline:
            spin_once(node, timeout_sec=0.05)
        phase(node, 5.0, None, inbox)  # settle
        rows = {"alone": phase(node, args.phase_s, None, inbox), "polled": phase(node, args.phase_s, client, inbox)}
    finally:
        sim.terminate()
        sim.wait(timeout=20)
        ctx.shutdown()
    print(f"simulator, {args.defenders} defenders at 60 Hz; /simulator/get_parameters polled back to back")
    print(
        f"{'phase':>6} | {'calls':>6} | {'round trip p50 ms':>17} | {'p99 ms':>7} | {'max ms':>7} | "
        f"{'tick jitter p99 ms':>18} | {'overruns':>8} | {'poses Hz':>8} | {'jitter ratio':>12}"
    )
    print("-" * 112)
    base = rows["alone"]["jitter_p99"]
    for name, r in rows.items():
        print(
            f"{name:>6} | {r['calls']:>6} | {r['rt_p50']:>17.2f} | {r['rt_p99']:>7.2f} | {r['rt_max']:>7.2f} | "
            f"{r['jitter_p99']:>18.3f} | {r['overruns']:>8} | {r['poses_hz']:>8.1f} | {r['jitter_p99'] / base:>11.2f}x"
        )


if __name__ == "__main__":
    main()
