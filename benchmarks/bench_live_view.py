"""What seeing a run costs (issue 18): the simulator's tick jitter p99, overruns and rate in real-time episodes
(``swarm-infiltration run``) without the live view, with ``--live`` and nobody watching, and with ``--live``
and a Foxglove client subscribed to every channel (a WebSocket client speaking the Foxglove protocol, reading
as fast as it can); then the frames per second of ``render`` on the recorded baseline episode, to GIF and,
where ffmpeg is installed, to MP4, and how many of the baseline's states the recorder wrote.

The modes run in turn, ``--repeats`` times each (interleaved, so that a noisy minute hits them all alike);
the ratio column is each mode's median jitter p99 over the baseline's, measured in the same run.

    python benchmarks/bench_live_view.py [--planner dss1_cem] [--scenario medium] [--defenders 240]
        [--time-limit-s 45] [--repeats 2]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import websockets

from swarm_infiltration.recording.animate import render_animation
from swarm_infiltration.recording.bag import read_recording

CLI = str(Path(sys.executable).parent / "swarm-infiltration")
MODES = ("no view", "--live, no client", "--live, client on all")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def watch(port: int, stop: threading.Event, counts: dict[str, int]) -> None:
    """A Foxglove client subscribed to every channel, counting the message frames and bytes it reads."""
    while not stop.is_set():
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], max_size=None)
            break
        except OSError:
            await asyncio.sleep(0.3)
    else:
        return
    async with ws:
        while not stop.is_set():
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.5)
            except TimeoutError:
                continue
            except websockets.ConnectionClosed:
                return
            if isinstance(frame, str):
                op = json.loads(frame)
                if op["op"] == "advertise":
                    subs = [{"id": c["id"], "channelId": c["id"]} for c in op["channels"]]
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            else:
                counts["frames"] += 1
                counts["bytes"] += len(frame)


def episode(mode: str, args: argparse.Namespace, domain: int, record: Path | None) -> dict[str, Any]:
    cmd = [CLI, "run", "--planner", args.planner, "--scenario", args.scenario, "--defenders", str(args.defenders)]
    cmd += ["--seed", str(args.seed), "--time-limit-s", str(args.time_limit_s), "--domain-id", str(domain), "--json"]
    if record is not None:
        cmd += ["--record", str(record)]
    port = free_port()
    if mode != MODES[0]:
        cmd += ["--live", "--live-port", str(port)]
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    counts = {"frames": 0, "bytes": 0}
    stop = threading.Event()
    client = threading.Thread(target=lambda: asyncio.run(watch(port, stop, counts)), daemon=True)
    if mode == MODES[2]:
        client.start()
    started = time.monotonic()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=args.time_limit_s * 4 + 120)
    stop.set()
    if client.is_alive():
        client.join(timeout=5)
    summary = json.loads(proc.stdout.strip().splitlines()[-1]) if proc.stdout.strip() else {}
    return {
        "mode": mode,
        "exit": proc.returncode,
        "outcome": summary.get("outcome"),
        "jitter_ms_p99": summary.get("tick_jitter_ms_p99"),
        "overruns": summary.get("tick_overruns"),
        "rate_hz": summary.get("tick_rate_hz"),
        "client_frames": counts["frames"],
        "client_mb": counts["bytes"] / 1e6,
        "wall_s": time.monotonic() - started,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--planner", default="dss1_cem")
    parser.add_argument("--scenario", default="medium")
    parser.add_argument("--defenders", type=int, default=240)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit-s", type=float, default=45.0)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench-live-"))
    record = folder / "baseline.mcap"
    rows = []
    for r in range(args.repeats):
        for k, mode in enumerate(MODES):
            rows.append(episode(mode, args, 60 + 3 * r + k, record if (r, k) == (0, 0) else None))
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    base = float(np.median([row["jitter_ms_p99"] for row in rows if row["mode"] == MODES[0]]))
    print(
        f"{args.planner}, {args.scenario}, {args.defenders} defenders, {args.time_limit_s:g} s limit, "
        f"{args.repeats} episodes per mode"
    )
    print(
        f"{'mode':>22} | jitter p99 ms (each) | median | ratio | overruns (each) | rate Hz (each) | client frames, MB"
    )
    for mode in MODES:
        mine = [row for row in rows if row["mode"] == mode]
        jitter = [row["jitter_ms_p99"] for row in mine]
        median = float(np.median(jitter))
        print(
            f"{mode:>22} | {' '.join(f'{j:.2f}' for j in jitter):>20} | {median:6.2f} | {median / base:5.2f} | "
            f"{' '.join(str(int(row['overruns'])) for row in mine):>15} | "
            f"{' '.join(format(row['rate_hz'], '.2f') for row in mine):>14} | "
            f"{' '.join(str(row['client_frames']) + ' (' + format(row['client_mb'], '.0f') + ')' for row in mine)}"
        )
    rec = read_recording(str(record))
    ticks = rec.world_states[-1][1].tick - rec.world_states[0][1].tick
    recorded = {state.tick for _, state in rec.world_states}
    print(
        f"\nthe recorder in the first baseline episode: {len(recorded)} of the {ticks + 1} states from tick "
        f"{rec.world_states[0][1].tick} to {rec.world_states[-1][1].tick} ({ticks + 1 - len(recorded)} missing)"
    )
    print(f"\nrender of the first baseline episode ({ticks / 60:.1f} s of sim time, {args.defenders} defenders):")
    print(f"{'output':>24} | frames | frames/s drawn and written")
    outputs = [("run.gif", {"fps": 15.0, "speed": 2.0, "width": 480}), ("run.mp4", {"fps": 30.0, "speed": 2.0})]
    for name, options in outputs:
        ffmpeg = shutil.which("ffmpeg")
        if name.endswith(".mp4") and ffmpeg is None:
            print(f"{name:>24} | ffmpeg not installed")
            continue
        result = render_animation(rec, folder / name, ffmpeg=ffmpeg, **options)
        label = f"{name} {options['fps']:g} fps x{options['speed']:g}"
        print(f"{label:>24} | {result['frames']:>6} | {result['frames_per_s']:.0f}")


if __name__ == "__main__":
    main()
