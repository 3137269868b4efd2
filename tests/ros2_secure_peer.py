"""An rclpy peer for the DDS Security checks of tests/test_security.py, run with a real ROS 2's environment:

    python ros2_secure_peer.py talk TOPIC SECONDS TEXT   publish std_msgs/String TEXT on TOPIC at 20 Hz
    python ros2_secure_peer.py listen TOPIC SECONDS      print how many samples of each text arrived (JSON)

Security comes from rcl's variables (ROS_SECURITY_ENABLE, ROS_SECURITY_STRATEGY, ROS_SECURITY_KEYSTORE,
ROS_SECURITY_ENCLAVE_OVERRIDE) as for any ROS 2 node.
"""

import json
import sys
import time
from collections import Counter

import rclpy
from rclpy.qos import QoSProfile
from std_msgs.msg import String


def main() -> None:
    mode, topic, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
    text = sys.argv[4] if mode == "talk" else None
    rclpy.init()
    node = rclpy.create_node(f"{mode}er")
    received: Counter[str] = Counter()
    if mode == "talk":
        pub = node.create_publisher(String, topic, QoSProfile(depth=10))
        node.create_timer(0.05, lambda: pub.publish(String(data=text)))
    else:
        node.create_subscription(String, topic, lambda msg: received.update([msg.data]), QoSProfile(depth=10))
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps(received), flush=True)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
