"""Machine stall witness: one idle process pinned to each CPU wakes every millisecond and reports every wake-up
that comes later than a threshold. Such a stall is the machine's (a virtual machine whose vCPUs the host
stops, interrupts, another process), not the code under test, since the witness does nothing else. Run it alone
to see whether a machine can hold a real-time rate at all; ``bench_simulator_node.py`` runs it beside the node.

    python benchmarks/stall_witness.py [--seconds 120] [--threshold-ms 8]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass


@dataclass(frozen=True)
class Stall:
    """A wake-up of the witness on ``cpu`` due by ``start`` that came at ``end`` (time.monotonic seconds)."""

    cpu: int
    start: float
    end: float

    @property
    def ms(self) -> float:
        return (self.end - self.start) * 1e3


def watch(cpu: int, seconds: float, threshold_ms: float) -> None:
    """Sleep 1 ms at a time on ``cpu`` for ``seconds``, printing each late wake-up as a JSON line at once."""
    os.sched_setaffinity(0, {cpu})
    threshold = threshold_ms / 1e3
    start = previous = time.monotonic()
    while previous - start < seconds:
        time.sleep(0.001)
        now = time.monotonic()
        if now - previous - 0.001 > threshold:
            print(json.dumps([cpu, previous + 0.001, now]), flush=True)
        previous = now


def start_witnesses(seconds: float, threshold_ms: float) -> list[subprocess.Popen]:
    """One witness process per CPU this process may run on."""
    return [
        subprocess.Popen(
            [
                sys.executable,
                __file__,
                "--cpu",
                str(cpu),
                "--seconds",
                str(seconds),
                "--threshold-ms",
                str(threshold_ms),
            ],
            stdout=subprocess.PIPE,
            text=True,
        )
        for cpu in sorted(os.sched_getaffinity(0))
    ]


def stop_witnesses(witnesses: list[subprocess.Popen]) -> list[Stall]:
    """End the witnesses and return every stall they saw, in time order."""
    stalls = []
    for proc in witnesses:
        proc.terminate()
        out, _ = proc.communicate(timeout=10)
        stalls += [Stall(*json.loads(line)) for line in out.splitlines()]
    return sorted(stalls, key=lambda s: s.start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=120.0)
    parser.add_argument("--threshold-ms", type=float, default=8.0)
    parser.add_argument("--cpu", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.cpu is not None:
        watch(args.cpu, args.seconds, args.threshold_ms)
        return
    witnesses = start_witnesses(args.seconds, args.threshold_ms)
    for proc in witnesses:
        proc.wait()
    stalls = stop_witnesses(witnesses)
    print(
        f"idle witness on each of {len(witnesses)} CPUs, {args.seconds:g} s, "
        f"wake-ups late by > {args.threshold_ms:g} ms"
    )
    print(f"{'cpu':>3} | {'stalls':>6} | {'longest ms':>10}")
    print("-" * 26)
    for cpu in sorted(os.sched_getaffinity(0)):
        mine = [s.ms for s in stalls if s.cpu == cpu]
        print(f"{cpu:>3} | {len(mine):>6} | {max(mine, default=0.0):>10.1f}")
    for s in stalls:
        print(f"cpu {s.cpu} stalled {s.ms:.1f} ms at monotonic {s.start:.3f} s")


if __name__ == "__main__":
    main()
