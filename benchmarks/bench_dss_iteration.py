"""One DSS learning iteration (n = 20 simulations of e = 20 ticks per learned parameter, batched in one kernel
call) at 60, 120 and 240 defenders for DSS-1 and DSS-3, against running the same candidate simulations one
after another in the same run; on one thread and on every core (numba threads over the batch's worlds).

    python benchmarks/bench_dss_iteration.py [--iterations 30]
"""

from __future__ import annotations

import argparse
import os

import numba
import numpy as np
from timing import median_ms

from swarm_models.dss import VARIANTS, ParameterLearner
from swarm_sim.scenario import load_scenario
from swarm_sim.world import reset, simulate_swarm, step


def measure(scenario, learned: tuple[str, ...], decay: float, n: int, iterations: int, threads: int):
    """Median ms of one batched iteration and of the same kind of candidate batch simulated one by one."""
    world = reset(scenario, n, np.random.default_rng(n), 0.0)
    history = {}
    for _ in range(1100):
        history[world.tick] = world
        world = step(world, np.zeros(2), scenario, 10**9)
    learner = ParameterLearner(learned, np.random.default_rng(0), decay)
    old = history[world.tick - 20]
    wps = scenario.waypoint_array

    def batched():
        learner.iterate(old.defender_pos, old.defender_vel, world.defender_pos, wps, old.waypoint_index)

    def one_by_one():
        _, batch = learner.candidates()
        for p in batch:
            simulate_swarm(
                old.defender_pos, old.defender_vel, old.waypoint_index, wps, p, learner.horizon, every=learner.horizon
            )

    numba.set_num_threads(threads)
    return median_ms(batched, iterations), median_ms(one_by_one, iterations)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=30)
    args = parser.parse_args()
    scenario = load_scenario("medium")
    cores = numba.config.NUMBA_NUM_THREADS
    print(f"numba threads available: {cores} (os.cpu_count() = {os.cpu_count()})")
    print(
        f"{'variant':>7} | {'defenders':>9} | {'threads':>7} | {'iteration p50 ms':>16} | "
        f"{'one-by-one p50 ms':>17} | ratio"
    )
    print("-" * 80)
    for variant, (learned, decay) in VARIANTS.items():
        for n in (60, 120, 240):
            for threads in sorted({1, cores}):
                batched, single = measure(scenario, learned, decay, n, args.iterations, threads)
                print(
                    f"{variant:>7} | {n:>9} | {threads:>7} | {batched:>16.1f} | {single:>17.1f} | "
                    f"{single / batched:>4.1f}x"
                )


if __name__ == "__main__":
    main()
