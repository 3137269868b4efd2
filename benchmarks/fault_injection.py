"""Fault injection (issue 17): real-time episodes (``swarm-infiltration run --respawn --record``) with one fault
each, and broken files into the CLI. Per fault: what was injected, whether the episode still ended with an
outcome, the nodes that died unexpectedly (a node killed on purpose and respawned is not one), respawns, the
simulator's rate, overruns and tick jitter p99 (its diagnostics, whole episode), its worst tick jitter from
the fault on (the largest of the maxima over the last 10 s that its /diagnostics report each second, sent
from then on), the messages the model, planner and simulator dropped by cause, and
the simulator's states missing from the recording: inside the recorded span (gaps) and after its last
recorded state (for a killed recorder: its unflushed last chunk and everything after its death). The
baseline is the same episode without a fault, run first in the same process; the ratio column is the
fault's worst jitter over the baseline's.

Faults: a hostile peer publishing 30 rounds a second of malformed and out-of-episode messages of every type
the nodes take in (:mod:`swarm_infiltration.faults.hostile`); SIGKILL of the model, the planner and the recorder at a
random time after the observation phase; SIGSTOP of the planner and of the model for ``--stop-s`` seconds,
then SIGCONT; one busy process per core beside the episode (lowest priority is *not* asked for). Files:
zero-length, random-byte, MCAP-magic-then-random and cut recordings into ``report`` and ``replay``, and
zero-length and random-byte scenario files into ``run`` (each must exit 2 with one line, or, for a cut
recording, be read up to its last complete chunk).

    python benchmarks/fault_injection.py [--planner dss1_cem] [--scenario medium] [--defenders 60] [--seed 0]
        [--faults baseline hostile kill_model kill_planner kill_recorder stop_planner stop_model cpu_hog files]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from swarm_infiltration.faults.hostile import HostilePeer
from swarm_msgs_py.convert import EpisodeStatus
from swarm_msgs_py.diagnostics import DiagnosticArray, values_of
from swarm_msgs_py.runtime import QOS_DEFAULT, QOS_LATCHED, Context, Node, spin_once
from swarm_msgs_py.runtime.discovery import DiscoveryConfig

CLI = str(Path(sys.executable).parent / "swarm-infiltration")
MODULES = {
    "model": b"swarm_models.model_node",
    "planner": b"attacker_planner.planner_node",
    "recorder": b"swarm_infiltration.recording.recorder",
}
FAULTS = ("baseline", "hostile", "kill_model", "kill_planner", "kill_recorder", "stop_planner", "stop_model", "cpu_hog")


def node_pid(domain: int, mark: bytes) -> int | None:
    """The pid of the episode's node whose command line holds ``mark`` (None if there is none)."""
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                environ = (entry / "environ").read_bytes()
                cmdline = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            if f"ROS_DOMAIN_ID={domain}".encode() in environ and mark in cmdline and b"-m" in cmdline:
                return int(entry.name)
    return None


def _hog() -> None:
    while True:
        pass


class Injector:
    """Watches the episode's status and applies one fault once the attacker acts."""

    def __init__(self, fault: str, domain: int, rng: np.random.Generator, stop_s: float) -> None:
        self.fault, self.domain, self.stop_s = fault, domain, stop_s
        self.ctx = Context(args=[], discovery=DiscoveryConfig(domain, "LOCALHOST", ()))
        self.node = Node("fault_injection", context=self.ctx)
        self.phase = EpisodeStatus.PHASE_OBSERVING
        self.node.create_subscription(EpisodeStatus, "/episode/status", self.on_status, QOS_LATCHED.with_depth(50))
        self.node.create_subscription(
            DiagnosticArray, "/diagnostics", self.on_diagnostics, QOS_DEFAULT.with_depth(50), sent_at=True
        )
        self.simulator: list[tuple[float, dict[str, str]]] = []  # (sent at, s; the simulator's diagnostics)
        self.injected_at: float | None = None
        self.peer = HostilePeer(self.node, huge_every=30) if fault == "hostile" else None
        self.delay_s = float(rng.uniform(0.5, 5.0))
        self.running_since: float | None = None
        self.next_round = 0.0
        self.stopped: tuple[int, float] | None = None  # (pid, when to send SIGCONT)
        self.done = False
        self.injected = 0
        self.hogs: list[multiprocessing.Process] = []

    def on_diagnostics(self, msg: Any, sent_ns: int) -> None:
        """The simulator's diagnostics with the time it sent them (its clock, not this process's arrival)."""
        if msg.status and msg.status[0].hardware_id == "simulator":
            self.simulator.append((sent_ns / 1e9, values_of(msg)))

    def worst_jitter_ms(self) -> float:
        """The simulator's worst tick jitter (ms) reported from the fault on."""
        since = self.injected_at if self.injected_at is not None else 0.0  # time.time(), as the writers stamp
        return max(
            (float(v["jitter_ms_max"]) for t, v in self.simulator if t >= since and "jitter_ms_max" in v),
            default=float("nan"),
        )

    def on_status(self, msg: Any) -> None:
        if msg.phase in (EpisodeStatus.PHASE_OBSERVING, EpisodeStatus.PHASE_RUNNING):
            self.phase = msg.phase

    def step(self, now: float) -> None:
        spin_once(self.node, timeout_sec=0.005)
        if self.fault in ("hostile", "cpu_hog", "baseline") and self.injected_at is None:
            self.injected_at = time.time()  # these last the whole episode
        if self.peer is not None:
            if now >= self.next_round and self.peer.publish_round():
                self.next_round = now + 1 / 30
                self.injected = sum(self.peer.sent.values())
            return
        if self.fault == "cpu_hog" and not self.hogs:
            self.hogs = [multiprocessing.Process(target=_hog, daemon=True) for _ in range(os.cpu_count() or 1)]
            for hog in self.hogs:
                hog.start()
            self.injected = len(self.hogs)
        if self.phase == EpisodeStatus.PHASE_RUNNING and self.running_since is None:
            self.running_since = now
        if self.stopped is not None and now >= self.stopped[1]:
            os.kill(self.stopped[0], signal.SIGCONT)
            self.stopped = None
        if self.done or self.running_since is None or now - self.running_since < self.delay_s:
            return
        action, node = self.fault.split("_", 1) if "_" in self.fault else ("", "")
        pid = node_pid(self.domain, MODULES.get(node, b"\0"))
        if action in ("kill", "stop") and pid is not None:
            self.injected_at = time.time()
            if action == "kill":
                os.kill(pid, signal.SIGKILL)
            else:
                os.kill(pid, signal.SIGSTOP)
                self.stopped = (pid, now + self.stop_s)
            self.injected = 1
        self.done = True

    def close(self) -> None:
        for hog in self.hogs:
            hog.terminate()
        self.ctx.shutdown()


def episode(fault: str, args: argparse.Namespace, domain: int, folder: Path) -> dict[str, Any]:
    record = folder / f"{fault}.mcap"
    cmd = [CLI, "run", "--planner", args.planner, "--scenario", args.scenario, "--defenders", str(args.defenders)]
    cmd += ["--seed", str(args.seed), "--domain-id", str(domain), "--record", str(record), "--json", "--respawn"]
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    injector = Injector(fault, domain, np.random.default_rng(args.seed), args.stop_s)
    started = time.monotonic()
    with (folder / f"{fault}.err").open("w") as err:
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=err, text=True)
        try:
            while proc.poll() is None:
                injector.step(time.monotonic())
        finally:
            injector.close()
        out = proc.stdout.read()
    summary = json.loads(out) if out.strip() else {}
    sim = summary.get("simulator_status", {})
    respawned = [f["node"] for f in summary.get("node_failures", []) if f.get("respawned")]
    unexpected = [
        f["node"]
        for f in summary.get("node_failures", [])
        if not (fault.startswith("kill") and f["node"] == fault.removeprefix("kill_"))
    ]
    report = subprocess.run([CLI, "report", str(record), "--json"], capture_output=True, text=True, timeout=300)
    states = json.loads(report.stdout)["states"] if report.returncode == 0 else None
    dropped = {
        f"{node}.{key.removeprefix('dropped.')}": int(value)
        for node, status in (("model", summary.get("model", {})), ("planner", summary.get("planner_status", {})))
        for key, value in status.items()
        if key.startswith("dropped.")
    }
    dropped["simulator.commands"] = int(sim.get("commands_dropped", 0))
    return {
        "fault": fault,
        "injected": injector.injected,
        "exit": proc.returncode,
        "outcome": summary.get("outcome"),
        "ticks": summary.get("ticks"),
        "unexpected_deaths": unexpected,
        "respawned": respawned,
        "rate_hz": float(sim.get("rate_hz_achieved", "nan")),
        "jitter_ms_p99": float(sim.get("jitter_ms_p99", "nan")),
        "overruns": int(sim.get("overruns", -1)),
        "decisions_per_s": summary.get("decisions_per_s"),
        "report_readable": report.returncode == 0,
        "states_gaps": states["last_tick"] - states["first_tick"] + 1 - states["count"] if states else None,
        "states_after": summary["ticks"] - states["last_tick"] if states and "ticks" in summary else None,
        "dropped": dropped,
        "worst_jitter_ms": injector.worst_jitter_ms(),
        "wall_s": time.monotonic() - started,
        "stderr_tail": (folder / f"{fault}.err").read_text().strip().splitlines()[-1:],
    }


def broken_files(folder: Path, rng: np.random.Generator, whole: Path | None) -> list[dict[str, Any]]:
    """Broken recordings into report and replay, broken scenario files into run: exit status and lines."""
    cases: list[tuple[str, str, bytes]] = [
        ("report", "zero-length.mcap", b""),
        ("report", "random.mcap", rng.bytes(4096)),
        ("report", "magic-random.mcap", b"\x89MCAP0\r\n" + rng.bytes(4096)),
        ("replay", "zero-length.mcap", b""),
        ("replay", "random.mcap", rng.bytes(4096)),
        ("run", "zero-length.yaml", b""),
        ("run", "random.yaml", rng.bytes(512)),
    ]
    if whole is not None and whole.exists():
        data = whole.read_bytes()
        cases += [("report", f"cut-{k}.mcap", data[: len(data) * k // 10]) for k in range(1, 10)]
    rows = []
    for command, name, content in cases:
        path = folder / name
        path.write_bytes(content)
        argv = [CLI, command, str(path)] if command != "run" else [CLI, "run", "--scenario", str(path)]
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=300)
        lines = proc.stderr.strip().splitlines()
        rows.append(
            {
                "command": command,
                "file": name,
                "exit": proc.returncode,
                "stderr_lines": len(lines),
                "traceback": "Traceback" in proc.stderr,
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--planner", default="dss1_cem")
    parser.add_argument("--scenario", default="medium")
    parser.add_argument("--defenders", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--stop-s", type=float, default=3.0, help="seconds a stopped node stays stopped (3)")
    parser.add_argument("--faults", nargs="+", choices=[*FAULTS, "files"], default=[*FAULTS, "files"])
    parser.add_argument("--domain-id", type=int, default=77)
    parser.add_argument("--json", type=Path, help="also write the rows to this file")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="fault-injection-"))
    rows = []
    print(
        f"{'fault':>14} | {'injected':>8} | {'exit':>4} | {'outcome':>8} | {'died':>5} | {'respawned':>9} | "
        f"{'rate Hz':>7} | {'jitter p99':>10} | {'worst ms':>8} | {'overruns':>8} | "
        f"{'gaps':>4} | {'after':>5} | ratio"
    )
    print("-" * 130)
    base = None
    for fault in (f for f in args.faults if f != "files"):
        r = episode(fault, args, args.domain_id, folder)
        rows.append(r)
        base = base or r
        print(
            f"{fault:>14} | {r['injected']:>8} | {r['exit']:>4} | {r['outcome']!s:>8} | "
            f"{','.join(r['unexpected_deaths']) or '-':>5} | {','.join(r['respawned']) or '-':>9} | "
            f"{r['rate_hz']:>7.3f} | {r['jitter_ms_p99']:>10.3f} | "
            f"{r['worst_jitter_ms']:>8.2f} | {r['overruns']:>8} | {r['states_gaps']!s:>4} | {r['states_after']!s:>5} | "
            f"{r['worst_jitter_ms'] / base['worst_jitter_ms']:.2f}x",
            flush=True,
        )
    print()
    for r in rows:
        if r["dropped"]:
            causes = ", ".join(f"{k} {v}" for k, v in sorted(r["dropped"].items()) if v)
            print(f"{r['fault']:>14} dropped: {causes or 'nothing'}")
    if "files" in args.faults:
        whole = folder / "baseline.mcap"
        files = broken_files(folder, np.random.default_rng(args.seed), whole)
        rows += files
        print()
        print(f"{'command':>8} | {'file':>18} | exit | stderr lines | traceback")
        for f in files:
            print(f"{f['command']:>8} | {f['file']:>18} | {f['exit']:>4} | {f['stderr_lines']:>12} | {f['traceback']}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
