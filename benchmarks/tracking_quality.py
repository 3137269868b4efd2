"""Tracking quality and cost against ground truth, per sensing profile (issue "Out of the simulator"; ARCHITECTURE.md
section 11): the simulator's sensing model between a true swarm and :class:`swarm_models.tracker.Tracker`, as
:class:`swarm_models.perception.Perception` runs it.

The attacker drives from its start towards the target at ``--speed`` px per tick and holds ``--hold-px`` from it
(it sees the swarm come into range and then the part of it near the target). After every frame the confirmed
tracks are matched to the true defenders at the frame's measurement time (least total distance, pairs within
``--match-px``); per profile and swarm: the median and 90th-percentile position error and the median speed error
of the matched tracks, false tracks (confirmed, matched to no defender) and missed defenders (in range, matched
to no track) per frame, identity switches per minute (a defender's matched track changes), and the tracker's
update time per frame (p50, p99), all medians over ``--seeds``.

    python benchmarks/tracking_quality.py [--profiles perfect field] [--scenario medium] [--defenders 120 240]
        [--seeds 3] [--seconds 60] [--sigma-px S] [--range-px R] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from swarm_infiltration.experiments.sweep import provenance
from swarm_models.perception import sensor_tracker
from swarm_sim.scenario import PX_S_PER_VELOCITY, TICKS_PER_SECOND, load_scenario, tick_stamp_ns
from swarm_sim.sensing import PROFILES, SensingModel
from swarm_sim.world import reset, step


def drive(world: Any, target: np.ndarray, speed: float, hold_px: float) -> np.ndarray:
    """The attacker's next position: ``speed`` px nearer the target, never nearer than ``hold_px``."""
    offset = target - world.attacker_pos
    distance = float(np.hypot(*offset))
    move = min(speed, max(distance - hold_px, 0.0))
    return world.attacker_pos + offset / max(distance, 1e-9) * move


def episode(profile: str, scenario_name: str, defenders: int, seed: int, args: argparse.Namespace) -> dict[str, Any]:
    """One run of the tracker on a true swarm; its quality and cost."""
    scenario = load_scenario(scenario_name)
    sensor = replace(
        PROFILES[profile],
        **{k: v for k, v in (("sigma_px", args.sigma_px), ("range_px", args.range_px)) if v is not None},
    )
    world = reset(scenario, defenders, np.random.default_rng(seed))
    model = SensingModel(sensor, np.random.default_rng([seed, 7]))
    tracker = sensor_tracker(sensor.sigma_px)
    target = np.asarray(scenario.target, dtype=np.float64)
    truth: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    errors, speed_errors, false, missed, costs = [], [], [], [], []
    owner: dict[int, int] = {}
    switches = 0
    for _ in range(round(args.seconds * TICKS_PER_SECOND)):
        world = step(world, np.zeros(2), scenario, 10**9)
        world = replace(world, attacker_pos=drive(world, target, args.speed, args.hold_px), attacker_vel=np.zeros(2))
        stamp = tick_stamp_ns(world.tick)
        truth[stamp] = (world.defender_pos.copy(), world.defender_vel * PX_S_PER_VELOCITY, world.attacker_pos.copy())
        model.sense(stamp, world.attacker_pos, world.defender_pos, truth[stamp][1])
        for frame in model.arrived(stamp):
            t0 = time.perf_counter()
            tracks = tracker.update(frame.stamp_ns, frame.positions, frame.ids, frame.velocities)
            costs.append(time.perf_counter() - t0)
            true_pos, true_vel, attacker = truth.pop(frame.stamp_ns)
            truth = {k: v for k, v in truth.items() if k > frame.stamp_ns}
            distance = np.hypot(*(tracks.pos[:, None, :] - true_pos[None, :, :]).transpose(2, 0, 1))
            rows, cols = linear_sum_assignment(np.minimum(distance, args.match_px * 10))
            ok = distance[rows, cols] <= args.match_px
            rows, cols = rows[ok], cols[ok]
            errors.extend(distance[rows, cols])
            speed_errors.extend(np.hypot(*(tracks.vel[rows] - true_vel[cols]).T))
            in_range = (
                np.ones(len(true_pos), bool)
                if sensor.range_px == 0
                else np.hypot(*(true_pos - attacker).T) <= sensor.range_px
            )
            false.append(len(tracks.pos) - len(rows))
            missed.append(int(np.sum(in_range)) - int(np.sum(in_range[cols])))
            for track, defender in zip(tracks.ids[rows], cols, strict=True):
                previous = owner.get(int(defender))
                switches += previous is not None and previous != int(track)
                owner[int(defender)] = int(track)
    errors_arr = np.asarray(errors) if errors else np.array([np.nan])
    return {
        "profile": profile,
        "defenders": defenders,
        "seed": seed,
        "position_error_px_p50": float(np.median(errors_arr)),
        "position_error_px_p90": float(np.quantile(errors_arr, 0.9)),
        "speed_error_px_s_p50": float(np.median(speed_errors)) if speed_errors else float("nan"),
        "false_tracks_per_frame": float(np.mean(false)),
        "missed_per_frame": float(np.mean(missed)),
        "id_switches_per_min": switches / (args.seconds / 60.0),
        "update_ms_p50": float(np.median(costs) * 1e3),
        "update_ms_p99": float(np.quantile(costs, 0.99) * 1e3),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profiles", nargs="+", choices=tuple(PROFILES), default=list(PROFILES))
    ap.add_argument("--scenario", default="medium")
    ap.add_argument("--defenders", nargs="+", type=int, default=[120, 240])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--speed", type=float, default=2.0, help="attacker px per tick (2: its drive speed)")
    ap.add_argument("--hold-px", type=float, default=250.0)
    ap.add_argument("--match-px", type=float, default=20.0)
    ap.add_argument("--sigma-px", type=float)
    ap.add_argument("--range-px", type=float)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    commit = provenance()  # the code as it starts, whatever is committed while it runs
    rows = [
        episode(profile, args.scenario, n, seed, args)
        for profile in args.profiles
        for n in args.defenders
        for seed in range(args.seeds)
    ]
    keys = [k for k in rows[0] if k not in ("profile", "defenders", "seed")]
    print(f"{'profile':<9}{'N':>5}" + "".join(f"{k:>24}" for k in keys))
    for profile in args.profiles:
        for n in args.defenders:
            group = [r for r in rows if r["profile"] == profile and r["defenders"] == n]
            print(f"{profile:<9}{n:>5}" + "".join(f"{np.median([r[k] for r in group]):>24.2f}" for k in keys))
    if args.json:
        args.json.write_text(json.dumps({"commit": commit, "rows": rows}))


if __name__ == "__main__":
    main()
