"""One DSS learning iteration (n = 20 simulations of e = 20 ticks per learned parameter, batched in one kernel
call) at 60, 120 and 240 defenders for DSS-1 and DSS-3, against running the same simulations one after
another in the same run.

    python benchmarks/bench_dss_iteration.py [--iterations 30]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from swarm_models.dss import VARIANTS, ParameterLearner
from swarm_sim.scenario import load_scenario
from swarm_sim.world import reset, simulate_swarm, step


def measure(scenario, learned: tuple[str, ...], decay: float, n: int, iterations: int) -> dict[str, float]:
    """Median ms of one batched iteration and of the same simulations one by one."""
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

    params = np.tile(learner.params().as_array(), (len(learned) * learner.simulations, 1))

    def one_by_one():
        for p in params:
            simulate_swarm(old.defender_pos, old.defender_vel, old.waypoint_index, wps, p, learner.horizon)

    timings = {}
    for name, fn in (("batched", batched), ("one_by_one", one_by_one)):
        fn()
        samples = []
        for _ in range(iterations):
            t0 = time.perf_counter()
            fn()
            samples.append(time.perf_counter() - t0)
        timings[name] = np.median(samples) * 1e3
    return timings


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=30)
    args = parser.parse_args()
    scenario = load_scenario("medium")
    print(f"{'variant':>7} | {'defenders':>9} | {'iteration p50 ms':>16} | {'one-by-one p50 ms':>17} | {'ratio':>6}")
    print("-" * 70)
    for variant, (learned, decay) in VARIANTS.items():
        for n in (60, 120, 240):
            timings = measure(scenario, learned, decay, n, args.iterations)
            print(
                f"{variant:>7} | {n:>9} | {timings['batched']:>16.1f} | {timings['one_by_one']:>17.1f} | "
                f"{timings['one_by_one'] / timings['batched']:>5.1f}x"
            )


if __name__ == "__main__":
    main()
