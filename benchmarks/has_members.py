"""HAS's member forecasts compared: the sequence search with HAS (``has_cem``) in offline episodes
(:mod:`swarm_infiltration.experiments.offline`) with each forecast of the seen defenders over the reflex ticks:
``constant velocity`` (the planner's default); ``patrol flow``, learned in the run
(:class:`attacker_planner.patrol_flow.PatrolFlow`, ``reflex_forecast:=patrol_flow``); and ``exact members``,
the true defender-only simulation from the true state (``OfflineEpisode(exact_members=True)``: each
defender's place over the next second, exact but for its reaction to the attacker; a what-if for research,
not an attacker: no attacker knows the true swarm).
Everything else (ARIMA's ellipse forecast beyond, cost, search, the measured errors, the charged compute)
is the same. Per episode the outcome and time to target; per cell and variant the successes, captures,
timeouts and median time, with Fisher's exact test of each variant against the first (docs/results).
``--accuracy`` instead measures how well the two learnable forecasts place each defender on an undisturbed
swarm (:func:`swarm_infiltration.experiments.member_error.member_errors`): median px error after 10, 30 and 60 ticks,
the median over ``--seeds`` per scenario and swarm size. ``--pull`` measures what all of them leave out, the
defenders' reaction to the attacker (:func:`~swarm_infiltration.experiments.member_error.attacker_pull`):
straight runs at the target from 60-200 px, the swarm with and without the attacker among its flock-mates.

    python benchmarks/has_members.py [--variants "constant velocity" "patrol flow" "exact members"]
        [--scenarios medium hard] [--random 0] [--defenders 240] [--seeds 0 1 2 3 4] [--time-limit-s 300]
        [--has-budget-ms 100] [--reflex-ticks 20] [--jobs 2] [--json FILE]
    python benchmarks/has_members.py --accuracy [--scenarios ...] [--random N] [--defenders 60 120 240]
    python benchmarks/has_members.py --pull [--scenarios ...] [--random N] [--defenders 240] [--seeds 0]
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import fisher_exact

from attacker_planner.patrol_flow import PatrolFlow
from attacker_planner.planner_node import defaults as planner_defaults
from attacker_planner.sequence_models import ConstantVelocity
from swarm_infiltration.experiments.member_error import attacker_pull, member_errors
from swarm_infiltration.experiments.offline import OfflineEpisode
from swarm_sim.random_scenario import random_scenario
from swarm_sim.scenario import load_scenario

VARIANTS = {
    "constant velocity": ("constant_velocity", False),
    "patrol flow": ("patrol_flow", False),
    "exact members": ("constant_velocity", True),
}
"""variant -> (the planner's ``reflex_forecast``, ``exact_members``: the true swarm in its place)."""


def play(job: tuple[str, int, int, str, float, float, int]) -> dict[str, Any]:
    """One offline has_cem episode: (scenario name or ``random-S``, defenders, seed, variant, limit, HAS
    budget, reflex ticks)."""
    name, defenders, seed, variant, limit, budget_ms, reflex_ticks = job
    row = OfflineEpisode(
        _scenario(name),
        defenders,
        "has_cem",
        seed=seed,
        time_limit_s=limit,
        model_params={"budget_ms": budget_ms},
        exact_members=VARIANTS[variant][1],
        planner_params={"reflex_ticks": reflex_ticks, "reflex_forecast": VARIANTS[variant][0]},
    ).run()
    return {**row, "scenario": name, "variant": variant}


def _scenario(name: str):
    return random_scenario(int(name.split("-")[1])) if name.startswith("random-") else load_scenario(name)


def accuracy(job: tuple[str, int, int]) -> dict[str, Any]:
    """Member forecast errors on an undisturbed swarm: (scenario name or ``random-S``, defenders, seed)."""
    name, defenders, seed = job
    forecasts = {"constant velocity": ConstantVelocity, "patrol flow": lambda: PatrolFlow(seed=seed)}
    return {
        "scenario": name,
        "defenders": defenders,
        "seed": seed,
        **member_errors(_scenario(name), defenders, seed, forecasts),
    }


def accuracy_table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| scenario | defenders | forecast | 10 ticks px | 30 ticks px | 60 ticks px |",
        "|---|---|---|---|---|---|",
    ]
    for cell in dict.fromkeys((r["scenario"], r["defenders"]) for r in rows):
        here = [r for r in rows if (r["scenario"], r["defenders"]) == cell]
        for forecast in ("constant velocity", "patrol flow"):
            errors = [f"{np.median([r[forecast][k] for r in here]):.1f}" for k in (10, 30, 60)]
            lines.append("| " + " | ".join((*map(str, cell), forecast, *errors)) + " |")
    return "\n".join(lines)


def pull(job: tuple[str, int, int]) -> dict[str, Any]:
    """The defenders' reaction to the attacker: (scenario name or ``random-S``, defenders, seed)."""
    name, defenders, seed = job
    return {"scenario": name, "defenders": defenders, "seed": seed, **attacker_pull(_scenario(name), defenders, seed)}


def pull_table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| scenario | defenders | seed | runs | largest member shift px after 10 / 20 / 30 ticks "
        "| closest approach change px, median (p10) | caught only with the reaction | caught only without |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        shift = " / ".join(f"{v:.1f}" for v in r["largest_shift_px"].values())
        change = f"{r['closest_approach_change_px']:+.2f} ({r['closest_approach_change_p10_px']:+.2f})"
        shares = (f"{100 * r[k]:.1f} %" for k in ("caught_only_with_reaction", "caught_only_without"))
        lines.append(
            "| "
            + " | ".join((r["scenario"], str(r["defenders"]), str(r["seed"]), str(r["runs"]), shift, change, *shares))
            + " |"
        )
    return "\n".join(lines)


def _time(value: float | None) -> str:
    return "–" if value is None else f"{value:.1f}"


def episodes(rows: list[dict[str, Any]]) -> str:
    lines = ["| scenario | defenders | seed | variant | outcome | time s |", "|---|---|---|---|---|---|"]
    for r in rows:
        cells = (r["scenario"], r["defenders"], r["seed"], r["variant"], r["outcome"], _time(r["time_to_target_s"]))
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines)


def summary(rows: list[dict[str, Any]], variants: list[str]) -> str:
    """Per cell (scenario, defenders) and variant: reached / captured / timeout and the median time; Fisher's
    exact test (two-sided) of each variant's successes against the first variant's on the cell."""
    head = f"| scenario | defenders | variant | reached | captured | timeout | median time s | p (vs {variants[0]}) |"
    lines = [head, "|---|---|---|---|---|---|---|---|"]
    for cell in dict.fromkeys((r["scenario"], r["defenders"]) for r in rows):
        here = [r for r in rows if (r["scenario"], r["defenders"]) == cell]
        groups = {v: [r for r in here if r["variant"] == v] for v in variants}
        first = groups[variants[0]]
        for variant, group in groups.items():
            counts = [sum(r["outcome"] == o for r in group) for o in ("reached", "captured", "timeout")]
            times = [r["time_to_target_s"] for r in group if r["time_to_target_s"] is not None]
            median = float(np.median(times)) if times else None
            base = sum(r["outcome"] == "reached" for r in first)
            table = [[counts[0], len(group) - counts[0]], [base, len(first) - base]]
            tail = f"{fisher_exact(table)[1]:.3f}" if variant != variants[0] else "–"
            cells = (*cell, variant, f"{counts[0]}/{len(group)}", counts[1], counts[2], _time(median), tail)
            lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS), help="member forecasts (all)"
    )
    parser.add_argument("--scenarios", nargs="*", default=["medium", "hard"], help="built-in scenarios")
    parser.add_argument("--random", type=int, default=0, help="also random scenarios 0 .. N-1 (0)")
    parser.add_argument("--defenders", type=int, nargs="+", default=[240])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--time-limit-s", type=float, default=300.0)
    parser.add_argument("--has-budget-ms", type=float, default=100.0, help="HAS's update budget (100)")
    reflex = planner_defaults()["reflex_ticks"]
    parser.add_argument(
        "--reflex-ticks", type=int, default=reflex, help=f"ticks of the members forecast (the planner's {reflex})"
    )
    parser.add_argument("--jobs", type=int, default=2, help="episodes at once (each uses one core)")
    parser.add_argument("--json", type=Path, help="also write every row to this file")
    parser.add_argument("--accuracy", action="store_true", help="member forecast errors instead of episodes")
    parser.add_argument("--pull", action="store_true", help="the defenders' reaction to the attacker instead")
    args = parser.parse_args()
    if args.jobs < 1:
        parser.error(f"--jobs must be at least 1, got {args.jobs}")
    if not 1 <= args.reflex_ticks <= 240:
        parser.error(f"--reflex-ticks must be 1 .. 240 (the plan's horizon), got {args.reflex_ticks}")
    names = [*args.scenarios, *(f"random-{i}" for i in range(args.random))]
    if args.pull or args.accuracy:
        measure, table, title = (
            (pull, pull_table, "the defenders' reaction to an attacker running at the target, with against without it")
            if args.pull
            else (
                accuracy,
                accuracy_table,
                f"member forecast error on undisturbed swarms, median over seeds {args.seeds}",
            )
        )
        with ProcessPoolExecutor(args.jobs) as pool:
            rows = list(
                pool.map(measure, [(name, n, seed) for n in args.defenders for name in names for seed in args.seeds])
            )
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))
        print(title)
        print()
        print(table(rows))
        return
    jobs = [
        (name, n, seed, variant, args.time_limit_s, args.has_budget_ms, args.reflex_ticks)
        for n in args.defenders
        for name in names
        for seed in args.seeds
        for variant in args.variants
    ]
    rows = []
    with ProcessPoolExecutor(args.jobs) as pool:
        for row in pool.map(play, jobs):  # each as it comes, so that a run cut short still says what it saw
            rows.append(row)
            where = f"{row['scenario']} {row['defenders']} seed {row['seed']} {row['variant']}"
            print(f"{where}: {row['outcome']}, time {_time(row['time_to_target_s'])} s", file=sys.stderr, flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    limits = f"time limit {args.time_limit_s:g} s, HAS budget {args.has_budget_ms:g} ms"
    print(f"has_cem offline, {limits}, members forecast over {args.reflex_ticks} ticks")
    print()
    print(episodes(rows))
    print()
    print(summary(rows, args.variants))


if __name__ == "__main__":
    main()
