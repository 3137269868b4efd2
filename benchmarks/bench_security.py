"""The cost of DDS Security (issue "A graph no stranger can join"), secure against plain in the same run on the
same binding (the secure mode's, cyclonedds 0.10.2 on Debian's libddsc; run this with it, e.g.
``PYTHONPATH=.secure-binding``):

- the simulator node alone (bench_simulator_node.run) at ``--defenders``: tick jitter p99 (the worst 10-s window),
  /swarm/state latency from the source timestamp (p50, p99) as received in this process, and the node's start-up
  time (its process started to its first /swarm/state here: imports, discovery and, secure, the handshakes);
- a whole real-time episode (``swarm-infiltration run``, hard, the default planner) at ``--defenders``: the
  planner's decisions per second, its cycle p50 and the simulator's jitter p99.

Each round runs plain then secure, the next secure then plain (``--rounds``); the table gives the median over
the rounds and secure / plain.

    PYTHONPATH=.secure-binding python benchmarks/bench_security.py [--seconds 30] [--episode-seconds 60]
        [--defenders 240] [--rounds 2] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from bench_simulator_node import run as run_simulator

from swarm_infiltration.security.keystore import create_graph_keystore
from swarm_msgs_py.runtime import UsageError
from swarm_msgs_py.runtime.security import plugins

DOMAINS = {"plain": 81, "secure": 82}
METRICS = {
    "simulator jitter p99, ms": ("simulator", "jitter_ms_p99"),
    "/swarm/state latency p50, ms": ("simulator", "state_latency_ms_p50"),
    "/swarm/state latency p99, ms": ("simulator", "state_latency_ms_p99"),
    "/swarm/state received": ("simulator", "state_received"),
    "simulator start-up, s": ("simulator", "first_state_s"),
    "episode: decisions/s": ("episode", "decisions_per_s"),
    "episode: plan cycle p50, ms": ("episode", "planner_cycle_ms_p50"),
    "episode: simulator jitter p99, ms": ("episode", "tick_jitter_ms_p99"),
}


def episode(args: argparse.Namespace, mode: str, keystore: Path) -> dict:
    cmd = [sys.executable, "-m", "swarm_infiltration.cli", "run", "--scenario", "hard"]
    cmd += ["--defenders", str(args.defenders), "--time-limit-s", str(args.episode_seconds), "--json"]
    cmd += ["--domain-id", str(DOMAINS[mode])] + (["--keystore", str(keystore)] if mode == "secure" else [])
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=args.episode_seconds * 3 + 120)
    if not proc.stdout.strip():
        raise SystemExit(f"bench_security: the {mode} episode failed: {proc.stderr.strip()[-500:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def measure(args: argparse.Namespace, mode: str, keystore: Path) -> dict[str, float]:
    os.environ["ROS_DOMAIN_ID"] = str(DOMAINS[mode])
    secure = keystore if mode == "secure" else None
    results = {"simulator": run_simulator(args.defenders, args, secure), "episode": episode(args, mode, keystore)}
    return {name: float(results[stage][key]) for name, (stage, key) in METRICS.items()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="sim time of the simulator's runs (30)")
    parser.add_argument("--episode-seconds", type=float, default=60.0, help="sim time of the episodes (60)")
    parser.add_argument("--defenders", type=int, default=240)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--json", type=Path, help="write the rows and the commit here")
    args = parser.parse_args()
    args.rate_hz = 60.0
    try:
        plugins()
    except UsageError as exc:
        print(f"bench_security: error: {exc}", file=sys.stderr)
        return 2
    keystore = Path(tempfile.mkdtemp(prefix="bench-security-")) / "ks"
    create_graph_keystore(keystore, DOMAINS["secure"])
    rows: dict[str, list[dict[str, float]]] = {"plain": [], "secure": []}
    for k in range(args.rounds):
        for mode in ("plain", "secure") if k % 2 == 0 else ("secure", "plain"):
            rows[mode].append(measure(args, mode, keystore))
    median = {mode: {m: float(np.median([r[m] for r in runs])) for m in METRICS} for mode, runs in rows.items()}
    print(
        f"DDS Security at {args.defenders} defenders ({args.seconds:g} s of sim time for the simulator alone, "
        f"{args.episode_seconds:g} s an episode), median of {args.rounds} rounds"
    )
    print(f"{'':36} | {'plain':>9} | {'secure':>9} | {'secure / plain':>14}")
    print("-" * 78)
    for name in METRICS:
        plain, secure = median["plain"][name], median["secure"][name]
        print(f"{name:36} | {plain:>9.3f} | {secure:>9.3f} | {secure / plain if plain else float('nan'):>13.2f}x")
    if args.json:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
        args.json.write_text(
            json.dumps(
                {"commit": commit, "args": vars(args) | {"json": str(args.json)}, "rows": rows, "median": median},
                indent=1,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
