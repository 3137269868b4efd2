"""Generalization: random scenarios unlike the built-ins (:mod:`swarm_sim.random_scenario`, seeds S .. S+N-1)
and the built-ins, each played by the planners in offline episodes (:mod:`swarm_infiltration.experiments.offline`: the
pure cores without DDS, every model update and decision charged its measured compute time, so that they
approximate the real-time episodes). Per scenario and planner: the outcome and time to target; for HAS the
observed and predicted coverage at 1, 5 and 13 s and the update time p50 / p99 / max; for DSS whether the
waypoints were inferred, the W~ and inferred routes' error (mean distance of each true waypoint to the
nearest estimated one) and the learned parameters' normalised squared error after 60 s of learning. Then
the medians over the random scenarios next to those over the built-ins.

    python benchmarks/generalization.py [--scenarios 20] [--seed 0] [--defenders 120] [--jobs 1]
        [--planners has_cem dss1_cem naive_flee] [--time-limit-s 300] [--builtins medium hard] [--json FILE]
        [--episode-seed 0]

``--episode-seed``: the seed of every episode (the swarm's spawn and the planner's draws), so that the same
swarms can be played again on other seeds.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from attacker_planner.registry import planners
from swarm_infiltration.experiments.offline import OfflineEpisode
from swarm_sim.random_scenario import random_scenario
from swarm_sim.scenario import load_scenario

COLUMNS = (
    ("success", "reached", "{:.0f}"),
    ("time_to_target_s", "time s", "{:.1f}"),
    ("model_ms_p50", "upd p50 ms", "{:.0f}"),
    ("model_ms_p99", "upd p99 ms", "{:.0f}"),
    ("model_ms_max", "upd max ms", "{:.0f}"),
    ("coverage_observed", "cov obs", "{:.2f}"),
    ("coverage_1s", "cov 1s", "{:.2f}"),
    ("coverage_5s", "cov 5s", "{:.2f}"),
    ("coverage_13s", "cov 13s", "{:.2f}"),
    ("waypoints_inferred", "wp inferred", "{:.0f}"),
    ("wtilde_error_px", "W~ err px", "{:.1f}"),
    ("inferred_error_px", "inf err px", "{:.1f}"),
    ("nse_separation_radius", "NSE r_s", "{:.1e}"),
    ("nse_alignment_radius", "NSE r_a", "{:.1e}"),
    ("nse_cohesion_radius", "NSE r_c", "{:.1e}"),
    ("planner_ms_p50", "plan p50 ms", "{:.1f}"),
    ("stale_decisions", "stale", "{:.0f}"),
)


def play(job: tuple[str, int | None, int, str, float, int]) -> dict[str, Any]:
    """One offline episode: (built-in name or None, random scenario's seed, defenders, planner, time limit,
    episode seed)."""
    name, seed, defenders, planner, limit, episode_seed = job
    scenario = load_scenario(name) if name is not None else random_scenario(seed)
    row = OfflineEpisode(scenario, defenders, planner, seed=episode_seed, time_limit_s=limit).run()
    row["success"] = float(row["outcome"] == "reached")
    row["builtin"] = name is not None
    return row


def _cell(row: dict[str, Any], key: str, fmt: str) -> str:
    value = row.get(key)
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "–"
    return fmt.format(float(value))


def table(rows: list[dict[str, Any]], title: str) -> str:
    keys = [c for c in COLUMNS if any(r.get(c[0]) is not None for r in rows)]
    head = ["scenario", "planner", "outcome", *(label for _, label, _ in keys)]
    lines = [title, "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["scenario"], r["planner"], r["outcome"], *(_cell(r, k, f) for k, _, f in keys)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def medians(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per planner and group (random / built-in): the median of every column, success as a share."""
    out = []
    for builtin in (False, True):
        for planner in dict.fromkeys(r["planner"] for r in rows):
            group = [r for r in rows if r["planner"] == planner and r["builtin"] == builtin]
            if not group:
                continue
            row: dict[str, Any] = {
                "scenario": f"{'built-in' if builtin else 'random'} ({len(group)})",
                "planner": planner,
                "outcome": f"{sum(r['outcome'] == 'reached' for r in group)}/{len(group)} reached",
            }
            for key, _, _ in COLUMNS:
                values = [float(r[key]) for r in group if r.get(key) is not None]
                row[key] = float(np.median(values)) if values else None
            out.append(row)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", type=int, default=20, help="random scenarios (20)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first random scenario (0)")
    parser.add_argument("--defenders", type=int, default=120)
    parser.add_argument(
        "--planners", nargs="+", choices=tuple(planners()), default=["has_cem", "dss1_cem", "naive_flee"]
    )
    parser.add_argument("--builtins", nargs="*", default=["medium", "hard"])
    parser.add_argument("--time-limit-s", type=float, default=300.0)
    parser.add_argument("--jobs", type=int, default=1, help="episodes at once (each uses one core)")
    parser.add_argument("--json", type=Path, help="also write every row to this file")
    parser.add_argument("--episode-seed", type=int, default=0, help="seed of every episode (0)")
    args = parser.parse_args()
    scenarios = [(None, args.seed + i) for i in range(args.scenarios)] + [(b, None) for b in args.builtins]
    jobs = [
        (name, seed, args.defenders, p, args.time_limit_s, args.episode_seed)
        for name, seed in scenarios
        for p in args.planners
    ]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(play, jobs))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    limit = f"time limit {args.time_limit_s:g} s"
    print(table(rows, f"offline episodes, {args.defenders} defenders, {limit}, episode seed {args.episode_seed}"))
    print()
    print(table(medians(rows), "medians: random scenarios against the built-ins"))


if __name__ == "__main__":
    main()
