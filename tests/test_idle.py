"""The simulator's work between ticks (swarm_sim.idle): due jobs run only when they fit before the deadline,
and one slow run delays a job without starving it."""

from __future__ import annotations

import itertools

from swarm_sim.idle import IdleJob, IdleWork

MS = 1_000_000


class Clock:
    """A monotonic clock in ns that each job advances by its cost."""

    def __init__(self) -> None:
        self.now = 0

    def __call__(self) -> int:
        return self.now


def test_a_job_runs_at_its_rate_only_where_it_fits_and_one_slow_run_does_not_starve_it():
    clock, runs = Clock(), []
    costs = iter([2 * MS, 148 * MS] + [2 * MS] * 1000)  # the second run is one slow encoding

    def poses() -> None:
        runs.append(clock.now)
        clock.now += next(costs)

    work = IdleWork({"poses": IdleJob(lambda: 30.0, poses)})
    tick = 1_000_000_000 // 60
    for k in range(600):  # ten seconds of ticks, each job offered the slack up to the next tick
        clock.now = max(clock.now, k * tick)
        work.run(clock, (k + 1) * tick)
    # it ran at 30 Hz, paused after its slow run until the aged cost fitted a tick's slack again, and resumed
    assert len(runs) > 250
    gaps = [b - a for a, b in itertools.pairwise(runs)]
    assert max(gaps) < 1_000 * MS and work.skipped_["poses"] > 0
    assert sum(1 for t in runs if t > 5_000 * MS) >= 140  # still at its rate in the last five seconds


def test_a_job_that_is_off_or_not_due_does_not_run():
    clock, ran = Clock(), []
    work = IdleWork(
        {"off": IdleJob(lambda: 0.0, lambda: ran.append("off")), "due": IdleJob(lambda: 1.0, lambda: ran.append("due"))}
    )
    assert work.run(clock, 10 * MS) == ["due"]
    clock.now = 500 * MS
    assert work.run(clock, 510 * MS) == [] and ran == ["due"]
    clock.now = 1_000 * MS
    assert work.run(clock, 1_010 * MS) == ["due"]
