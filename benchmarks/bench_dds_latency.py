"""Two processes on loopback: a publisher node at 60 Hz with 240 defenders, a subscriber in this process.
Reports median and p99 latency (publish to callback, monotonic clock shared by both processes) and messages
lost, for WorldState and, as the baseline in the same run, the same data as geometry_msgs/PoseArray.

    python benchmarks/bench_dds_latency.py [--seconds 30] [--defenders 240] [--rate-hz 60]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np

from swarm_msgs_py.convert import pack_world_state, unpack_world_state
from swarm_msgs_py.runtime import (
    QOS_DEFAULT,
    Context,
    Node,
    ParameterDescriptor,
    ParameterSpec,
    message_type,
    run_node,
    spin_once,
)
from swarm_msgs_py.runtime.discovery import discovery_from_env

sys.path.insert(0, os.path.dirname(__file__))
from bench_serialization import PoseArray, pose_array_message, pose_array_positions, world

WARM_UP_S = 1.0
PARAMETERS = (
    ParameterSpec("defenders", 240, ParameterDescriptor(from_value=0)),
    ParameterSpec("rate_hz", 60.0, ParameterDescriptor(from_value=1.0)),
    ParameterSpec("count", 1800, ParameterDescriptor(from_value=1)),
    ParameterSpec("kind", "world_state", ParameterDescriptor(choices=("world_state", "pose_array"))),
)


class Talker(Node):
    """Publishes ``count`` messages at ``rate_hz`` once a subscriber is matched; stamp = monotonic send time."""

    def __init__(self) -> None:
        super().__init__("latency_talker")
        self.p = self.declare_parameters(PARAMETERS)
        self.world = world(self.p["defenders"])
        cls = message_type("swarm_msgs/msg/WorldState") if self.p["kind"] == "world_state" else PoseArray
        self.pub = self.create_publisher(cls, "/bench/latency", QOS_DEFAULT)
        self.sent = 0
        self.timer = self.create_timer(1.0 / self.p["rate_hz"], self.tick)

    def tick(self) -> None:
        if self.pub.get_subscription_count() == 0 and self.sent == 0:
            return
        self.sent += 1
        world = self.world._replace(tick=self.sent, stamp_ns=time.monotonic_ns())
        if self.p["kind"] == "world_state":
            self.pub.publish(pack_world_state(world))
        else:
            msg = pose_array_message(world)
            sec, nsec = divmod(world.stamp_ns, 1_000_000_000)
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
            msg.header.frame_id = str(world.tick)
            self.pub.publish(msg)
        if self.sent >= self.p["count"]:
            self.context.request_stop()


def measure(kind: str, args: argparse.Namespace) -> tuple[np.ndarray, int, int]:
    count = int(args.seconds * args.rate_hz)
    ctx = Context(args=[], discovery=discovery_from_env())
    node = Node("latency_listener", context=ctx)
    latencies: list[int] = []
    ticks: set[int] = set()

    def on_message(msg) -> None:
        now = time.monotonic_ns()
        if kind == "world_state":
            world = unpack_world_state(msg)
            tick, stamp = world.tick, world.stamp_ns
        else:
            pose_array_positions(msg)
            tick = int(msg.header.frame_id)
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        ticks.add(tick)
        latencies.append(now - stamp)

    cls = message_type("swarm_msgs/msg/WorldState") if kind == "world_state" else PoseArray
    node.create_subscription(cls, "/bench/latency", on_message, QOS_DEFAULT)
    talker = subprocess.Popen(
        [
            sys.executable,
            __file__,
            "--talker",
            "--ros-args",
            "-p",
            f"defenders:={args.defenders}",
            "-p",
            f"rate_hz:={args.rate_hz}",
            "-p",
            f"count:={count}",
            "-p",
            f"kind:={kind}",
        ],
    )
    deadline = time.monotonic() + args.seconds + 60
    while talker.poll() is None and time.monotonic() < deadline:
        spin_once(node, timeout_sec=0.01)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:  # drain what is still in flight
        spin_once(node, timeout_sec=0.01)
    talker.wait(timeout=10)
    ctx.shutdown()
    # The first second is discovery and the reliable handshake, not steady-state latency.
    warm = int(WARM_UP_S * args.rate_hz)
    return np.array(latencies[warm:]) / 1e6, count - len(ticks), count


def main() -> None:
    if "--talker" in sys.argv:
        sys.exit(
            run_node(
                Talker,
                prog="latency_talker",
                description="latency benchmark publisher",
                parameters=PARAMETERS,
                args=[a for a in sys.argv[1:] if a != "--talker"],
            )
        )
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--defenders", type=int, default=240)
    parser.add_argument("--rate-hz", type=float, default=60.0)
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", "77")
    rows = {kind: measure(kind, args) for kind in ("world_state", "pose_array")}
    print(
        f"{args.defenders} defenders at {args.rate_hz:g} Hz for {args.seconds:g} s, loopback, two processes; "
        f"latency after a {WARM_UP_S:g} s warm-up, losses over the whole run"
    )
    print(f"{'message':>11} | {'median ms':>9} | {'p99 ms':>7} | {'max ms':>7} | {'lost':>9} | {'p99 ratio':>9}")
    print(f"{'-' * 11}-+-{'-' * 9}-+-{'-' * 7}-+-{'-' * 7}-+-{'-' * 9}-+-{'-' * 9}")
    base_p99 = np.percentile(rows["world_state"][0], 99)
    for kind, (lat, lost, count) in rows.items():
        p99 = np.percentile(lat, 99)
        print(
            f"{kind:>11} | {np.median(lat):>9.3f} | {p99:>7.3f} | {lat.max():>7.3f} | {lost:>4}/{count:<4} | "
            f"{p99 / base_p99:>8.1f}x"
        )


if __name__ == "__main__":
    main()
