"""The simulator's work between ticks (ARCHITECTURE.md section 6): poses, markers, diagnostics and garbage
collection, each at its own rate and only when it fits before the next tick's deadline, so that none delays a
tick. Pure: the node passes its clock and the deadline.

A job runs when it is due and twice its remembered cost still fits before the deadline. Each skip for lack of
slack ages the remembered cost by ``aging``, so one slow run (a full collection, a first encoding, a stall of the
machine) only delays the job until a normal tick's slack admits it again, instead of starving it for the rest of
the episode: at 1000 defenders a single 148-ms encoding of the poses (bench_scaling.py's worst call of 100) once
stopped /swarm/defender_poses after 40 messages of 900 (docs/scaling.md)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass
class IdleJob:
    """One job: its rate (read at every call, as a parameter may change it; <= 0: off) and what it runs."""

    rate_hz: Callable[[], float]
    run: Callable[[], object]
    due_ns: int = 0
    cost_ns: int = 0


@dataclass
class IdleWork:
    jobs: dict[str, IdleJob]
    aging: float = 0.9
    skipped_: dict[str, int] = field(default_factory=dict)
    """Skips for lack of slack, per job."""

    def run(self, clock: Callable[[], int], deadline_ns: int) -> list[str]:
        """Run every due job that fits before ``deadline_ns`` on ``clock`` (ns), in order; the names of those run."""
        ran = []
        for name, job in self.jobs.items():
            rate, now = job.rate_hz(), clock()
            if rate <= 0 or now < job.due_ns:
                continue
            if deadline_ns - now < 2 * job.cost_ns:
                job.cost_ns = int(job.cost_ns * self.aging)
                self.skipped_[name] = self.skipped_.get(name, 0) + 1
                continue  # not enough slack left in this tick: try after the next one
            job.run()
            job.cost_ns = clock() - now
            job.due_ns = max(job.due_ns + int(1e9 / rate), now)
            ran.append(name)
        return ran
