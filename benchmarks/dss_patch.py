"""Can a DSS iteration at 1000 defenders learn from a patch of the swarm (issue "Bigger swarms")? A DSS-1
iteration simulates the whole observed swarm for e = 20 ticks per candidate r_s (130 ms at 1000 defenders,
docs/scaling.md); simulating only the K defenders nearest a random one, and comparing only the inner K/2,
would cost K/1000 of it. This measures, on hard after 20 s of patrol, how far the inner defenders of such a
patch end up from where the whole swarm's simulation puts them (true parameters, both), against the signal DSS
learns from: how far 5 px more of r_s moves the same defenders. One patch at a time, ``--patches`` patches.

    python benchmarks/dss_patch.py [--defenders 1000] [--sizes 150 250 400] [--patches 20]
"""

from __future__ import annotations

import argparse

import numba
import numpy as np

from swarm_sim.params import PARAMETER_INDEX
from swarm_sim.scenario import load_scenario
from swarm_sim.world import reset, simulate_swarm, step

HORIZON = 20
"""DSS's e (swarm_models.dss.DSSModel.horizon)."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--defenders", type=int, default=1000)
    ap.add_argument("--sizes", nargs="+", type=int, default=[150, 250, 400])
    ap.add_argument("--patches", type=int, default=20)
    args = ap.parse_args()
    numba.set_num_threads(1)
    scenario = load_scenario("hard")
    world = reset(scenario, args.defenders, np.random.default_rng(args.defenders), 0.0)
    for _ in range(1200):
        world = step(world, np.zeros(2), scenario, 10**9)
    params, waypoints = scenario.boids.as_array(), scenario.waypoint_array
    shifted = params.copy()
    shifted[PARAMETER_INDEX["separation_radius"]] += 5.0

    def simulated(members: np.ndarray, p: np.ndarray) -> np.ndarray:
        pos, vel = world.defender_pos[members], world.defender_vel[members]
        return simulate_swarm(pos, vel, world.waypoint_index, waypoints, p, HORIZON, 5.0, HORIZON)[0, 0]

    everyone = np.arange(args.defenders)
    whole = simulated(everyone, params)
    signal = np.linalg.norm(simulated(everyone, shifted) - whole, axis=1)
    rng = np.random.default_rng(0)
    print(f"{args.defenders} defenders, e = {HORIZON} ticks; per patch the median over its inner defenders (px)")
    print(f"{'K':>5} | {'deviation p50':>13} | {'deviation p90':>13} | {'r_s + 5 px signal p50':>21} | {'ratio':>6}")
    for size in args.sizes:
        deviation, there = [], []
        for _ in range(args.patches):
            seed = rng.integers(args.defenders)
            patch = np.argsort(np.linalg.norm(world.defender_pos - world.defender_pos[seed], axis=1))[:size]
            inner = patch[: size // 2]
            deviation.append(np.median(np.linalg.norm(simulated(patch, params)[: size // 2] - whole[inner], axis=1)))
            there.append(np.median(signal[inner]))
        d, g = np.median(deviation), np.median(there)
        print(f"{size:>5} | {d:>13.3f} | {np.percentile(deviation, 90):>13.3f} | {g:>21.3f} | {d / g:>5.1f}x")


if __name__ == "__main__":
    main()
