"""``swarm-infiltration plot DIR``: the paper's figures 5-9 and the results table, from ``DIR/results.csv``.

Every point is a mean over a configuration's episodes with its 99 % interval, labelled with the number of
episodes behind it (for time to target: the successful ones, paper 4.2.2).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from swarm_infiltration.experiments.campaign import (
    LEVEL,
    Config,
    group,
    learning_curves,
    load_results,
    markdown_table,
    mean_interval,
    model_table,
    scenario_order,
    sequence_table,
    success_interval,
    summary_table,
)
from swarm_infiltration.experiments.sweep import RESULTS_FILE

LOG_FILE = "LOG.md"
"""The dated protocols and readings of a results folder, written by people; the page links it where it exists."""


def _label(cfg: Config) -> str:
    """A series' legend: the planner's label, and its parameters where they are not the defaults."""
    extra = cfg.planner.removeprefix(cfg.spec.name)
    return cfg.spec.label + extra


SYMBOLS = {"separation_radius": "r_s", "alignment_radius": "r_a", "cohesion_radius": "r_c"}
FIGURES = {
    "fig5": "fig5_time_to_target.png",
    "fig6": "fig6_time_after_learning.png",
    "fig7": "fig7_success_rate.png",
    "fig8": "fig8_learning_and_coverage.png",
    "fig9": "fig9_processing_time.png",
}


def _scenarios(configs: dict[tuple[str, int, str], Config]) -> list[str]:
    return sorted({key[0] for key in configs}, key=scenario_order)


def _per_scenario(configs, title: str, ylabel: str, point, out: Path) -> None:
    """One panel per scenario, one line per planner, x = defenders; ``point(cfg)`` gives (y, low, high, n)."""
    scenarios = _scenarios(configs)
    fig, axes = plt.subplots(1, len(scenarios), figsize=(5.2 * len(scenarios), 4.2), dpi=110, squeeze=False)
    series = list(dict.fromkeys(key[2] for key in configs))
    for ax, scenario in zip(axes[0], scenarios, strict=True):
        for k, planner in enumerate(series):
            cells = sorted((key[1], cfg) for key, cfg in configs.items() if key[0] == scenario and key[2] == planner)
            xs, ys, lows, highs, ns = [], [], [], [], []
            for defenders, cfg in cells:
                y, low, high, n = point(cfg)
                if n and math.isfinite(y):
                    xs.append(defenders * (1 + 0.015 * (k - (len(series) - 1) / 2)))  # series side by side
                    ys.append(y)
                    lows.append(y - low if math.isfinite(low) else 0.0)
                    highs.append(high - y if math.isfinite(high) else 0.0)
                    ns.append(n)
            if not xs:
                continue
            colour, label = cells[0][1].spec.colour, _label(cells[0][1])
            ax.errorbar(xs, ys, yerr=[lows, highs], marker="o", capsize=3, color=colour, label=label)
            for x, y, n in zip(xs, ys, ns, strict=True):
                ax.annotate(f"{n}", (x, y), textcoords="offset points", xytext=(4, 3), fontsize=7, color=colour)
        ax.set_title(f"{scenario}")
        ax.set_xlabel("defenders")
        ax.set_ylabel(ylabel)
        ax.set_ylim(bottom=0.0)  # times and rates; an interval below 0 is cut at 0
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{title} (mean, {LEVEL:.0%} interval; labels: episodes)")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def _mean_point(column: str):
    def point(cfg: Config) -> tuple[float, float, float, int]:
        values = cfg.values(column)
        mean, half = mean_interval(values)
        return mean, mean - half, mean + half, len(values)

    return point


def _success_point(cfg: Config) -> tuple[float, float, float, int]:
    low, high = success_interval(cfg.successes, cfg.n)
    return cfg.successes / cfg.n, low, high, cfg.n


def _figure8(rows: list[dict[str, Any]], configs, out: Path) -> None:
    """(a) DSS learning curves and (b) HAS ellipse coverage, in the configuration closest to the paper's
    (medium, 100 defenders)."""
    candidates = sorted(
        {(key[0], key[1]) for key, cfg in configs.items() if cfg.spec.learns},
        key=lambda c: (c[0] != "medium", abs(c[1] - 100)),
    )
    fig, (ax_a, ax_b) = plt.subplots(1, 2, figsize=(11, 4.2), dpi=110)
    if candidates:
        scenario, defenders = candidates[0]
        chosen = [r for r in rows if r["scenario"] == scenario and int(r["defenders"]) == defenders]
        learners = [
            cfg for key, cfg in configs.items() if key[:2] == (scenario, defenders) and cfg.spec.model_spec is not None
        ]
        learners = [cfg for cfg in learners if cfg.spec.model_spec.learned and cfg.spec.paper]
        for cfg, style in zip(learners, ("-", "--", ":", "-."), strict=False):
            for name in cfg.spec.model_spec.learned:
                grid, med, q1, q3, n = learning_curves(chosen, cfg.planner, name)
                if n == 0:
                    continue
                label = f"{_label(cfg)} {SYMBOLS.get(name, name)} ({n})"
                line = ax_a.plot(grid, med, style, label=label)[0]
                ax_a.fill_between(grid, q1, q3, color=line.get_color(), alpha=0.15)
        ax_a.set_yscale("symlog", linthresh=1e-3)
        ax_a.set_title(f"(a) DSS learning curves, {scenario}, {defenders} defenders")
        has = next(
            (
                cfg
                for key, cfg in configs.items()
                if key[:2] == (scenario, defenders) and cfg.spec.paper and any(cfg.values("coverage_observed_mean"))
            ),
            None,
        )
        columns = ("coverage_observed_mean", "coverage_1s_mean", "coverage_5s_mean", "coverage_13s_mean")
        data = [has.values(c) for c in columns] if has else []
        if any(data):
            ax_b.boxplot([d if d else [np.nan] for d in data], tick_labels=["observed", "1 s", "5 s", "13 s"])
            ax_b.set_ylim(0, 1.05)
        ax_b.set_title(f"(b) HAS ellipse coverage, {scenario}, {defenders} defenders ({has.n if has else 0})")
    ax_a.set_xlabel("seconds of learning (after waypoint learning)")
    ax_a.set_ylabel("((p̃ - p) / p)², median and quartiles")
    ax_a.grid(alpha=0.3)
    if ax_a.lines:
        ax_a.legend(fontsize=8)
    ax_b.set_ylabel("share of defenders inside the ellipse (episode mean)")
    ax_b.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def _figure9(configs, out: Path) -> None:
    """Processing time per iteration of the model and the planner, in hard (else the hardest scenario)."""
    scenario = _scenarios(configs)[-1]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), dpi=110)
    for ax, column, title in zip(
        axes,
        ("model_cycle_ms_p50", "planner_cycle_ms_p50"),
        ("model: one HAS update / DSS learning iteration", "planner: one decision (paper: 300 rollouts x 800 ticks)"),
        strict=True,
    ):
        for planner in dict.fromkeys(key[2] for key, cfg in configs.items() if cfg.spec.learns):
            cells = sorted((key[1], cfg) for key, cfg in configs.items() if key[0] == scenario and key[2] == planner)
            points = [(d, *mean_interval(cfg.values(column)), len(cfg.values(column))) for d, cfg in cells]
            points = [p for p in points if p[3]]
            if not points:
                continue
            x, y, half, n = zip(*points, strict=True)
            ax.errorbar(
                x,
                y,
                yerr=[h if math.isfinite(h) else 0.0 for h in half],
                marker="o",
                capsize=3,
                color=cells[0][1].spec.colour,
                label=_label(cells[0][1]),
            )
            for xi, yi, ni in zip(x, y, n, strict=True):
                ax.annotate(f"{ni}", (xi, yi), textcoords="offset points", xytext=(4, 3), fontsize=7)
        ax.set_title(f"{title}\n{scenario}", fontsize=9)
        ax.set_xlabel("defenders")
        ax.set_ylabel("ms per iteration (episode median)")
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def plot(folder: Path) -> list[Path]:
    """Write figures 5-9, ``results.md`` (every table) and ``README.md`` (the short page: one row per series)
    into ``folder``; return the files written."""
    rows = load_results(folder)
    if not rows:
        raise ValueError(f"{str(folder / RESULTS_FILE)!r} has no episodes yet")
    configs = group(rows)
    paths = {name: folder / file for name, file in FIGURES.items()}
    _per_scenario(
        configs,
        "Time to reach the target, successful episodes (figure 5)",
        "seconds",
        _mean_point("time_to_target_s"),
        paths["fig5"],
    )
    _per_scenario(
        configs,
        "Time after learning, successful episodes (figure 6)",
        "seconds",
        _mean_point("time_after_learning_s"),
        paths["fig6"],
    )
    _per_scenario(
        configs, "Success rate (figure 7)", "share of episodes reaching the target", _success_point, paths["fig7"]
    )
    _figure8(rows, configs, paths["fig8"])
    _figure9(configs, paths["fig9"])
    table = folder / "results.md"
    table.write_text(
        f"# Results of {len(rows)} episodes\n\n"
        f"Intervals are {LEVEL:.0%} (Wilson for success rates, Student t for means); p values compare each "
        "planner with naive on the same scenario and number of defenders (Fisher's exact test on successes, "
        "Welch's t test on times to target); bold: significant at ρ = 0.01. Times count successful episodes "
        "only; the number in brackets is how many. Paper values are those its text states (its figures give "
        "no numbers).\n\n"
        f"{markdown_table(configs)}\n\n## Sequence search on the same seeds\n\n{sequence_table(configs)}\n\n"
        f"## Model quality\n\n{model_table(configs)}\n\n"
        + "".join(f"![{name}]({path.name})\n" for name, path in paths.items())
    )
    summary = folder / "README.md"
    log = (
        " The protocol of each run, registered before it, and what it showed: [LOG.md](LOG.md), append-only."
        if (folder / LOG_FILE).is_file()
        else ""
    )
    summary.write_text(
        f"# Current results\n\nGenerated by `swarm-infiltration plot` from `{RESULTS_FILE}` ({len(rows)} real-time "
        "episodes); do not edit. A cell is the episodes that reached the target out of those run, and the median "
        "time to target of those that reached it; a series is a planner with its non-default parameters; `code` "
        "is the commit that ran it.\n\n"
        f"{summary_table(configs)}\n\n"
        "Every table, with 99 % intervals and tests against naive and on paired seeds: [results.md](results.md). "
        "Figures 5-9: " + ", ".join(f"[{name}]({path.name})" for name, path in paths.items()) + f".{log}\n"
    )
    return [*paths.values(), table, summary]


def plot_command(args: argparse.Namespace) -> int:
    if not (args.folder / RESULTS_FILE).is_file():
        print(f"swarm-infiltration plot: error: {str(args.folder)!r} has no {RESULTS_FILE}", file=sys.stderr)
        return 2
    try:
        written = plot(args.folder)
    except ValueError as exc:
        print(f"swarm-infiltration plot: error: {exc}", file=sys.stderr)
        return 2
    for path in written:
        print(path)
    return 0
