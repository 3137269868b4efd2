"""Where a participant discovers peers: ROS 2's ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE semantics.

``LOCALHOST`` (our default, as ARCHITECTURE.md section 3 asks) keeps all traffic on the loopback interface:
no multicast, unicast discovery of the participants on this host only. ``SUBNET`` is the opt-in for real
networks (Cyclone DDS's own defaults: the first usable interface, multicast discovery). ``OFF`` allows
no peers beside the participants of this process. ``SYSTEM_DEFAULT`` leaves everything to Cyclone DDS
(``CYCLONEDDS_URI``). ``ROS_STATIC_PEERS`` (semicolon-separated addresses) adds unicast peers.
"""

from __future__ import annotations

import ipaddress
import os
from collections.abc import Mapping
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

from swarm_msgs_py.runtime.arguments import UsageError

DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "OFF", "SYSTEM_DEFAULT")
MAX_DOMAIN_ID = 232
MAX_AUTO_PARTICIPANT_INDEX = 32
"""Participants per domain on one host under LOCALHOST discovery (rmw_cyclonedds uses the same bound)."""


@dataclass(frozen=True)
class DiscoveryConfig:
    domain_id: int
    discovery_range: str
    static_peers: tuple[str, ...]

    def cyclonedds_xml(self) -> str | None:
        """The Cyclone DDS configuration for this range, or None to keep Cyclone's own configuration."""
        if self.discovery_range == "SYSTEM_DEFAULT":
            return None
        peers = list(self.static_peers)
        general = ""
        if self.discovery_range in ("LOCALHOST", "OFF"):
            general = (
                '<Interfaces><NetworkInterface address="127.0.0.1" multicast="false"/></Interfaces>'
                "<AllowMulticast>false</AllowMulticast>"
            )
            if self.discovery_range == "LOCALHOST":
                peers.insert(0, "127.0.0.1")
        peer_xml = "".join(f"<Peer address={quoteattr(peer)}/>" for peer in peers)
        return (
            '<CycloneDDS xmlns="https://cdds.io/config"><Domain Id="any">'
            f"<General>{general}</General>"
            "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
            f"<MaxAutoParticipantIndex>{MAX_AUTO_PARTICIPANT_INDEX}</MaxAutoParticipantIndex>"
            f"<Peers>{peer_xml}</Peers></Discovery>"
            "</Domain></CycloneDDS>"
        )


def discovery_from_env(env: Mapping[str, str] | None = None) -> DiscoveryConfig:
    """Read ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_STATIC_PEERS; bad values are usage errors."""
    env = os.environ if env is None else env
    raw_domain = env.get("ROS_DOMAIN_ID", "").strip() or "0"
    try:
        domain_id = int(raw_domain)
    except ValueError:
        domain_id = -1
    if not 0 <= domain_id <= MAX_DOMAIN_ID:
        raise UsageError(f"ROS_DOMAIN_ID={raw_domain!r} is invalid: expected an integer in [0, {MAX_DOMAIN_ID}]")
    discovery_range = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip().upper() or "LOCALHOST"
    if discovery_range not in DISCOVERY_RANGES:
        raise UsageError(
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={discovery_range!r} is invalid: expected one of "
            + ", ".join(DISCOVERY_RANGES)
        )
    peers = tuple(p.strip() for p in env.get("ROS_STATIC_PEERS", "").split(";") if p.strip())
    return DiscoveryConfig(domain_id, discovery_range, peers)


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or ``localhost``) is on the loopback interface."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
