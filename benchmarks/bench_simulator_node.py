"""The simulator node in real time: 240 defenders at 60 Hz for 60 s of sim time, as a separate process, with
subscribers to /swarm/state and /swarm/defender_poses in this process (what arrives on the wire, taken as
raw CDR so that this process's decoding does not slow it: messages received against those published, the
largest gaps between arrivals and the latency from the source timestamp). Reports the achieved tick rate and
overruns from the node's
final /diagnostics, and tick jitter (lateness of each tick against its absolute deadline): the p50 of the
last 10 s, the worst p99 of any 10 s window and the largest over the whole run (from every /diagnostics
message), next to the same node with 0 defenders (the cost of the runtime alone) measured in the same run.
An idle witness process on every CPU (stall_witness.py) runs beside the node: overruns in a second of the run
in which the witness also woke late are the machine's stalls, the rest are the node's own.

    python benchmarks/bench_simulator_node.py [--seconds 60] [--defenders 240] [--rate-hz 60]
"""

from __future__ import annotations

import argparse
import itertools
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from stall_witness import Stall, start_witnesses, stop_witnesses

from swarm_msgs_py.diagnostics import values_of
from swarm_msgs_py.runtime import QOS_DEFAULT, QOS_RELIABLE_LATEST, Context, Node, message_type, spin_once
from swarm_msgs_py.runtime.discovery import discovery_from_env
from swarm_msgs_py.runtime.security import enforced

WorldState = message_type("swarm_msgs/msg/WorldState")
PoseArray = message_type("geometry_msgs/msg/PoseArray")
POSE_RATE_HZ = 30.0
"""The simulator's ``pose_rate_hz`` (its default)."""
DiagnosticArray = message_type("diagnostic_msgs/msg/DiagnosticArray")


def run(defenders: int, args: argparse.Namespace, keystore: Path | None = None) -> dict[str, str]:
    """The node's final diagnostics and what arrived; with a ``keystore``, the node runs in its /simulator
    enclave under Enforce and this process listens in /recorder's."""
    env = enforced(os.environ, keystore)
    ctx = Context(
        args=["--ros-args", "--enclave", "/recorder"] if keystore else [], discovery=discovery_from_env(), env=env
    )
    node = Node("bench_listener", context=ctx)
    diags: list = []  # (time.monotonic() of receipt, message)
    arrivals: dict[str, list[float]] = {"state": [], "poses": []}  # time.monotonic() of each receipt
    latencies: dict[str, list[int]] = {"state": [], "poses": []}  # receipt against the source timestamp, ns

    def arrived(topic: str) -> Callable[[bytes, int], None]:
        def on_sample(data: bytes, source_ns: int) -> None:  # raw: what arrives, not our decoding of it
            arrivals[topic].append(time.monotonic())
            latencies[topic].append(time.time_ns() - source_ns)

        return on_sample

    node.create_subscription(WorldState, "/swarm/state", arrived("state"), QOS_RELIABLE_LATEST, raw=True)
    node.create_subscription(PoseArray, "/swarm/defender_poses", arrived("poses"), QOS_DEFAULT, raw=True)
    node.create_subscription(
        DiagnosticArray, "/diagnostics", lambda m: diags.append((time.monotonic(), m)), QOS_DEFAULT
    )
    exe = Path(sys.executable).parent / "swarm-sim"
    started = time.monotonic()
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
            *(["--enclave", "/simulator"] if keystore else []),
        ],
        env=env,
    )
    wall_s = args.seconds * 60 / args.rate_hz + 60  # the run, with a minute to spare for start-up and linger
    witnesses = start_witnesses(wall_s, 8.0)
    deadline = time.monotonic() + wall_s
    while sim.poll() is None and time.monotonic() < deadline:
        spin_once(node, timeout_sec=0.05)
    sim.wait(timeout=10)
    for _ in range(20):
        spin_once(node, timeout_sec=0.05)
    ctx.shutdown()
    stalls = stop_witnesses(witnesses)
    every = [(t, values_of(d)) for t, d in diags]
    every = [(t, v) for t, v in every if "jitter_ms_p99" in v]
    own, stalled = own_overruns([(started, {"overruns": "0"}), *every], stalls)
    every = [v for _, v in every]
    final = every[-1]
    final["jitter_ms_p99"] = str(max(float(v["jitter_ms_p99"]) for v in every))
    final["jitter_ms_max"] = str(max(float(v["jitter_ms_max"]) for v in every))
    for topic, times in arrivals.items():
        gaps = np.diff(times) * 1e3 if len(times) > 1 else np.zeros(1)
        final[f"{topic}_received"] = str(len(times))
        final[f"{topic}_gap_ms_p99"] = f"{np.percentile(gaps, 99):.3f}"
        final[f"{topic}_gap_ms_max"] = f"{gaps.max():.3f}"
        final[f"{topic}_latency_ms_p99"] = f"{np.percentile(latencies[topic], 99) / 1e6 if times else 0.0:.3f}"
    final["first_state_s"] = f"{arrivals['state'][0] - started:.3f}" if arrivals["state"] else "nan"
    final["state_latency_ms_p50"] = f"{np.percentile(latencies['state'], 50) / 1e6 if latencies['state'] else 0.0:.3f}"
    final["own_overruns"] = str(own)
    final["machine_stalls"] = str(len(stalled))
    final["machine_stall_ms_max"] = str(max((x.ms for x in stalled), default=0.0))
    return final


def own_overruns(diags: list[tuple[float, dict[str, str]]], stalls: list[Stall]) -> tuple[int, list[Stall]]:
    """Overruns counted between two /diagnostics (one per second) with no witness stall between them (with
    0.1 s to spare for delivery), and the witness stalls during the run."""
    own = 0
    for (t0, v0), (t1, v1) in itertools.pairwise(diags):
        new = int(v1["overruns"]) - int(v0["overruns"])
        if new and not any(t0 - 0.1 <= s.end and s.start <= t1 for s in stalls):
            own += new
    during = [s for s in stalls if diags and diags[0][0] - 1.0 <= s.end and s.start <= diags[-1][0]]
    return own, during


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
        f"{'overruns':>8} | {'own overruns':>12} | {'machine stalls':>14} | {'longest stall ms':>16} | "
        f"{'tick cost p99 ms':>16} | {'p99 ratio':>9}"
    )
    print("-" * 164)
    base = float(rows[0]["jitter_ms_p99"])
    for n, v in rows.items():
        print(
            f"{n:>9} | {float(v['rate_hz_achieved']):>8.3f} | {float(v['jitter_ms_p50']):>13.3f} | "
            f"{float(v['jitter_ms_p99']):>17.3f} | {float(v['jitter_ms_max']):>7.3f} | {v['overruns']:>8} | "
            f"{v['own_overruns']:>12} | {v['machine_stalls']:>14} | {float(v['machine_stall_ms_max']):>16.1f} | "
            f"{float(v['tick_cost_ms_p99']):>16.3f} | {float(v['jitter_ms_p99']) / base:>8.2f}x"
        )
    published = {"state": args.seconds * args.rate_hz, "poses": args.seconds * POSE_RATE_HZ}
    print(f"\non the wire (received in this process; published: one state a tick, poses at {POSE_RATE_HZ:g} Hz)")
    print(
        f"{'defenders':>9} | {'topic':>5} | {'received':>8} | {'published':>9} | {'gap p99 ms':>10} | "
        f"{'gap max ms':>10} | {'latency p99 ms':>14}"
    )
    for n, v in rows.items():
        for topic, count in published.items():
            print(
                f"{n:>9} | {topic:>5} | {v[f'{topic}_received']:>8} | {count:>9.0f} | "
                f"{float(v[f'{topic}_gap_ms_p99']):>10.3f} | {float(v[f'{topic}_gap_ms_max']):>10.3f} | "
                f"{float(v[f'{topic}_latency_ms_p99']):>14.3f}"
            )


if __name__ == "__main__":
    main()
