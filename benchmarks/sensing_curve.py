"""Success and time to target against what the attacker senses (issue "Out of the simulator"; ARCHITECTURE.md
section 11): offline episodes (:mod:`swarm_infiltration.experiments.offline`: the pure cores without DDS, every
model update and decision charged its measured compute time) with the simulator's sensing model between the world
and the model and planner, over position noise sigma x sensing range, per planner and cell, on many seeds. The
other sensor settings are the ``--profile``'s (``field``: detection probability 0.95, 30 Hz, 50 ms, no identities)
unless given. ``--random N`` plays N random swarms (:mod:`swarm_sim.random_scenario`) instead of the cells.
``--profile off`` plays the same episodes on the simulator's exact states (no sensing: the paper's setting), the
reference the sigma = 0, unlimited-range, identities-on point (``--profile perfect``) must reproduce.

    python benchmarks/sensing_curve.py [--planners dss1_cem has_cem] [--cells medium/120 hard/240]
        [--sigmas 0 1 2 5 10] [--ranges 0 600 400 250] [--seeds 10] [--seed 0] [--profile field|perfect|off]
        [--detection-probability P] [--rate-hz R] [--latency-ms L] [--identities on|off] [--random N]
        [--time-limit-s 180] [--jobs 2] [--json FILE]
    python benchmarks/sensing_curve.py --plot FILE.json [FILE.json ...] --png OUT.png

Range 0 is unlimited. Prints one row per planner, sigma and range: episodes, success, median time to target (of
those reached), captures, timeouts, and the medians of the plan cycle and tracks seen; with ``--json`` every
episode's row as well, and the commit that produced them. ``--plot`` draws the summaries of such files: success
and median time to target against sigma, one line per planner and range.
"""

from __future__ import annotations

import argparse
import itertools
import json
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from attacker_planner.registry import planners
from swarm_infiltration.experiments.offline import OfflineEpisode
from swarm_infiltration.experiments.sweep import provenance
from swarm_sim.random_scenario import random_scenario
from swarm_sim.scenario import load_scenario
from swarm_sim.sensing import PROFILES

Job = tuple[str, str, int, int, dict[str, Any], float]


def play(job: Job) -> dict[str, Any]:
    """One offline episode: (planner, scenario name or ``random:SEED``, defenders, seed, sensor settings,
    time limit)."""
    planner, scenario, defenders, seed, sensor, limit = job
    world = random_scenario(int(scenario.split(":")[1])) if scenario.startswith("random:") else load_scenario(scenario)
    settings = {k: v for k, v in sensor.items() if k != "profile"}
    sensing = None if sensor["profile"] == "off" else replace(PROFILES[sensor["profile"]], **settings)
    row = OfflineEpisode(world, defenders, planner, seed=seed, time_limit_s=limit, sensing=sensing).run()
    return {"scenario": scenario, **sensor, **row}


def summarize(rows: list[dict[str, Any]], key: tuple[str, ...]) -> list[dict[str, Any]]:
    """Per value of ``key``: episodes, success, median time to target of the reached, captures, timeouts."""
    out = []
    for values, group in itertools.groupby(
        sorted(rows, key=lambda r: [r[k] for k in key]), lambda r: [r[k] for k in key]
    ):
        group = list(group)
        times = [r["time_to_target_s"] for r in group if r["time_to_target_s"] is not None]
        out.append(
            {
                **dict(zip(key, values, strict=True)),
                "episodes": len(group),
                "success": sum(r["outcome"] == "reached" for r in group) / len(group),
                "median_time_s": float(np.median(times)) if times else None,
                "captured": sum(r["outcome"] == "captured" for r in group),
                "timeout": sum(r["outcome"] == "timeout" for r in group),
                "planner_ms_p50": float(np.median([r["planner_ms_p50"] or 0.0 for r in group])),
            }
        )
    return out


def plot(files: list[Path], png: Path) -> None:
    """Success and median time to target against sigma from the summaries in ``files``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = [row for file in files for row in json.loads(file.read_text())["summary"]]
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    for (planner, profile, rng), group in itertools.groupby(
        sorted(table, key=lambda r: (r["planner"], r["profile"], r["range_px"], r["sigma_px"])),
        lambda r: (r["planner"], r["profile"], r["range_px"]),
    ):
        group = list(group)
        seen = "exact states" if profile == "off" else f"{profile}, range {'unlimited' if rng == 0 else f'{rng:g} px'}"
        label = f"{planner}, {seen}"
        sigmas = [r["sigma_px"] for r in group]
        left.plot(sigmas, [r["success"] for r in group], marker="o", label=label)
        right.plot(
            sigmas, [r["median_time_s"] if r["median_time_s"] is not None else np.nan for r in group], marker="o"
        )
    left.set(xlabel="position noise sigma, px", ylabel="success", ylim=(-0.05, 1.05))
    right.set(xlabel="position noise sigma, px", ylabel="median time to target, s (reached)")
    left.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plot", nargs="+", type=Path, metavar="FILE", help="draw these results (with --png)")
    ap.add_argument("--png", type=Path, default=Path("sensing_curve.png"))
    ap.add_argument("--planners", nargs="+", choices=tuple(planners()), default=["dss1_cem", "has_cem"])
    ap.add_argument("--cells", nargs="+", default=["medium/120", "hard/240"], metavar="SCENARIO/DEFENDERS")
    ap.add_argument("--sigmas", nargs="+", type=float, default=[0.0, 1.0, 2.0, 5.0, 10.0])
    ap.add_argument("--ranges", nargs="+", type=float, default=[0.0, 600.0, 400.0, 250.0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--profile", choices=("off", *PROFILES), default="field")
    ap.add_argument("--detection-probability", type=float)
    ap.add_argument("--rate-hz", type=float)
    ap.add_argument("--latency-ms", type=float)
    ap.add_argument("--identities", choices=("on", "off"))
    ap.add_argument("--random", type=int, metavar="N", help="N random swarms at the cells' defenders")
    ap.add_argument("--time-limit-s", type=float, default=180.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    commit = provenance()  # the code as it starts, whatever is committed while it runs
    if args.plot:
        plot(args.plot, args.png)
        return
    fixed = {
        "detection_probability": args.detection_probability,
        "rate_hz": args.rate_hz,
        "latency_ms": args.latency_ms,
        "identities": None if args.identities is None else args.identities == "on",
    }
    fixed = {"profile": args.profile, **{k: v for k, v in fixed.items() if v is not None}}
    if args.profile == "off":
        if len(fixed) > 1:
            ap.error(f"--profile off takes no sensor setting: {', '.join(sorted(set(fixed) - {'profile'}))}")
        args.sigmas, args.ranges = [0.0], [0.0]
    cells = [(cell.split("/")[0], int(cell.split("/")[1])) for cell in args.cells]
    if args.random:
        cells = [(f"random:{k}", n) for k in range(args.random) for n in sorted({n for _, n in cells})]
    jobs: list[Job] = [
        (planner, scenario, n, seed, {**fixed, "sigma_px": sigma, "range_px": rng}, args.time_limit_s)
        for planner in args.planners
        for sigma in args.sigmas
        for rng in args.ranges
        for scenario, n in cells
        for seed in range(args.seed, args.seed + (1 if args.random else args.seeds))
    ]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(play, jobs))
    table = summarize(rows, ("planner", "profile", "sigma_px", "range_px"))
    heads = (("planner", "<12"), ("profile", "<9"), ("sigma", ">6"), ("range", ">7"), ("eps", ">5"))
    heads += (("success", ">9"), ("med s", ">8"))
    heads += (("capt", ">6"), ("tout", ">6"), ("plan ms", ">9"))
    print("".join(f"{name:{fmt}}" for name, fmt in heads))
    for r in table:
        med = f"{r['median_time_s']:.1f}" if r["median_time_s"] is not None else "-"
        print(
            f"{r['planner']:<12}{r['profile']:<9}{r['sigma_px']:>6g}{r['range_px']:>7g}{r['episodes']:>5}{r['success']:>9.2f}"
            f"{med:>8}{r['captured']:>6}{r['timeout']:>6}{r['planner_ms_p50']:>9.1f}"
        )
    if args.json:
        args.json.write_text(
            json.dumps(
                {"commit": commit, "args": vars(args) | {"json": str(args.json)}, "summary": table, "rows": rows},
                default=str,
            )
        )


if __name__ == "__main__":
    main()
