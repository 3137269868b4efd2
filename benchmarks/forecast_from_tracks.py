"""How far ahead a swarm can be forecast from a robot's tracks, with the model known exactly (issue "Out of the
simulator"; ARCHITECTURE.md section 11).

The simulator's sensing model (the ``field`` profile in full view, at each ``--sigmas``) feeds
:class:`swarm_models.tracker.Tracker` as :class:`swarm_models.perception.Perception` runs it. Every ``--every``
frames the confirmed tracks (positions and velocities at the frame's measurement time) are simulated forward with
the true boids parameters, the true waypoints and the true current waypoint: DSS's forecast with nothing left to
learn. At each lag of ``--lags`` the forecast is measured against the true swarm as the planner's own audit
measures it (:func:`attacker_planner.audit.defender_error`: the 90th percentile of the distance from each true
defender to the nearest forecast one), beside the same simulation from the exact states (0 by construction) and a
constant-velocity extrapolation of the tracks. Medians over the forecasts and ``--seeds``.

    python benchmarks/forecast_from_tracks.py [--scenario medium] [--defenders 120] [--seeds 3] [--seconds 40]
        [--sigmas 0 0.5 1 2] [--lags 10 30 60 120 240] [--accel-sigma A] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from attacker_planner.audit import defender_error
from swarm_infiltration.experiments.sweep import provenance
from swarm_models.perception import sensor_tracker
from swarm_sim.scenario import PX_S_PER_VELOCITY, TICKS_PER_SECOND, load_scenario, tick_stamp_ns
from swarm_sim.sensing import PROFILES, SensingModel
from swarm_sim.world import World, reset, simulate_swarm, step

WARM_S = 5.0
"""Seconds of tracking before the first forecast (the tracks confirmed and settled)."""


def forecasts(scenario_name: str, defenders: int, seed: int, sigma: float, args: argparse.Namespace) -> list[dict]:
    """Per forecast made: its error at each lag, from the tracks, from the exact state and at constant velocity."""
    scenario = load_scenario(scenario_name)
    sensor = replace(PROFILES["field"], sigma_px=sigma, range_px=0.0)
    world = reset(scenario, defenders, np.random.default_rng(seed))
    model = SensingModel(sensor, np.random.default_rng([seed, 11]))
    tracker = sensor_tracker(sigma, **args.tracker)
    longest = max(args.lags)
    ticks = round(args.seconds * TICKS_PER_SECOND)
    history: list[World] = []
    made: list[tuple[int, np.ndarray, np.ndarray]] = []
    frames = 0
    for _ in range(ticks + longest):
        world = step(world, np.zeros(2), scenario, 10**9)
        history.append(world)
        stamp = tick_stamp_ns(world.tick)
        model.sense(stamp, world.attacker_pos, world.defender_pos, world.defender_vel * PX_S_PER_VELOCITY)
        for frame in model.arrived(stamp):
            tracks = tracker.update(frame.stamp_ns, frame.positions, frame.ids, frame.velocities)
            frames += 1
            tick = round(frame.stamp_ns * TICKS_PER_SECOND / 1e9)
            if tick >= WARM_S * TICKS_PER_SECOND and tick <= ticks and frames % args.every == 0:
                made.append((tick, tracks.pos.copy(), tracks.vel / PX_S_PER_VELOCITY))
    by_tick = {w.tick: w for w in history}
    params, waypoints = scenario.boids.as_array(), scenario.waypoint_array
    rows = []
    for tick, pos, vel in made:
        state = by_tick[tick]
        sims = {
            "tracks": simulate_swarm(pos, vel, state.waypoint_index, waypoints, params, longest)[:, 0],
            "exact": simulate_swarm(
                state.defender_pos, state.defender_vel, state.waypoint_index, waypoints, params, longest
            )[:, 0],
        }
        for lag in args.lags:
            truth = by_tick[tick + lag].defender_pos
            # a tick moves a defender by about twice its velocity (two half-steps, ARCHITECTURE.md section 5)
            rows.append(
                {
                    "sigma_px": sigma,
                    "seed": seed,
                    "lag": lag,
                    "tracks": defender_error(sims["tracks"][lag - 1], truth),
                    "exact": defender_error(sims["exact"][lag - 1], truth),
                    "constant_velocity": defender_error(pos + 2.0 * vel * lag, truth),
                }
            )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="medium")
    ap.add_argument("--defenders", type=int, default=120)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=40.0)
    ap.add_argument("--sigmas", nargs="+", type=float, default=[0.0, 0.5, 1.0, 2.0])
    ap.add_argument("--lags", nargs="+", type=int, default=[10, 30, 60, 120, 240])
    ap.add_argument("--every", type=int, default=15, help="a forecast every this many frames")
    ap.add_argument("--accel-sigma", type=float, help="the tracker's process noise, px/s^2 (its default)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    args.tracker = {} if args.accel_sigma is None else {"accel_sigma": args.accel_sigma}
    commit = provenance()  # the code as it starts, whatever is committed while it runs
    rows: list[dict[str, Any]] = [
        row
        for sigma in args.sigmas
        for seed in range(args.seeds)
        for row in forecasts(args.scenario, args.defenders, seed, sigma, args)
    ]
    print(f"{args.scenario}/{args.defenders}, field sensor in full view; 90th-percentile error to the nearest forecast")
    print("defender, px (median over forecasts and seeds), the true model simulated from each start:")
    print(f"{'sigma px':>8} | {'lag ticks':>9} | {'from tracks':>11} | {'from exact':>10} | {'const. velocity':>15}")
    print("-" * 66)
    for sigma in args.sigmas:
        for lag in args.lags:
            group = [r for r in rows if r["sigma_px"] == sigma and r["lag"] == lag]
            print(
                f"{sigma:>8g} | {lag:>9} | {np.median([r['tracks'] for r in group]):>11.1f} | "
                f"{np.median([r['exact'] for r in group]):>10.1f} | "
                f"{np.median([r['constant_velocity'] for r in group]):>15.1f}"
            )
    if args.json:
        settings = vars(args) | {"json": str(args.json)}
        args.json.write_text(json.dumps({"commit": commit, "args": settings, "rows": rows}))


if __name__ == "__main__":
    main()
