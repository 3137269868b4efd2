"""World step time (the hot loop) at 20-1000 defenders: the numba kernel, the full ``world.step`` (kernel plus
Python wrapper and outcome check), and the plain O(N²) numpy reference, measured in the same run.
The swarm is measured in patrol, after a warm-up from the spawn point (medium scenario, attacker far away).

    python benchmarks/bench_world_step.py [--ticks 400]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from swarm_sim import kernels
from swarm_sim.reference import tick_reference
from swarm_sim.scenario import load_scenario
from swarm_sim.world import reset, step

WARM_UP_TICKS = 1500


def per_tick_ms(fn, ticks: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(ticks):
        fn()
    return (time.perf_counter() - t0) / ticks * 1e3


def measure(n: int, ticks: int) -> tuple[float, float, float]:
    """(kernel, world.step, numpy reference) milliseconds per tick with ``n`` defenders on patrol."""
    scenario = load_scenario("medium")
    params = scenario.boids.as_array()
    wps = scenario.waypoint_array
    world = reset(scenario, n, np.random.default_rng(n), 0.0)
    for _ in range(WARM_UP_TICKS):
        world = step(world, np.zeros(2), scenario, 10**9)
    pos, vel = world.defender_pos[None].copy(), world.defender_vel[None].copy()
    idx = np.array([world.waypoint_index])
    att, att_v, acc = world.attacker_pos[None].copy(), np.zeros((1, 2)), np.zeros((1, 2))

    def kernel_tick():
        kernels.tick_batch(pos, vel, idx, wps, params[None], att, att_v, acc, True, 5.0)

    state = {"world": world, "reference": (world.defender_pos, world.defender_vel, world.waypoint_index)}

    def world_step():
        state["world"] = step(state["world"], np.zeros(2), scenario, 10**9)

    def numpy_tick():
        p, v, k = state["reference"]
        p, v, k, _, _ = tick_reference(p, v, k, wps, params, world.attacker_pos, np.zeros(2), np.zeros(2), True, 5.0)
        state["reference"] = (p, v, k)

    return (
        per_tick_ms(kernel_tick, ticks),
        per_tick_ms(world_step, ticks),
        per_tick_ms(numpy_tick, max(20, ticks // (1 + n // 60))),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=400)
    args = parser.parse_args()
    print(f"{'defenders':>9} | {'kernel ms':>9} | {'step ms':>8} | {'numpy O(N^2) ms':>15} | {'kernel ratio':>12}")
    print(f"{'-' * 9}-+-{'-' * 9}-+-{'-' * 8}-+-{'-' * 15}-+-{'-' * 12}")
    for n in (20, 60, 120, 240, 500, 1000):
        ours, full, naive = measure(n, args.ticks)
        print(f"{n:>9} | {ours:>9.4f} | {full:>8.4f} | {naive:>15.3f} | {naive / ours:>11.0f}x")


if __name__ == "__main__":
    main()
