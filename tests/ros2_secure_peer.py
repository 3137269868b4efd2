"""An rclpy peer for the DDS Security checks of tests/test_security.py, run with a real ROS 2's environment:

    python ros2_secure_peer.py talk TOPIC SECONDS TEXT   publish std_msgs/String TEXT on TOPIC at 20 Hz
    python ros2_secure_peer.py talk TOPIC SECONDS TYPE   publish TYPE (pkg/msg/Name, stamped now) at 20 Hz
    python ros2_secure_peer.py listen TOPIC SECONDS      print how many samples of each text arrived (JSON)
    python ros2_secure_peer.py listen TOPIC SECONDS TYPE print how many samples of TYPE (pkg/msg/Name) arrived

Security comes from rcl's variables (ROS_SECURITY_ENABLE, ROS_SECURITY_STRATEGY, ROS_SECURITY_KEYSTORE,
ROS_SECURITY_ENCLAVE_OVERRIDE) as for any ROS 2 node.
"""

import json
import sys
import time
from collections import Counter

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosidl_runtime_py.utilities import get_message
from std_msgs.msg import String


def stamped(node, kind):
    """A message of ``kind`` stamped now (when it has a header)."""
    msg = kind()
    if hasattr(msg, "header"):
        msg.header.stamp = node.get_clock().now().to_msg()
    return msg


def main() -> None:
    mode, topic, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
    typed = len(sys.argv) > 4 and sys.argv[4].count("/") == 2
    text = sys.argv[4] if mode == "talk" and not typed else None
    kind = get_message(sys.argv[4]) if typed else String
    rclpy.init()
    node = rclpy.create_node(f"{mode}er")
    received: Counter[str] = Counter()
    if mode == "talk":
        pub = node.create_publisher(kind, topic, QoSProfile(depth=10))
        node.create_timer(0.05, lambda: pub.publish(String(data=text) if text is not None else stamped(node, kind)))
    else:
        name = sys.argv[4] if kind is not String else None
        count = (lambda msg: received.update([msg.data])) if name is None else (lambda msg: received.update([name]))
        best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)  # matches any writer
        node.create_subscription(kind, topic, count, QoSProfile(depth=10) if name is None else best_effort)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps(received), flush=True)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
