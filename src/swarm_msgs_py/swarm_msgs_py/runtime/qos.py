"""QoS profiles with rclpy's semantics, and their translation to Cyclone DDS policies.

``QOS_DEFAULT`` is rclpy's default profile (reliable, volatile, keep-last 10), ``QOS_SENSOR_DATA`` is
rclpy's sensor-data profile (best effort, volatile, keep-last 5) and ``QOS_LATCHED`` is the transient-local,
keep-last 1 profile that ROS users call latched (ARCHITECTURE.md sections 3-4).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import Enum

from cyclonedds.qos import Policy, Qos
from cyclonedds.util import duration


class Reliability(Enum):
    RELIABLE = "reliable"
    BEST_EFFORT = "best_effort"


class Durability(Enum):
    VOLATILE = "volatile"
    TRANSIENT_LOCAL = "transient_local"


@dataclass(frozen=True)
class QoSProfile:
    """A ROS 2 QoS profile (keep-last history only, which is all this graph uses)."""

    depth: int = 10
    reliability: Reliability = Reliability.RELIABLE
    durability: Durability = Durability.VOLATILE

    def with_depth(self, depth: int) -> QoSProfile:
        return replace(self, depth=depth)

    def as_dict(self) -> dict[str, object]:
        """The profile in the terms of rosbag2's ``offered_qos_profiles`` metadata."""
        return {
            "history": "keep_last",
            "depth": self.depth,
            "reliability": self.reliability.value,
            "durability": self.durability.value,
        }


QOS_DEFAULT = QoSProfile()
QOS_SENSOR_DATA = QoSProfile(depth=5, reliability=Reliability.BEST_EFFORT)
QOS_LATCHED = QoSProfile(depth=1, durability=Durability.TRANSIENT_LOCAL)
QOS_RELIABLE_LATEST = QoSProfile(depth=1)
QOS_BEST_EFFORT_LATEST = QoSProfile(depth=1, reliability=Reliability.BEST_EFFORT)


def as_profile(qos: QoSProfile | int) -> QoSProfile:
    """rclpy accepts a bare history depth for the default profile; so do we."""
    if isinstance(qos, QoSProfile):
        return qos
    if isinstance(qos, int) and not isinstance(qos, bool) and qos > 0:
        return QOS_DEFAULT.with_depth(qos)
    raise ValueError(f"QoS {qos!r} is invalid: expected a QoSProfile or a positive history depth")


def to_dds_qos(profile: QoSProfile, user_data: bytes | None = None) -> Qos:
    """Cyclone DDS policies of a profile, XCDR1 data representation, and optional endpoint USER_DATA."""
    policies = [
        Policy.History.KeepLast(profile.depth),
        Policy.DataRepresentation(use_cdrv0_representation=True),
        Policy.Reliability.Reliable(duration(seconds=1))
        if profile.reliability is Reliability.RELIABLE
        else Policy.Reliability.BestEffort,
        Policy.Durability.TransientLocal
        if profile.durability is Durability.TRANSIENT_LOCAL
        else Policy.Durability.Volatile,
    ]
    if user_data is not None:
        policies.append(Policy.Userdata(data=user_data))
    return Qos(*policies)
