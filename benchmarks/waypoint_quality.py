"""Waypoint quality (paper 4.2.1): with 41 defenders patrolling their true waypoints for 10 full laps, the
share of DSS's estimated waypoints that some defender passes within 5 px of, per scenario and seed.

    python benchmarks/waypoint_quality.py [--seeds 20]
"""

from __future__ import annotations

import argparse

import numpy as np

from swarm_models.waypoint_quality import waypoint_quality

PAPER = {"easy": 0.98, "medium": 0.89, "hard": 0.47}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    print(f"{'scenario':>8} | {'paper':>6} | {'ours, mean':>10} | {'min':>6} | {'max':>6} | seeds")
    print(f"{'-' * 8}-+-{'-' * 6}-+-{'-' * 10}-+-{'-' * 6}-+-{'-' * 6}-+------")
    for name, paper in PAPER.items():
        rates = np.array([waypoint_quality(name, seed=seed) for seed in range(args.seeds)])
        print(
            f"{name:>8} | {paper:>6.0%} | {rates.mean():>10.1%} | {rates.min():>6.1%} | {rates.max():>6.1%} "
            f"| {args.seeds}"
        )


if __name__ == "__main__":
    main()
