"""The attacker on a robot (ARCHITECTURE.md section 11; docs/sensing.md): ``ros2 launch attacker_planner
robot.launch.py [planner:=dss1_cem] [frame_id:=map] [metres_per_px:=0.05] [detections:=/robot/tracker/detections]
[odom:=/robot/odom] [goal:=/goal_pose] [cmd_vel:=/robot/cmd_vel] [sensor_sigma_px:=2.0] ...``.

Starts the model (for a planner on a model) and the planner with ``input:=detections``: they take the robot's
detections (geometry_msgs/PoseArray), odometry (nav_msgs/Odometry) and goal (geometry_msgs/PoseStamped, latched)
in metres in ``frame_id``, and the planner commands the robot on ``cmd_vel`` (geometry_msgs/Twist, m/s) and on
/attacker/cmd_accel (geometry_msgs/AccelStamped, m/s²). Each topic argument remaps the node's own name for it.
"""

from __future__ import annotations

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from attacker_planner.registry import DEFAULT_PLANNER, planners
from attacker_planner.registry import planner as planner_spec

ARGUMENTS = {
    "planner": (DEFAULT_PLANNER, f"one of {', '.join(planners())}"),
    "frame_id": ("world", "the world frame of every input"),
    "metres_per_px": ("1.0", "metres of the robot's frame per game pixel"),
    "sensor_sigma_px": ("2.0", "the detections' noise per axis, px"),
    "target_radius_px": ("10.0", "the goal is reached within this, px"),
    "capture_radius_px": ("6.0", "a defender closer than this captures, px"),
    "seed": ("0", "seed of the model's and planner's draws"),
}
TOPICS = {
    "detections": "/attacker/detections",
    "odom": "/attacker/odom",
    "goal": "/attacker/goal",
    "cmd_vel": "/attacker/cmd_vel",
}
"""Launch arguments that remap a topic: argument -> the nodes' own name of it (the default)."""


def _nodes(context, *_args, **_kwargs):
    value = {name: LaunchConfiguration(name).perform(context) for name in (*ARGUMENTS, *TOPICS)}
    sensed = {
        "input": "detections",
        "frame_id": value["frame_id"],
        "metres_per_px": float(value["metres_per_px"]),
        "sensor_sigma_px": float(value["sensor_sigma_px"]),
        "target_radius_px": float(value["target_radius_px"]),
        "capture_radius_px": float(value["capture_radius_px"]),
        "seed": int(value["seed"]),
    }
    remaps = [(own, value[name]) for name, own in TOPICS.items() if value[name] != own]
    spec = planner_spec(value["planner"])
    nodes = []
    if spec.learns:
        model = {"model": spec.model, **sensed}
        nodes.append(Node(package="swarm_models", executable="model", parameters=[model], remappings=remaps))
    planner = {"planner": value["planner"], "cmd_vel": True, **sensed}
    nodes.append(Node(package="attacker_planner", executable="planner", parameters=[planner], remappings=remaps))
    return nodes


def generate_launch_description() -> LaunchDescription:
    declared = [DeclareLaunchArgument(name, default_value=d, description=text) for name, (d, text) in ARGUMENTS.items()]
    declared += [
        DeclareLaunchArgument(name, default_value=own, description=f"the robot's topic for {own}")
        for name, own in TOPICS.items()
    ]
    return LaunchDescription([*declared, OpaqueFunction(function=_nodes)])
