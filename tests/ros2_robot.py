"""A robot for ``tests/test_ros2.py``, written as a ROS 2 user would write one with rclpy: it talks to our model
and planner nodes only through the robot-style topics of ARCHITECTURE.md section 11 under its own names
(:data:`TOPICS`, in the ``map`` frame), in metres, stamped with its own clock, at its own 50 Hz.

The swarm is our pure world core (``swarm_sim.world``), stepped as the robot's clock goes (60 ticks per second),
seen through a noisy, lossy sensor without identities (``swarm_sim.sensing``). The robot is velocity-controlled:
it takes velocity commands (m/s) and its low-level controller turns the commanded velocity into the world's
acceleration within the attacker's limits. Every 20 ms it publishes its odometry and detections; the target
goes out once as a latched goal. It prints one JSON line with the outcome and exits.

    python ros2_robot.py SCENARIO DEFENDERS SEED TIME_LIMIT_S
"""

from __future__ import annotations

import json
import sys

import numpy as np
import rclpy
from geometry_msgs.msg import Pose, PoseArray, PoseStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from swarm_sim.scenario import PX_S_PER_VELOCITY, TICKS_PER_SECOND, load_scenario
from swarm_sim.sensing import SensingModel, SensingParams
from swarm_sim.world import reset, step

METRES_PER_PX = 0.05
RATE_HZ = 50.0
MAX_ACCEL = 0.1
"""The attacker's acceleration limit, px per tick per tick (what the planner on a model assumes)."""
SENSOR = SensingParams(sigma_px=1.0, detection_probability=0.95, identities=False)
COMMAND_TIMEOUT_S = 0.5
FRAME = "map"
TOPICS = {
    "detections": "/robot/tracker/detections",
    "odom": "/robot/odom",
    "goal": "/goal_pose",
    "cmd_vel": "/robot/cmd_vel",
}
"""The robot's own topic names (``robot.launch.py`` remaps the nodes' names onto them)."""


class Robot(Node):
    def __init__(self, scenario: str, defenders: int, seed: int, limit_s: float) -> None:
        super().__init__("robot")
        self.scenario = load_scenario(scenario)
        self.world = reset(self.scenario, defenders, np.random.default_rng(seed))
        self.sensor = SensingModel(SENSOR, np.random.default_rng(seed + 1))
        self.limit_ticks = round(limit_s * TICKS_PER_SECOND)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        self.detections = self.create_publisher(PoseArray, TOPICS["detections"], reliable)
        self.odom = self.create_publisher(Odometry, TOPICS["odom"], reliable)
        self.goal = self.create_publisher(PoseStamped, TOPICS["goal"], latched)
        self.create_subscription(Twist, TOPICS["cmd_vel"], self.on_cmd_vel, QoSProfile(depth=1))
        self.velocity_cmd: np.ndarray | None = None
        self.cmd_at = None
        self.commands = 0
        self.start = self.get_clock().now()
        self.publish_goal()
        self.create_timer(1.0 / RATE_HZ, self.on_timer)

    def on_cmd_vel(self, msg: Twist) -> None:
        self.velocity_cmd = np.array([msg.linear.x, msg.linear.y])
        self.cmd_at = self.get_clock().now()
        self.commands += 1

    def accel(self) -> np.ndarray:
        """The low-level velocity controller: the acceleration that brings the velocity nearest the command."""
        now = self.get_clock().now()
        if self.velocity_cmd is None or (now - self.cmd_at).nanoseconds > COMMAND_TIMEOUT_S * 1e9:
            return np.zeros(2)
        desired = self.velocity_cmd / (METRES_PER_PX * PX_S_PER_VELOCITY)
        v = self.world.attacker_vel
        speed = float(np.hypot(*v))
        u = desired - (v / speed if speed > 1.0 else v)
        norm = float(np.hypot(*u))
        return u * (MAX_ACCEL / norm) if norm > MAX_ACCEL else u

    def on_timer(self) -> None:
        now = self.get_clock().now()
        due = (now - self.start).nanoseconds * TICKS_PER_SECOND // 10**9
        while self.world.tick < due and self.world.outcome is None:
            self.world = step(self.world, self.accel(), self.scenario, self.limit_ticks)
        if self.world.outcome is not None:
            print(json.dumps({"outcome": str(self.world.outcome), "ticks": self.world.tick, "cmd_vel": self.commands}))
            raise SystemExit(0)
        stamp = now.to_msg()
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, FRAME, FRAME
        x, y = self.world.attacker_pos * METRES_PER_PX
        odom.pose.pose.position.x, odom.pose.pose.position.y = float(x), float(y)
        odom.pose.pose.orientation.w = 1.0
        vx, vy = self.world.attacker_vel * PX_S_PER_VELOCITY * METRES_PER_PX
        odom.twist.twist.linear.x, odom.twist.twist.linear.y = float(vx), float(vy)
        self.odom.publish(odom)
        self.sensor.sense(now.nanoseconds, self.world.attacker_pos, self.world.defender_pos)
        for frame in self.sensor.arrived(now.nanoseconds):
            msg = PoseArray()
            msg.header.stamp, msg.header.frame_id = stamp, FRAME
            for px, py in frame.positions * METRES_PER_PX:
                pose = Pose()
                pose.position.x, pose.position.y = float(px), float(py)
                pose.orientation.w = 1.0
                msg.poses.append(pose)
            self.detections.publish(msg)

    def publish_goal(self) -> None:
        goal = PoseStamped()
        goal.header.stamp, goal.header.frame_id = self.get_clock().now().to_msg(), FRAME
        goal.pose.position.x, goal.pose.position.y = (float(c) * METRES_PER_PX for c in self.scenario.target)
        goal.pose.orientation.w = 1.0
        self.goal.publish(goal)


def main() -> None:
    scenario, defenders, seed, limit_s = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
    rclpy.init()
    robot = Robot(scenario, defenders, seed, limit_s)
    try:
        rclpy.spin(robot)
    except SystemExit:
        pass
    finally:
        robot.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
