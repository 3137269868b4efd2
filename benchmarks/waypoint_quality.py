"""Waypoint quality (paper 4.2.1): with 41 defenders patrolling their true waypoints for 10 full laps, the
share of DSS's estimated waypoints that some defender passes within 5 px of (the radius at which the swarm
counts a waypoint reached), per scenario and seed; for the paper's W~ and for our inferred waypoints.

    python benchmarks/waypoint_quality.py [--seeds 20] [--methods centroid inferred] [--beta 10]
"""

from __future__ import annotations

import argparse

import numpy as np

from swarm_models.waypoint_quality import METHODS, waypoint_quality

PAPER = {"easy": 0.98, "medium": 0.89, "hard": 0.47}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    parser.add_argument("--beta", type=float, default=10.0, help="W~'s angle threshold in degrees (10)")
    args = parser.parse_args()
    if not 0.0 <= args.beta <= 180.0:
        parser.error(f"--beta {args.beta} is invalid: expected an angle in degrees within [0, 180]")
    print(f"{'method':>8} | {'scenario':>8} | {'paper':>6} | {'ours, mean':>10} | {'min':>6} | {'max':>6} | seeds")
    print(f"{'-' * 8}-+-{'-' * 8}-+-{'-' * 6}-+-{'-' * 10}-+-{'-' * 6}-+-{'-' * 6}-+------")
    for method in args.methods:
        for name, paper in PAPER.items():
            rates = np.array(
                [waypoint_quality(name, seed=seed, method=method, beta_deg=args.beta) for seed in range(args.seeds)]
            )
            print(
                f"{method:>8} | {name:>8} | {paper:>6.0%} | {rates.mean():>10.1%} | {rates.min():>6.1%} "
                f"| {rates.max():>6.1%} | {args.seeds}"
            )


if __name__ == "__main__":
    main()
