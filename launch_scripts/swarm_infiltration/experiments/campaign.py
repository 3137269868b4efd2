"""Statistics of a sweep's results (paper 4.2): per configuration, the success rate with its 99 % Wilson
interval, the time to target over successful episodes only with its 99 % t interval, and significance
tests against the naive planner at ρ = 0.01 (Fisher's exact test on success counts, Welch's t test on
times); and the markdown table that puts them next to the values the paper's text reports."""

from __future__ import annotations

import csv
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats
from statsmodels.stats.proportion import proportion_confint

from attacker_planner.registry import PlannerSpec, planners
from attacker_planner.registry import planner as planner_spec
from swarm_infiltration.experiments.sweep import COLUMNS, LEARNED, RESULTS_FILE

LEVEL = 0.99
"""Confidence level of every interval, and 1 - ρ of every test (paper 4.2: ρ = 0.01)."""
RHO = 1.0 - LEVEL
TEXT = {
    "key",
    "scenario",
    "planner",
    "series",
    "params",
    "outcome",
    "learning_curve",
    "host",
    "version",
    "commit",
    "finished_at",
}
NUMERIC = set(COLUMNS) - TEXT
BUILT_IN = ("easy", "medium", "hard")
PAPER_TIME_S = "≈ 60"
"""Paper 4.2.2 (figure 5's text): HAS, DSS-1 and DSS-3 (the planners registered as ``paper``) reach the target
in about 60 s in every scenario."""
PAPER_HARD_60 = {"success": "≤ 75 %", "time": "≈ 55"}
"""Paper 4.2.3: in hard with 60 defenders "our algorithms obtain up to 75 % success rate, and reach the target
in around 55 s"."""


def _value(column: str, text: str) -> Any:
    if column == "learning_curve":
        return json.loads(text) if text else {}
    if column in NUMERIC:
        return float(text) if text != "" else None
    return text


def load_results(folder: Path) -> list[dict[str, Any]]:
    """The rows of ``folder/results.csv`` with numbers as floats (``None`` where empty)."""
    with (folder / RESULTS_FILE).open(newline="") as stream:
        reader = csv.DictReader(stream)
        missing = set(COLUMNS) - set(reader.fieldnames or [])
        if missing:
            raise ValueError(f"{str(folder / RESULTS_FILE)!r} lacks the columns {', '.join(sorted(missing))}")
        return [{k: _value(k, v) for k, v in row.items()} for row in reader]


def mean_interval(values: list[float]) -> tuple[float, float]:
    """Mean and half-width of its 99 % Student t interval (NaN half-width below two values)."""
    arr = np.asarray(values, dtype=np.float64)
    if len(arr) == 0:
        return math.nan, math.nan
    if len(arr) < 2:
        return float(arr.mean()), math.nan
    half = stats.t.ppf(0.5 + LEVEL / 2, len(arr) - 1) * arr.std(ddof=1) / math.sqrt(len(arr))
    return float(arr.mean()), float(half)


def success_interval(successes: int, n: int) -> tuple[float, float]:
    """99 % Wilson score interval of a success rate."""
    low, high = proportion_confint(successes, n, alpha=RHO, method="wilson")
    return float(low), float(high)


@dataclass
class Config:
    """The episodes of one (scenario, defenders, series) configuration: a series is a planner with its
    non-default parameters (:func:`swarm_infiltration.experiments.sweep.series_name`)."""

    scenario: str
    defenders: int
    planner: str
    rows: list[dict[str, Any]] = field(default_factory=list)

    @property
    def spec(self) -> PlannerSpec:
        """The registered planner of this series."""
        return planner_spec(self.rows[0]["planner"])

    @property
    def n(self) -> int:
        return len(self.rows)

    @property
    def successes(self) -> int:
        return int(sum(r["success"] for r in self.rows))

    def values(self, column: str) -> list[float]:
        return [r[column] for r in self.rows if r[column] is not None]

    @property
    def code(self) -> str:
        """The commits that ran this series' episodes (short; ``unrecorded`` for rows from before provenance)."""
        return ", ".join(sorted({short_commit(r.get("commit") or "") for r in self.rows}))


def short_commit(commit: str) -> str:
    """A results row's ``commit`` as a table shows it: 7 hex digits (and ``+dirty``), the installed version as
    recorded, ``unrecorded`` where the row predates provenance."""
    if not commit:
        return "unrecorded"
    head, dirty, _ = commit.partition("+dirty")
    if len(head) == 40 and all(c in "0123456789abcdef" for c in head):
        return head[:7] + dirty
    return commit


def scenario_order(name: str) -> tuple[int, str]:
    """Built-in scenarios by difficulty, then scenario files by name."""
    return (BUILT_IN.index(name) if name in BUILT_IN else len(BUILT_IN), name)


def group(rows: list[dict[str, Any]]) -> dict[tuple[str, int, str], Config]:
    """Configurations keyed by (scenario, defenders, planner): by difficulty, defenders, then planner."""
    out: dict[tuple[str, int, str], Config] = {}
    for row in rows:
        key = (row["scenario"], int(row["defenders"]), row.get("series") or row["planner"])
        out.setdefault(key, Config(*key)).rows.append(row)
    order = {p: i for i, p in enumerate(planners())}

    def rank(item: tuple[tuple[str, int, str], Config]) -> tuple:
        (scenario, defenders, series), cfg = item
        return (scenario_order(scenario), defenders, order.get(cfg.rows[0]["planner"], len(order)), series)

    return dict(sorted(out.items(), key=rank))


def baseline_of(configs: dict[tuple[str, int, str], Config], scenario: str, defenders: int) -> Config | None:
    """The cell's episodes of the registry's baseline planner (the one the others are tested against)."""
    base = next((name for name, spec in planners().items() if spec.baseline), None)
    return configs.get((scenario, defenders, base)) if base is not None else None


def fisher_p(ours: Config, naive: Config) -> float:
    """Two-sided Fisher exact test of equal success rates."""
    table = [[ours.successes, ours.n - ours.successes], [naive.successes, naive.n - naive.successes]]
    return float(stats.fisher_exact(table).pvalue)


def welch_p(a: list[float], b: list[float]) -> float:
    """Two-sided Welch t test of equal means (NaN with fewer than two values on a side or no variance)."""
    if len(a) < 2 or len(b) < 2 or (np.std(a) == 0 and np.std(b) == 0):
        return math.nan
    with warnings.catch_warnings():  # near-identical samples (the same straight run every time) are fine
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(stats.ttest_ind(a, b, equal_var=False).pvalue)


def _fmt(value: float, digits: int = 1) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _p(value: float, difference: str) -> str:
    """A p value, bold when significant at ρ, with the difference it tests (ours minus naive)."""
    if not math.isfinite(value):
        return "–"
    return (f"**{value:.3f}**" if value <= RHO else f"{value:.3f}") + f" ({difference})"


def _mean_ci(values: list[float]) -> str:
    mean, half = mean_interval(values)
    if not values:
        return "–"
    return f"{mean:.1f} ± {_fmt(half)} ({len(values)})"


def markdown_table(configs: dict[tuple[str, int, str], Config]) -> str:
    """Outcomes per configuration, ours next to the paper's reported values, with tests against naive."""
    lines = [
        "| scenario | defenders | planner | episodes | success [99 % CI] | paper success | p vs naive "
        "| time to target s, mean ± 99 % CI (successes) | paper time | p vs naive "
        "| time after learning s | decisions/s | planner ms/cycle | model ms/iteration | tick overruns | code |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (scenario, defenders, planner), cfg in configs.items():
        naive = baseline_of(configs, scenario, defenders)
        low, high = success_interval(cfg.successes, cfg.n)
        vs_naive = naive is not None and naive is not cfg
        times = cfg.values("time_to_target_s")
        paper = cfg.spec.paper and planner == cfg.spec.name  # the paper's planner with its own settings
        hard_60 = (scenario, defenders) == ("hard", 60) and paper
        paper_success = PAPER_HARD_60["success"] if hard_60 else ""
        paper_time = PAPER_TIME_S if paper else ""
        if hard_60:
            paper_time = PAPER_HARD_60["time"]
        naive_times = naive.values("time_to_target_s") if vs_naive else []
        success_gap = f"{cfg.successes / cfg.n - naive.successes / naive.n:+.0%}" if vs_naive else ""
        time_gap = f"{np.mean(times) - np.mean(naive_times):+.1f} s" if times and naive_times else ""
        decisions = mean_interval(cfg.values("decisions_per_s"))[0]
        planner_ms = mean_interval(cfg.values("planner_cycle_ms_p50"))[0]
        model_ms = mean_interval(cfg.values("model_cycle_ms_p50"))[0]
        lines.append(
            f"| {scenario} | {defenders} | {planner} | {cfg.n} "
            f"| {cfg.successes / cfg.n:.0%} [{low:.0%}, {high:.0%}] | {paper_success} "
            f"| {_p(fisher_p(cfg, naive), success_gap) if vs_naive else ''} "
            f"| {_mean_ci(times)} | {paper_time} "
            f"| {_p(welch_p(times, naive_times), time_gap) if vs_naive else ''} "
            f"| {_mean_ci(cfg.values('time_after_learning_s'))} | {_fmt(decisions)} | {_fmt(planner_ms, 2)} "
            f"| {_fmt(model_ms, 2)} | {int(sum(cfg.values('tick_overruns')))} | {cfg.code} |"
        )
    return "\n".join(lines)


def summary_table(configs: dict[tuple[str, int, str], Config]) -> str:
    """One row per series: successes and median time to target in each (scenario, defenders) cell and over all
    of them, and the code that ran it."""
    cells = list(dict.fromkeys((scenario, defenders) for scenario, defenders, _ in configs))
    series = list(dict.fromkeys(name for _, _, name in configs))
    lines = [
        "| series | " + " | ".join(f"{s}/{d}" for s, d in cells) + " | all | code |",
        "|---|" + "---|" * (len(cells) + 2),
    ]
    for name in series:
        mine = [configs.get((s, d, name)) for s, d in cells]
        present = [cfg for cfg in mine if cfg is not None]
        pooled = Config("all", 0, name, [r for cfg in present for r in cfg.rows])
        entries = [_success_median(cfg) if cfg is not None else "–" for cfg in mine]
        lines.append(f"| {name} | {' | '.join(entries)} | {_success_median(pooled)} | {pooled.code} |")
    return "\n".join(lines)


def _success_median(cfg: Config) -> str:
    times = cfg.values("time_to_target_s")
    return f"{cfg.successes}/{cfg.n}" + (f", {np.median(times):.1f} s" if times else "")


def paired(ours: Config, other: Config) -> tuple[Config, Config]:
    """The two configurations restricted to the seeds both ran (the attacker's start is paired by seed)."""
    seeds = {r["seed"] for r in ours.rows} & {r["seed"] for r in other.rows}
    return (
        Config(ours.scenario, ours.defenders, ours.planner, [r for r in ours.rows if r["seed"] in seeds]),
        Config(other.scenario, other.defenders, other.planner, [r for r in other.rows if r["seed"] in seeds]),
    )


def sequence_table(configs: dict[tuple[str, int, str], Config]) -> str:
    """Each planner registered with ``compared_with`` (the sequence search: DSS-1 and naive_flee) against
    those planners on the same seeds (Fisher's exact test)."""
    compared = tuple(dict.fromkeys(name for cfg in configs.values() for name in cfg.spec.compared_with))
    lines = [
        "| scenario | defenders | planner | success | median time to target s | "
        + " | ".join(f"vs {b}: success, p" for b in compared)
        + " |",
        "|---|---|---|---|---|" + "---|" * len(compared),
    ]
    for (scenario, defenders, planner), cfg in configs.items():
        if not cfg.spec.compared_with:
            continue
        times = cfg.values("time_to_target_s")
        cells = []
        for name in compared:
            other = configs.get((scenario, defenders, name))
            if other is None:
                cells.append("–")
                continue
            ours, theirs = paired(cfg, other)
            gap = f"{ours.successes - theirs.successes:+d}"
            cells.append(
                f"{ours.successes}/{ours.n} against {theirs.successes}/{theirs.n}, {_p(fisher_p(ours, theirs), gap)}"
            )
        median = f"{np.median(times):.1f}" if times else "–"
        lines.append(
            f"| {scenario} | {defenders} | {planner} | {cfg.successes}/{cfg.n} | {median} | {' | '.join(cells)} |"
        )
    return "\n".join(lines)


def model_table(configs: dict[tuple[str, int, str], Config]) -> str:
    """HAS ellipse coverage and DSS final normalised squared errors per configuration (paper figure 8)."""
    lines = [
        "| scenario | defenders | planner | episodes | observed ellipse coverage | predicted 1 s | 5 s | 13 s "
        "| final ((p̃ - p) / p)² r_s | r_a | r_c |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (scenario, defenders, planner), cfg in configs.items():
        if not cfg.spec.learns:
            continue
        cover = [
            _fmt(mean_interval(cfg.values(c))[0], 2)
            for c in ("coverage_observed_mean", "coverage_1s_mean", "coverage_5s_mean", "coverage_13s_mean")
        ]
        nse = [_fmt(float(np.median(v)), 4) if (v := cfg.values(f"nse_final_{n}")) else "–" for n in LEARNED]
        lines.append(f"| {scenario} | {defenders} | {planner} | {cfg.n} | {' | '.join(cover)} | {' | '.join(nse)} |")
    lines.append(
        "\nPaper (4.2.2, figure 8b, medium with 100 defenders): observed ellipses always cover more than 90 % of "
        "the defenders, predicted ones at least 60 %. Coverage is the mean share over an episode; the DSS "
        "errors are the median over episodes."
    )
    return "\n".join(lines)


def learning_curves(rows: list[dict[str, Any]], planner: str, name: str, step_s: float = 1.0) -> tuple:
    """Median and quartiles over episodes of a parameter's normalised squared error, per second of learning."""
    curves = [
        r["learning_curve"][name]
        for r in rows
        if (r.get("series") or r["planner"]) == planner and name in r["learning_curve"]
    ]
    if not curves:
        return np.array([]), np.array([]), np.array([]), np.array([]), 0
    end = max(c[-1][0] for c in curves)
    grid = np.append(np.arange(0.0, end, step_s), end)
    held = []
    for curve in curves:
        t, v = np.asarray(curve, dtype=np.float64).T
        index = np.searchsorted(t, grid, side="right") - 1  # the estimate in force at each time
        held.append(np.where((index >= 0) & (grid <= t[-1]), v[np.clip(index, 0, None)], np.nan))
    data = np.array(held)
    counts = np.sum(np.isfinite(data), axis=0)
    keep = counts > 0
    q1, med, q3 = np.nanpercentile(data[:, keep], [25, 50, 75], axis=0)
    return grid[keep], med, q1, q3, len(curves)
