"""HAS in real time on any swarm: the update time of the ellipse forecaster (paper 3.1) when it is called at
every sample (every 10 ticks, 167 ms of sim time) for the first 2200 ticks of a swarm, at 60, 120 and 240
defenders, on the built-in scenarios and on random ones (:mod:`swarm_sim.random_scenario`), without a
budget (every sample one update, in order: the baseline) and with the model node's budget (``--budget-ms``:
fits stop at the deadline, a late update jumps to the newest sample), one BLAS thread as in the node. Per
swarm: update p50 / p99 / max, updates over 167 ms and over 1 s, the predicted ellipses' coverage of the
defenders 1, 5 and 13 s ahead (the accuracy a budget must not cost), the predicted centre's distance from
the swarm's mean 1 s ahead and the observed ellipse's median semi-major axis (a swarm that clumps into a few
pixels is covered by nothing a few pixels off). Then the medians over the random scenarios.

    python benchmarks/bench_has_realtime.py [--random 20] [--defenders 60 120 240] [--budget-ms 100]
        [--builtins medium hard] [--ticks 2200]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from swarm_models.has.ellipse import Ellipse, coverage
from swarm_models.has.forecast import EllipseForecaster
from swarm_sim.random_scenario import random_scenario
from swarm_sim.scenario import TICKS_PER_SECOND, load_scenario
from swarm_sim.world import reset, step

LEADS = (60, 300, 780)
SAMPLE_S = 10 / TICKS_PER_SECOND


def measure(scenario, defenders: int, ticks: int, budget_s: float) -> dict[str, float]:
    """Update times (ms) and predicted coverage of one swarm, with the budget (clock) or without (0)."""
    world = reset(scenario, defenders, np.random.default_rng(0), 0.0)
    model = EllipseForecaster(budget_s=budget_s)
    clock = time.perf_counter if budget_s > 0 else None
    spans, made, covered, centre_error, axes = [], {}, {lead: [] for lead in LEADS}, [], []
    busy_until = 0.0  # sim seconds: a late update makes the next samples wait, as in the node
    while world.tick < ticks:
        world = step(world, np.zeros(2), scenario, 10**9)
        model.observe(world.defender_pos, world.tick)
        for lead in LEADS:
            forecast = made.get(world.tick - lead)
            if forecast is not None:
                covered[lead].append(coverage(world.defender_pos, Ellipse(*forecast[lead - 1])))
                if lead == LEADS[0]:
                    centre_error.append(float(np.hypot(*(forecast[lead - 1][:2] - world.defender_pos.mean(axis=0)))))
        now = world.tick / TICKS_PER_SECOND
        if world.tick % model.sample_every == 0 and (clock is None or now >= busy_until):
            t0 = time.perf_counter()
            if model.update(clock):
                spent = time.perf_counter() - t0
                spans.append(spent)
                busy_until = now + spent
                made[world.tick] = model.predict()
                axes.append(model.history_[-1][2])
    ms = np.array(spans) * 1e3
    return {
        "p50": float(np.median(ms)),
        "p99": float(np.percentile(ms, 99)),
        "max": float(ms.max()),
        "late": int(np.sum(ms > SAMPLE_S * 1e3)),
        "over_1s": int(np.sum(ms > 1e3)),
        **{f"cov_{lead // TICKS_PER_SECOND}s": float(np.mean(covered[lead])) for lead in LEADS},
        "err_1s": float(np.median(centre_error)),
        "a": float(np.median(axes)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--random", type=int, default=20, help="random scenarios, seeds 0.. (20)")
    parser.add_argument("--builtins", nargs="*", default=["medium", "hard"])
    parser.add_argument("--defenders", nargs="+", type=int, default=[60, 120, 240])
    parser.add_argument("--budget-ms", type=float, default=100.0)
    parser.add_argument("--ticks", type=int, default=2200)
    args = parser.parse_args()
    swarms = [(name, load_scenario(name)) for name in args.builtins]
    swarms += [(f"random-{seed}", random_scenario(seed)) for seed in range(args.random)]
    modes = (("no budget", 0.0), (f"budget {args.budget_ms:g} ms", args.budget_ms / 1e3))
    print(
        f"{'swarm':>10} | {'n':>3} | {'mode':>14} | {'p50 ms':>7} | {'p99 ms':>7} | {'max ms':>7} | "
        f"{'>167ms':>6} | {'>1s':>3} | {'cov 1s':>6} | {'cov 5s':>6} | {'cov 13s':>7} | {'err 1s px':>9} | "
        f"{'a px':>5} | p99 ratio"
    )
    print("-" * 120)
    rows = []
    with threadpool_limits(1):
        for name, scenario in swarms:
            for n in args.defenders:
                base = None
                for mode, budget in modes:
                    r = measure(scenario, n, args.ticks, budget)
                    base = base or r
                    rows.append((name, n, mode, r))
                    print(
                        f"{name:>10} | {n:>3} | {mode:>14} | {r['p50']:>7.0f} | {r['p99']:>7.0f} | {r['max']:>7.0f} | "
                        f"{r['late']:>6} | {r['over_1s']:>3} | {r['cov_1s']:>6.2f} | {r['cov_5s']:>6.2f} | "
                        f"{r['cov_13s']:>7.2f} | {r['err_1s']:>9.1f} | {r['a']:>5.1f} | "
                        f"{base['p99'] / r['p99']:>8.2f}x",
                        flush=True,
                    )
    print()
    print("medians over the random scenarios:")
    for n in args.defenders:
        for mode, _ in modes:
            group = [r for name, m, md, r in rows if name.startswith("random") and m == n and md == mode]
            if group:
                med = {k: float(np.median([r[k] for r in group])) for k in group[0]}
                print(
                    f"{n:>3} defenders, {mode}: p50 {med['p50']:.0f} / p99 {med['p99']:.0f} / max {med['max']:.0f} "
                    f"ms, {med['late']:.0f} late, {med['over_1s']:.0f} over 1 s; coverage {med['cov_1s']:.2f} / "
                    f"{med['cov_5s']:.2f} / {med['cov_13s']:.2f}; centre error 1 s ahead {med['err_1s']:.1f} px"
                )


if __name__ == "__main__":
    main()
