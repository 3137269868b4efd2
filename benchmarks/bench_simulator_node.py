"""The simulator node in real time: 240 defenders at 60 Hz for 60 s of sim time, as a separate process, with
a subscriber to /swarm/state in this process. Reports the achieved tick rate and overruns from the node's
final /diagnostics, and tick jitter (lateness of each tick against its absolute deadline): the p50 of the
last 10 s, the worst p99 of any 10 s window and the largest over the whole run (from every /diagnostics
message), next to the same node with 0 defenders (the cost of the runtime alone) measured in the same run.

    python benchmarks/bench_simulator_node.py [--seconds 60] [--defenders 240] [--rate-hz 60]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from swarm_msgs_py.diagnostics import values_of
from swarm_msgs_py.runtime import QOS_DEFAULT, QOS_RELIABLE_LATEST, Context, Node, message_type, spin_once
from swarm_msgs_py.runtime.discovery import discovery_from_env

WorldState = message_type("swarm_msgs/msg/WorldState")
DiagnosticArray = message_type("diagnostic_msgs/msg/DiagnosticArray")


def run(defenders: int, args: argparse.Namespace) -> dict[str, str]:
    ctx = Context(args=[], discovery=discovery_from_env())
    node = Node("bench_listener", context=ctx)
    diags: list = []
    states = [0]
    node.create_subscription(
        WorldState, "/swarm/state", lambda m: states.__setitem__(0, states[0] + 1), QOS_RELIABLE_LATEST
    )
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, QOS_DEFAULT)
    exe = Path(sys.executable).parent / "swarm-sim"
    sim = subprocess.Popen(
        [
            str(exe),
            "--ros-args",
            "-p",
            f"defenders:={defenders}",
            "-p",
            f"rate_hz:={args.rate_hz}",
            "-p",
            f"time_limit_s:={args.seconds}",
            "-p",
            "expected_subscribers:=1",
            "-p",
            "scenario:=medium",
        ]
    )
    deadline = time.monotonic() + args.seconds * 60 / args.rate_hz + 60
    while sim.poll() is None and time.monotonic() < deadline:
        spin_once(node, timeout_sec=0.05)
    sim.wait(timeout=10)
    for _ in range(20):
        spin_once(node, timeout_sec=0.05)
    ctx.shutdown()
    every = [values_of(d) for d in diags]
    every = [v for v in every if "jitter_ms_p99" in v]
    final = every[-1]
    final["jitter_ms_p99"] = str(max(float(v["jitter_ms_p99"]) for v in every))
    final["jitter_ms_max"] = str(max(float(v["jitter_ms_max"]) for v in every))
    final["states_received"] = str(states[0])
    return final


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--defenders", type=int, default=240)
    parser.add_argument("--rate-hz", type=float, default=60.0)
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", "78")
    rows = {n: run(n, args) for n in (args.defenders, 0)}
    print(f"simulator node, {args.rate_hz:g} Hz, {args.seconds:g} s of sim time, one subscriber in another process")
    print(
        f"{'defenders':>9} | {'rate Hz':>8} | {'jitter p50 ms':>13} | {'worst 10 s p99 ms':>17} | {'max ms':>7} | "
        f"{'overruns':>8} | {'tick cost p99 ms':>16} | {'p99 ratio':>9}"
    )
    print("-" * 112)
    base = float(rows[0]["jitter_ms_p99"])
    for n, v in rows.items():
        print(
            f"{n:>9} | {float(v['rate_hz_achieved']):>8.3f} | {float(v['jitter_ms_p50']):>13.3f} | "
            f"{float(v['jitter_ms_p99']):>17.3f} | {float(v['jitter_ms_max']):>7.3f} | {v['overruns']:>8} | "
            f"{float(v['tick_cost_ms_p99']):>16.3f} | {float(v['jitter_ms_p99']) / base:>8.2f}x"
        )


if __name__ == "__main__":
    main()
