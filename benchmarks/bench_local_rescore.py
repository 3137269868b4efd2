"""What re-scoring only the attacker's neighbourhood costs in accuracy and saves in time (issue "Bigger swarms";
:class:`attacker_planner.plan_cost.DefenderHazard`, ``local_radius``).

The DSS planner re-scores its best candidates that come near the swarm on a simulation in which the defenders
see the attacker on the candidate's own path. With ``local_radius`` R only the defenders that the shared
forecast brings within R px of the path are simulated; the others keep their forecast positions. This runs the
default planner's cycles (``dss1_cem``, true parameters and waypoints, no clock, so every cycle is the same
search) with the attacker placed just outside the swarm at a random bearing, facing its centre, and re-scores
each cycle's first re-scored candidate over T ticks both ways: with every defender (the baseline, in the same
run) and with each R. Reported per R and T: the share of the swarm simulated, the time against the
baseline's, and the clearance error |c_R - c_all| (px) at the ticks where the baseline's clearance is under
60 px (where the hazard is read), the worst tick of each cycle, median / p90 / max over the cycles. One core.

    python benchmarks/bench_local_rescore.py [--scenario hard] [--defenders 480 1000] [--radii 120 160 220 300]
        [--ticks 30 90] [--cycles 60] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numba
import numpy as np
from threadpoolctl import threadpool_limits

from attacker_planner import plan_cost
from attacker_planner.sequence import SequencePlanner
from attacker_planner.sequence_models import DSSSequence
from swarm_infiltration.experiments.sweep import provenance
from swarm_msgs_py.convert import WorldArrays
from swarm_sim.scenario import load_scenario
from swarm_sim.world import reset, step

WARM_TICKS = 1200
NEAR_PX = 60.0


def first_rescorings(scenario, n: int, cycles: int, seed: int):
    """(hazard, path, accels, until) of the first re-scoring of ``cycles`` plan cycles (module docstring)."""
    world = reset(scenario, n, np.random.default_rng(n), 0.0)
    for _ in range(WARM_TICKS):
        world = step(world, np.zeros(2), scenario, 10**9)
    rng = np.random.default_rng(seed)
    sequence = DSSSequence(SequencePlanner(np.random.default_rng(seed)))
    estimate = {"params": scenario.boids, "waypoints": scenario.waypoint_array}
    target = np.array(scenario.target, dtype=np.float64)
    caught: list[tuple] = []
    fresh = [False]  # no re-scoring caught yet in this cycle
    original = plan_cost.DefenderHazard.rescore

    def capture(hazard, path, accels, members, until=None, most=None):
        if fresh[0]:
            caught.append((hazard, path, accels, until))
            fresh[0] = False
        return original(hazard, path, accels, members, until, most)

    plan_cost.DefenderHazard.rescore = capture
    try:
        for _ in range(cycles):
            world = step(world, np.zeros(2), scenario, 10**9)
            bearing = rng.uniform(0.0, 2.0 * np.pi)
            heading = np.array([np.cos(bearing), np.sin(bearing)])
            reach = np.ptp(world.defender_pos[:, 0]) / 2 + rng.uniform(0.0, 60.0)
            attacker = world.defender_pos.mean(axis=0) + reach * heading
            snapshot = WorldArrays(
                world.tick, 0, world.defender_pos, world.defender_vel, attacker, -heading, target, 10.0, 6.0
            )
            fresh[0] = True
            sequence.plan(snapshot, {**estimate, "current": world.waypoint_index}, None)
    finally:
        plan_cost.DefenderHazard.rescore = original
    return caught


def timed_rescore(hazard, path, accels, members, until, ticks) -> tuple[np.ndarray, float]:
    t0 = time.perf_counter()
    clearance = hazard.rescore(path, accels, members, until, ticks)[1]
    return clearance, time.perf_counter() - t0


def measure(scenario, n: int, radii: list[float], ticks_list: list[int], cycles: int, seed: int) -> list[dict]:
    rows = []
    cases = first_rescorings(scenario, n, cycles, seed)
    for ticks in ticks_list:
        per_radius: dict[float, list[tuple[float, float, float]]] = {r: [] for r in radii}
        for hazard, path, accels, until in cases:
            t = min(ticks, hazard.rescore_ticks(len(path), until))
            hazard.local_radius = None
            everyone = hazard.neighbourhood(path, t)
            full, base_s = timed_rescore(hazard, path, accels, everyone, until, t)
            near = full[:t] < NEAR_PX
            for radius in radii:
                hazard.local_radius = radius
                t0 = time.perf_counter()
                members = hazard.neighbourhood(path, t)
                select_s = time.perf_counter() - t0
                local, local_s = timed_rescore(hazard, path, accels, members, until, t)
                error = float(np.abs(local[:t] - full[:t])[near].max()) if near.any() else 0.0
                per_radius[radius].append((len(members) / len(everyone), (select_s + local_s) / base_s, error))
        for radius, values in per_radius.items():
            share, ratio, error = np.array(values).T
            rows.append(
                {
                    "defenders": n,
                    "ticks": ticks,
                    "radius_px": radius,
                    "cycles": len(values),
                    "share_p50": float(np.median(share)),
                    "time_ratio_p50": float(np.median(ratio)),
                    "error_p50_px": float(np.median(error)),
                    "error_p90_px": float(np.percentile(error, 90)),
                    "error_max_px": float(error.max()),
                }
            )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="hard")
    ap.add_argument("--defenders", nargs="+", type=int, default=[480, 1000])
    ap.add_argument("--radii", nargs="+", type=float, default=[120.0, 160.0, 220.0, 300.0])
    ap.add_argument("--ticks", nargs="+", type=int, default=[30, 90])
    ap.add_argument("--cycles", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    numba.set_num_threads(1)
    threadpool_limits(limits=1)
    scenario = load_scenario(args.scenario)
    rows = [row for n in args.defenders for row in measure(scenario, n, args.radii, args.ticks, args.cycles, args.seed)]
    print(
        f"{'defenders':>9} | {'ticks':>5} | {'R px':>5} | {'cycles':>6} | {'share':>5} | {'time / all':>10} | "
        f"{'|dc| p50':>8} | {'p90':>6} | {'max':>6}"
    )
    for r in rows:
        print(
            f"{r['defenders']:>9} | {r['ticks']:>5} | {r['radius_px']:>5.0f} | {r['cycles']:>6} | "
            f"{r['share_p50']:>5.2f} | {r['time_ratio_p50']:>9.2f}x | {r['error_p50_px']:>8.3f} | "
            f"{r['error_p90_px']:>6.2f} | {r['error_max_px']:>6.2f}"
        )
    if args.json:
        args.json.write_text(
            json.dumps({"commit": provenance(), "args": vars(args) | {"json": str(args.json)}, "rows": rows}, indent=1)
        )


if __name__ == "__main__":
    main()
