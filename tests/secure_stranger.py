"""A peer of our own runtime for tests/test_secure_episode.py, secured (or not) by rcl's variables in its
environment as any of our nodes is:

    python secure_stranger.py hostile SECONDS DEFENDERS   HostilePeer's rounds, 30 a second (the huge ones every
                                                          5 s), without waiting to hear the episode; prints
                                                          the messages sent (JSON)
    python secure_stranger.py command SECONDS             a publisher of /attacker/cmd_accel, then plausible
                                                          commands at 60 Hz; prints whether it was refused (JSON)
"""

import json
import sys
import time

from swarm_infiltration.faults.hostile import HostilePeer
from swarm_msgs_py.convert import AccelStamped, header
from swarm_msgs_py.runtime import Node, UsageError, init, shutdown, spin_once
from swarm_msgs_py.topics import BY_NAME


def main() -> int:
    mode, seconds = sys.argv[1], float(sys.argv[2])
    try:
        init([])
    except UsageError as exc:
        print(json.dumps({"error": str(exc)}), flush=True)
        return 2
    node = Node(f"stranger_{mode}")
    end, due = time.monotonic() + seconds, 0.0
    if mode == "hostile":
        peer = HostilePeer(node, huge_every=150, defenders=int(sys.argv[3]))
        while time.monotonic() < end:
            spin_once(node, timeout_sec=0.002)
            if time.monotonic() >= due:
                due = time.monotonic() + 1 / 30
                peer.publish_round()
        print(json.dumps({"rounds": peer.rounds, "sent": sum(peer.sent.values())}), flush=True)
    else:
        try:
            pub = node.create_publisher(AccelStamped, "/attacker/cmd_accel", BY_NAME["/attacker/cmd_accel"].qos)
        except Exception as exc:  # what DDS Security's access control says, whatever the binding raises
            print(json.dumps({"refused": f"{type(exc).__name__}: {exc}"}), flush=True)
            shutdown()
            return 0
        sent = 0
        while time.monotonic() < end:
            spin_once(node, timeout_sec=0.002)
            if time.monotonic() >= due:
                due = time.monotonic() + 1 / 60
                msg = AccelStamped(header=header(time.time_ns()))
                msg.accel.linear.x = 1.0
                pub.publish(msg)
                sent += 1
        print(json.dumps({"sent": sent}), flush=True)
    shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
