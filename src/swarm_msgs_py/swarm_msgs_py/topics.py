"""The topics of the graph (ARCHITECTURE.md section 4): name, type and the QoS their publishers offer.

The recorder subscribes to all of them, the replay republishes them with these QoS, and the report reads
them back from a recording.
"""

from __future__ import annotations

from typing import NamedTuple

from swarm_msgs_py.runtime import QOS_BEST_EFFORT_LATEST, QOS_DEFAULT, QOS_LATCHED, QOS_RELIABLE_LATEST, QoSProfile


class TopicInfo(NamedTuple):
    name: str
    type: str
    qos: QoSProfile


TOPICS = (
    TopicInfo("/clock", "rosgraph_msgs/msg/Clock", QOS_BEST_EFFORT_LATEST),
    TopicInfo("/swarm/state", "swarm_msgs/msg/WorldState", QOS_RELIABLE_LATEST),
    TopicInfo("/swarm/defender_poses", "geometry_msgs/msg/PoseArray", QOS_DEFAULT),
    TopicInfo("/attacker/pose", "geometry_msgs/msg/PoseStamped", QOS_DEFAULT),
    TopicInfo("/episode/status", "swarm_msgs/msg/EpisodeStatus", QOS_LATCHED),
    TopicInfo("/attacker/cmd_accel", "geometry_msgs/msg/AccelStamped", QOS_RELIABLE_LATEST),
    TopicInfo("/attacker/plan", "nav_msgs/msg/Path", QOS_DEFAULT),
    TopicInfo("/attacker/cmd_vel", "geometry_msgs/msg/Twist", QOS_RELIABLE_LATEST),
    TopicInfo("/attacker/detections", "geometry_msgs/msg/PoseArray", QOS_RELIABLE_LATEST),
    TopicInfo("/attacker/tracked_defenders", "swarm_msgs/msg/TrackedDefenders", QOS_RELIABLE_LATEST),
    TopicInfo("/attacker/odom", "nav_msgs/msg/Odometry", QOS_RELIABLE_LATEST),
    TopicInfo("/attacker/goal", "geometry_msgs/msg/PoseStamped", QOS_LATCHED),
    TopicInfo("/swarm_model/ellipses", "swarm_msgs/msg/EllipseForecast", QOS_RELIABLE_LATEST),
    TopicInfo("/swarm_model/estimate", "swarm_msgs/msg/SwarmEstimate", QOS_RELIABLE_LATEST),
    TopicInfo("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", QOS_DEFAULT),
    TopicInfo("/visualization/markers", "visualization_msgs/msg/MarkerArray", QOS_DEFAULT),
)
BY_NAME = {t.name: t for t in TOPICS}
