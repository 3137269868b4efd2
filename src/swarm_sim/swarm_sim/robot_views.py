"""What the attacker senses, as a robot would publish it (ARCHITECTURE.md section 11): the simulator's sensing
mode in metres (the game's pixels times ``metres_per_px``) and seconds, in the world frame.

- /attacker/detections: ``geometry_msgs/PoseArray`` of one :class:`swarm_sim.sensing.Detections` frame, stamped
  with the time of the measurement (orientation unknown: identity);
- /attacker/tracked_defenders: the same frame as ``swarm_msgs/TrackedDefenders`` when identities are kept;
- /attacker/odom: ``nav_msgs/Odometry`` of the attacker, pose in the world frame (orientation = heading), twist in
  its body frame ``attacker`` (REP 105);
- /attacker/goal: ``geometry_msgs/PoseStamped`` of the target (the nav2 convention).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm_msgs_py.convert import header
from swarm_msgs_py.robot import Odometry, PoseStamped, TrackedDefenders
from swarm_sim.scenario import PX_S_PER_VELOCITY, Scenario
from swarm_sim.sensing import Detections
from swarm_sim.views import Point, Pose, Quaternion, poses_cdr
from swarm_sim.world import World

BODY_FRAME = "attacker"


def detections_cdr(frame: Detections, metres_per_px: float) -> bytes:
    """The frame's PoseArray, as CDR bytes."""
    return poses_cdr(frame.positions * metres_per_px, np.zeros_like(frame.positions), frame.stamp_ns)


def tracked_defenders(frame: Detections, metres_per_px: float) -> Any:
    """The frame as TrackedDefenders (ids kept; its velocities when it has them; variances left empty)."""
    pos = frame.positions * metres_per_px
    vel = np.zeros((0, 2)) if frame.velocities is None else frame.velocities * metres_per_px
    return TrackedDefenders(
        header=header(frame.stamp_ns),
        ids=[int(i) for i in frame.ids],
        x=pos[:, 0].tolist(),
        y=pos[:, 1].tolist(),
        vx=vel[:, 0].tolist(),
        vy=vel[:, 1].tolist(),
        position_variance=[],
    )


def odometry(world: World, stamp_ns: int, metres_per_px: float) -> Any:
    """The attacker's Odometry at ``stamp_ns``."""
    msg = Odometry(header=header(stamp_ns), child_frame_id=BODY_FRAME)
    x, y = (world.attacker_pos * metres_per_px).tolist()
    velocity = world.attacker_vel * PX_S_PER_VELOCITY * metres_per_px
    heading = float(np.arctan2(velocity[1], velocity[0]))
    msg.pose.pose = Pose(
        position=Point(x=x, y=y, z=0.0), orientation=Quaternion(z=np.sin(heading / 2), w=np.cos(heading / 2))
    )
    msg.twist.twist.linear.x = float(np.hypot(*velocity))
    return msg


def goal(scenario: Scenario, stamp_ns: int, metres_per_px: float) -> Any:
    """The target as a PoseStamped goal."""
    x, y = (np.asarray(scenario.target, dtype=np.float64) * metres_per_px).tolist()
    return PoseStamped(header=header(stamp_ns), pose=Pose(position=Point(x=x, y=y), orientation=Quaternion(w=1.0)))
