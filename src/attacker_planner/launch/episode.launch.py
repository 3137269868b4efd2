"""One episode from a colcon workspace: ``ros2 launch attacker_planner episode.launch.py [scenario:=hard]
[defenders:=120] [planner:=dss1_cem] [seed:=0] [record:=run.mcap] [time_limit_s:=300.0] [rate_hz:=60.0]``.

The simulator, the model (for a model-based planner) and the planner start with the parameters that
``swarm-infiltration run`` gives them (:func:`attacker_planner.episode_graph.node_parameters`); with
``record`` set, ``ros2 bag record -s mcap -a`` records every topic of the domain to that output (a folder,
as rosbag2 writes it; ``swarm-infiltration report`` reads the ``.mcap`` file in it). The launch ends when
the simulator does, after the episode's outcome.
"""

from __future__ import annotations

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, ExecuteProcess, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from attacker_planner.episode_graph import node_parameters
from attacker_planner.registry import DEFAULT_PLANNER, planners

ARGUMENTS = {
    "scenario": ("medium", "easy, medium, hard or a YAML scenario file"),
    "defenders": ("60", "number of defenders"),
    "planner": (DEFAULT_PLANNER, f"one of {', '.join(planners())}"),
    "seed": ("0", "episode seed"),
    "record": ("", "record the episode to this rosbag2 (MCAP) output; empty: no recording"),
    "time_limit_s": ("300.0", "sim-time limit"),
    "rate_hz": ("60.0", "simulator ticks per second"),
}
EXECUTABLES = {"simulator": "swarm_sim", "model": "swarm_models", "planner": "attacker_planner"}


def _episode(context, *_args, **_kwargs):
    value = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    record = value["record"]
    params = node_parameters(
        value["planner"],
        value["scenario"],
        int(value["defenders"]),
        int(value["seed"]),
        float(value["rate_hz"]),
        float(value["time_limit_s"]),
        recorders=bool(record),
    )
    nodes = {
        name: Node(package=EXECUTABLES[name], executable=name, parameters=[p], output="screen")
        for name, p in params.items()
    }
    actions = list(nodes.values())
    if record:
        actions.append(ExecuteProcess(cmd=["ros2", "bag", "record", "-s", "mcap", "-o", record, "-a"]))
    actions.append(
        RegisterEventHandler(
            OnProcessExit(target_action=nodes["simulator"], on_exit=[EmitEvent(event=Shutdown(reason="episode over"))])
        )
    )
    return actions


def generate_launch_description() -> LaunchDescription:
    declared = [DeclareLaunchArgument(name, default_value=d, description=text) for name, (d, text) in ARGUMENTS.items()]
    return LaunchDescription([*declared, OpaqueFunction(function=_episode)])
