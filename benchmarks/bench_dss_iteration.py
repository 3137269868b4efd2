"""One DSS learning iteration (``DSSModel.iterate``: n = 20 simulations of e = 20 ticks per learned parameter,
batched in one kernel call, after the drive target's four simulations when DSS keeps to the paper's W~) at 60,
120 and 240 defenders for DSS-1 and DSS-3, with inferred and with centroid (W~) waypoints, against running the
same simulations one after another in the same run; on one thread and on every core (numba threads over the
batch's worlds).

    python benchmarks/bench_dss_iteration.py [--iterations 30]
"""

from __future__ import annotations

import argparse
import itertools
import os

import numba
import numpy as np
from timing import median_ms

from swarm_models.dss import VARIANTS, DSSModel
from swarm_sim.scenario import load_scenario
from swarm_sim.world import reset, simulate_swarm, step


def measure(scenario, variant: str, n: int, iterations: int, threads: int, inferred: bool):
    """Median ms of one batched iteration and of the same simulations run one by one."""
    world = reset(scenario, n, np.random.default_rng(n), 0.0)
    model = DSSModel(variant, infer_waypoints=inferred)
    for _ in range(1100):
        world = step(world, np.zeros(2), scenario, 10**9)
        model.observe(world.tick, world.defender_pos, world.defender_vel)
    model.iterate()
    start_tick, pos, vel, _ = model.states_[-1 - model.horizon]
    horizon = model.horizon

    def one_by_one():
        if inferred:
            index = model.tracker.index_at(start_tick)
            for p in model.learner.candidates()[1]:
                simulate_swarm(pos, vel, index, model.tracker.waypoints, p, horizon, every=horizon)
            return
        anchor = model.waypoints.waypoints_[model.waypoints.current(pos, vel)]
        params = model.learner.params().as_array()
        for point in model.target.candidates(anchor):
            simulate_swarm(pos, vel, 0, point[None], params, horizon, 0.0, horizon)
        _, batch = model.learner.candidates()
        for p in batch:
            simulate_swarm(pos, vel, 0, model.target.point_[None], p, horizon, every=horizon)

    numba.set_num_threads(threads)
    return median_ms(model.iterate, iterations), median_ms(one_by_one, iterations)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=30)
    args = parser.parse_args()
    scenario = load_scenario("medium")
    cores = numba.config.NUMBA_NUM_THREADS
    print(f"numba threads available: {cores} (os.cpu_count() = {os.cpu_count()})")
    print(
        f"{'waypoints':>9} | {'variant':>7} | {'defenders':>9} | {'threads':>7} | {'iteration p50 ms':>16} | "
        f"{'one-by-one p50 ms':>17} | ratio"
    )
    print("-" * 92)
    for waypoints, variant, n, threads in itertools.product(
        ("inferred", "centroid"), VARIANTS, (60, 120, 240), sorted({1, cores})
    ):
        batched, single = measure(scenario, variant, n, args.iterations, threads, waypoints == "inferred")
        print(
            f"{waypoints:>9} | {variant:>7} | {n:>9} | {threads:>7} | {batched:>16.1f} | {single:>17.1f} | "
            f"{single / batched:>4.1f}x"
        )


if __name__ == "__main__":
    main()
