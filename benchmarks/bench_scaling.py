"""How every stage of the graph grows with the swarm (issue "Bigger swarms"): the cost of each stage at 60, 120,
240, 480 and 1000 defenders, p50 / p99 / max, its ratio to the cost at the smallest size measured in the same
run, and the fitted exponent of the growth (the slope of log p50 against log defenders). One core, as each
node runs (numba's threads and BLAS held to one); hard scenario, the swarm patrolling for 20 s first.

Stages, each as its node runs it:

- ``world step``: one tick of the world (the simulator's ``swarm_sim.world.step``);
- ``WorldState``: the state message built and serialized (what the simulator publishes every tick);
- ``PoseArray``: the defenders' poses encoded to CDR (``swarm_sim.views.defender_poses_cdr``, 30 Hz);
- ``HAS update``: one update of the ellipse forecaster after each new sample (every 10 ticks), within the model
  node's budget (``--has-budget-ms``, 100 by default as the node's);
- ``DSS iteration``: one DSS-1 learning iteration on the inferred waypoints;
- ``plan cycle``: a whole cycle of the default planner's sequence search (``dss1_cem``: forecast, hazard,
  cross-entropy rounds within ``--budget-ms``, the interaction-aware re-scoring) with the attacker at the
  swarm's edge, cycles one tick apart, on the true swarm's parameters and waypoints;
- ``plan cycle, unbounded``: the same without the bounds that keep it within its budget at large swarms, the
  baseline in the same run: the forecasts built ``chunk`` ticks a cycle whatever they cost
  (``forecast_share=None``) and the whole swarm re-simulated in the re-scoring (``local_radius=None``).

    python benchmarks/bench_scaling.py [--defenders 60 120 240 480 1000] [--samples 100] [--budget-ms 12]
        [--json FILE] [--png FILE]

Goals at 1000 defenders (issue "Bigger swarms"): the world step, WorldState and PoseArray within a tick
(16.7 ms) together, HAS within its budget, the plan cycle within one tick at p99.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np
from threadpoolctl import threadpool_limits

from attacker_planner.sequence import SequencePlanner
from attacker_planner.sequence_models import DSSSequence
from swarm_infiltration.experiments.sweep import provenance
from swarm_models.dss import DSSModel
from swarm_models.has.forecast import EllipseForecaster
from swarm_msgs_py.convert import WorldArrays
from swarm_msgs_py.runtime import serialize
from swarm_sim import views
from swarm_sim.scenario import load_scenario, tick_stamp_ns
from swarm_sim.world import reset, step

DEFENDERS = (60, 120, 240, 480, 1000)
WARM_TICKS = 1200
"""Ticks the swarm patrols before anything is measured (DSS's observation phase is 1000)."""
STAGES = ("world step", "WorldState", "PoseArray", "HAS update", "DSS iteration", "plan cycle", "plan cycle, unbounded")


def timed(fn: Callable[[], object], samples: int, prepare: Callable[[], object] = lambda: None) -> np.ndarray:
    """Milliseconds of ``samples`` calls of ``fn``, each after an untimed call of ``prepare``, after one
    warm-up of both."""
    out = np.empty(samples + 1)
    for k in range(samples + 1):
        prepare()
        t0 = time.perf_counter()
        fn()
        out[k] = (time.perf_counter() - t0) * 1e3
    return out[1:]


def measure(scenario, n: int, samples: int, budget_ms: float, has_budget_ms: float) -> dict[str, np.ndarray]:
    """Per stage, the milliseconds of ``samples`` runs with ``n`` defenders (module docstring)."""
    world = reset(scenario, n, np.random.default_rng(n), 0.0)
    has = EllipseForecaster(budget_s=has_budget_ms / 1e3)
    dss = DSSModel("dss1", infer_waypoints=True)
    for _ in range(WARM_TICKS):
        world = step(world, np.zeros(2), scenario, 10**9)
        has.observe(world.defender_pos, world.tick)
        dss.observe(world.tick, world.defender_pos, world.defender_vel)
        if world.tick % 10 == 0:
            has.update(time.perf_counter)
    dss.iterate()
    out: dict[str, np.ndarray] = {}
    state = {"world": world}

    def tick() -> None:
        state["world"] = step(state["world"], np.zeros(2), scenario, 10**9)

    out["world step"] = timed(tick, samples * 6)
    stamp = tick_stamp_ns(world.tick)
    out["WorldState"] = timed(lambda: serialize(views.world_state(world, scenario, stamp)), samples)
    out["PoseArray"] = timed(lambda: views.defender_poses_cdr(world, stamp), samples)

    def has_sample() -> None:  # the ticks up to HAS's next sample, observed as the model node does
        for _ in range(has.sample_every):
            tick()
            has.observe(state["world"].defender_pos, state["world"].tick)

    out["HAS update"] = timed(lambda: has.update(time.perf_counter), samples, has_sample)
    out["DSS iteration"] = timed(dss.iterate, max(10, samples // 5))
    out["plan cycle"] = plan_cycles(scenario, state["world"], budget_ms, samples)
    out["plan cycle, unbounded"] = plan_cycles(
        scenario, state["world"], budget_ms, samples, forecast_share=None, local_radius=None
    )
    return out


def plan_cycles(scenario, world, budget_ms: float, cycles: int, **bounds) -> np.ndarray:
    """Milliseconds of ``cycles`` whole cycles of the DSS sequence search, one tick apart, the attacker just
    outside the swarm and facing it (the first 5, which fill the forecast, left out); ``bounds``: the
    :class:`~attacker_planner.sequence_models.DSSSequence` fields of the unbounded baseline."""
    edge = world.defender_pos.mean(axis=0) + [np.ptp(world.defender_pos[:, 0]) / 2 + 40.0, 0.0]
    velocity = np.array([-1.0, 0.0])
    sequence = DSSSequence(SequencePlanner(np.random.default_rng(0), budget_s=budget_ms / 1e3), **bounds)
    estimate = {"params": scenario.boids, "waypoints": scenario.waypoint_array}
    target = np.array(scenario.target, dtype=np.float64)
    times = []
    for _ in range(cycles + 5):
        world = step(world, np.zeros(2), scenario, 10**9)
        snapshot = WorldArrays(world.tick, 0, world.defender_pos, world.defender_vel, edge, velocity, target, 10.0, 6.0)
        t0 = time.perf_counter()
        sequence.observe(world.tick, world.defender_pos, world.defender_vel)
        sequence.plan(snapshot, {**estimate, "current": world.waypoint_index}, time.perf_counter)
        times.append((time.perf_counter() - t0) * 1e3)
    return np.array(times[5:])


def exponent(sizes: list[int], p50: list[float]) -> float:
    """The slope of log p50 against log defenders (least squares)."""
    return float(np.polyfit(np.log(sizes), np.log(p50), 1)[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--defenders", nargs="+", type=int, default=list(DEFENDERS))
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--budget-ms", type=float, default=12.0, help="the plan cycle's budget (the planner's, 12)")
    ap.add_argument("--has-budget-ms", type=float, default=100.0, help="HAS's budget (the model node's, 100)")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--png", type=Path)
    args = ap.parse_args()
    numba.set_num_threads(1)
    threadpool_limits(limits=1)
    scenario = load_scenario("hard")
    sizes = sorted(args.defenders)
    results = {n: measure(scenario, n, args.samples, args.budget_ms, args.has_budget_ms) for n in sizes}
    rows = []
    fits: dict[str, float] = {}
    print(f"{'stage':>21} | {'defenders':>9} | {'p50 ms':>8} | {'p99 ms':>8} | {'max ms':>8} | {'p50 / first':>11}")
    print("-" * 82)
    for stage in STAGES:
        first = float(np.median(results[sizes[0]][stage]))
        for n in sizes:
            values = results[n][stage]
            row = {
                "stage": stage,
                "defenders": n,
                "p50_ms": float(np.median(values)),
                "p99_ms": float(np.percentile(values, 99)),
                "max_ms": float(values.max()),
            }
            rows.append(row)
            print(
                f"{stage:>21} | {n:>9} | {row['p50_ms']:>8.3f} | {row['p99_ms']:>8.3f} | {row['max_ms']:>8.3f} | "
                f"{row['p50_ms'] / first:>10.2f}x"
            )
        fits[stage] = exponent(sizes, [r["p50_ms"] for r in rows if r["stage"] == stage])
        print(f"{stage:>21} | {'exponent':>9} | {fits[stage]:>8.2f}")
        print("-" * 82)
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "commit": provenance(),
                    "args": vars(args) | {"json": str(args.json), "png": str(args.png)},
                    "rows": rows,
                    "exponents": fits,
                },
                indent=1,
            )
        )
    if args.png:
        plot(rows, sizes, fits, args.png)


def plot(rows: list[dict], sizes: list[int], fits: dict[str, float], png: Path) -> None:
    """p50 (line) and p99 (dashed) of every stage against defenders, log-log, with the tick for scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for stage in STAGES:
        mine = [r for r in rows if r["stage"] == stage]
        line = ax.plot(sizes, [r["p50_ms"] for r in mine], marker="o", label=f"{stage} (n^{fits[stage]:.2f})")
        ax.plot(sizes, [r["p99_ms"] for r in mine], linestyle="--", color=line[0].get_color())
    ax.axhline(1000 / 60, color="grey", linewidth=0.8)
    ax.text(sizes[0], 1000 / 60 * 1.1, "one tick (16.7 ms)", color="grey", fontsize=8)
    ax.set(xscale="log", yscale="log", xlabel="defenders", ylabel="ms per call (p50; dashed p99)")
    ax.set_xticks(sizes, [str(n) for n in sizes])
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=120)


if __name__ == "__main__":
    main()
