"""Serialize + deserialize time of a WorldState (numpy in, numpy out) against the same defender data sent as
geometry_msgs/PoseArray, the naive way (issue: message layer). Prints a table; ratio = PoseArray / WorldState.

    python benchmarks/bench_serialization.py [--repeats 200]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from swarm_msgs_py.convert import WorldArrays, pack_world_state, unpack_world_state
from swarm_msgs_py.runtime import deserialize, message_type, serialize

PoseArray = message_type("geometry_msgs/msg/PoseArray")
Pose = message_type("geometry_msgs/msg/Pose")
Point = message_type("geometry_msgs/msg/Point")
Quaternion = message_type("geometry_msgs/msg/Quaternion")


def world(n: int) -> WorldArrays:
    rng = np.random.default_rng(n)
    return WorldArrays(
        1,
        0,
        rng.uniform(0, 1000, (n, 2)),
        rng.normal(size=(n, 2)),
        np.zeros(2),
        np.zeros(2),
        np.array([550.0, 500.0]),
        10.0,
        6.0,
    )


def world_state_round_trip(w: WorldArrays) -> np.ndarray:
    msg = pack_world_state(w)
    return unpack_world_state(deserialize(type(msg), serialize(msg))).defender_pos


def pose_array_message(w: WorldArrays):
    """The naive encoding: one geometry_msgs/Pose per defender (orientation = heading)."""
    headings = np.arctan2(w.defender_vel[:, 1], w.defender_vel[:, 0])
    return PoseArray(
        poses=[
            Pose(position=Point(x=float(x), y=float(y)), orientation=Quaternion(z=math.sin(h / 2), w=math.cos(h / 2)))
            for (x, y), h in zip(w.defender_pos, headings, strict=True)
        ]
    )


def pose_array_positions(msg) -> np.ndarray:
    return np.array([(p.position.x, p.position.y) for p in msg.poses])


def pose_array_round_trip(w: WorldArrays) -> np.ndarray:
    return pose_array_positions(deserialize(PoseArray, serialize(pose_array_message(w))))


def median_us(fn, arg, repeats: int) -> float:
    fn(arg)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        fn(arg)
        times.append(time.perf_counter_ns() - t0)
    return statistics.median(times) / 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    print(f"{'defenders':>9} | {'WorldState us':>13} | {'PoseArray us':>12} | {'ratio':>6}")
    print(f"{'-' * 9}-+-{'-' * 13}-+-{'-' * 12}-+-{'-' * 6}")
    for n in (20, 240, 1000):
        w = world(n)
        np.testing.assert_array_equal(world_state_round_trip(w), w.defender_pos)
        ours = median_us(world_state_round_trip, w, args.repeats)
        naive = median_us(pose_array_round_trip, w, args.repeats)
        print(f"{n:>9} | {ours:>13.1f} | {naive:>12.1f} | {naive / ours:>5.1f}x")


if __name__ == "__main__":
    main()
