"""DSS learning curves (paper figure 8a): normalised squared error of each learned parameter over 60 s of learning
in medium with 100 defenders (``swarm_models.learning_curve``), on 10 seeds; then how many seeds end within
10 % of the truth; with the inferred waypoints (ours) and with the paper's W~ (``centroid``).

    python benchmarks/dss_learning_curves.py [--seeds 10] [--variants dss1 dss3] [--waypoints inferred centroid]
                                             [--jobs 2]
"""

from __future__ import annotations

import argparse
import itertools
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numba
import numpy as np

from swarm_models.dss import VARIANTS
from swarm_models.learning_curve import learning_curve

REPORT_SECONDS = (0, 1, 5, 10, 20, 30, 60)
WAYPOINTS = ("inferred", "centroid")


def _curve(variant: str, seed: int, inferred: bool) -> dict[str, np.ndarray]:
    return learning_curve(variant, seed, infer_waypoints=inferred)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--variants", nargs="+", choices=tuple(VARIANTS), default=list(VARIANTS))
    parser.add_argument("--waypoints", nargs="+", choices=WAYPOINTS, default=list(WAYPOINTS))
    parser.add_argument("--jobs", type=int, default=2, help="worker processes")
    args = parser.parse_args()
    tasks = [
        (variant, seed, waypoints == "inferred")
        for waypoints in args.waypoints
        for variant in args.variants
        for seed in range(args.seeds)
    ]
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(args.jobs, mp_context=spawn, initializer=numba.set_num_threads, initargs=(1,)) as pool:
        curves = dict(zip(tasks, pool.map(_curve, *zip(*tasks, strict=True)), strict=True))
    within = 0.1**2
    header = " | ".join(f"NSE@{s:>2}s" for s in REPORT_SECONDS)
    print(f"{'waypoints':>9} | {'variant':>7} | {'parameter':>17} | {header} | within 10 % | final NSE per seed")
    print("-" * (60 + 10 * len(REPORT_SECONDS) + 12 * args.seeds))
    for waypoints, variant in itertools.product(args.waypoints, args.variants):
        inferred = waypoints == "inferred"
        for name in VARIANTS[variant].learned:
            errors = np.stack([curves[variant, seed, inferred][name] for seed in range(args.seeds)])
            medians = " | ".join(f"{np.median(errors[:, s]):>7.4f}" for s in REPORT_SECONDS)
            final = errors[:, -1]
            hits = int(np.sum(final <= within))
            print(
                f"{waypoints:>9} | {variant:>7} | {name:>17} | {medians} | {hits:>4} of {args.seeds:<2} | "
                + " ".join(f"{e:.4f}" for e in final)
            )
    print("NSE columns: median over seeds of ((p~ - p) / p)^2 after that many seconds of learning.")


if __name__ == "__main__":
    main()
