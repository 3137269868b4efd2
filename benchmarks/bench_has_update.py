"""One HAS model update (a new ellipse sample: ARIMA forecasts of all five series with the switch rule) with
240 defenders and 1, 3 and 5 minutes of history, against a cold statsmodels refit of the same five series
(both orders, full history) measured in the same run. Prints median and p95.

    python benchmarks/bench_has_update.py [--updates 60]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from statsmodels.tsa.arima.model import ARIMA

from swarm_models.has.forecast import ORDER_O, ORDER_O_PRIME, EllipseForecaster
from swarm_sim.scenario import TICKS_PER_SECOND, load_scenario
from swarm_sim.world import reset, step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=60)
    parser.add_argument("--cold-fits", type=int, default=3)
    args = parser.parse_args()
    scenario = load_scenario("medium")
    world = reset(scenario, 240, np.random.default_rng(0), 0.0)
    model = EllipseForecaster()
    print(f"{'history':>8} | {'update p50 ms':>13} | {'update p95 ms':>13} | {'cold refit p50 ms':>17} | {'ratio':>6}")
    print("-" * 70)
    for minutes in (1, 3, 5):
        target_tick = minutes * 60 * TICKS_PER_SECOND
        times = []
        while world.tick < target_tick + args.updates * model.sample_every:
            world = step(world, np.zeros(2), scenario, 10**9)
            model.observe(world.defender_pos, world.tick)
            if world.tick % model.sample_every == 0:
                t0 = time.perf_counter()
                updated = model.update()
                if updated and world.tick > target_tick:
                    times.append(time.perf_counter() - t0)
        history = np.array(model.history_)
        cold = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for _ in range(args.cold_fits):
                t0 = time.perf_counter()
                for k in range(history.shape[1]):
                    for order in (ORDER_O, ORDER_O_PRIME):
                        ARIMA(history[:, k], order=order).fit().forecast(model.steps)
                cold.append(time.perf_counter() - t0)
        p50, p95, c50 = np.median(times) * 1e3, np.percentile(times, 95) * 1e3, np.median(cold) * 1e3
        print(f"{minutes:>6} m | {p50:>13.1f} | {p95:>13.1f} | {c50:>17.1f} | {c50 / p50:>5.0f}x")


if __name__ == "__main__":
    main()
