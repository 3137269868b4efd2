"""The ROS node graph as ``ros_discovery_info`` announces it (rmw_dds_common/ParticipantEntitiesInfo, which every
ROS 2 participant and ours publish): each participant's nodes and the gids of their readers, so that a node can
tell which of the readers matched with its writers belong to a node it knows by name."""

from __future__ import annotations

from typing import Any


def full_name(name: str) -> str:
    """A node name as ``/namespace/name`` (a bare name is in the root namespace)."""
    return name if name.startswith("/") else f"/{name}"


class NodeGraph:
    """The newest announcement of every participant on the domain (it replaces that participant's last)."""

    def __init__(self, node: Any) -> None:
        self._nodes: dict[bytes, dict[str, set[bytes]]] = {}
        node.create_graph_subscription(self.on_info)

    def on_info(self, msg: Any) -> None:
        self._nodes[bytes(msg.gid.data)] = {
            f"{n.node_namespace.rstrip('/')}/{n.node_name}": {bytes(g.data) for g in n.reader_gid_seq}
            for n in msg.node_entities_info_seq
        }

    def readers(self, name: str) -> set[bytes]:
        """The reader gids of every node called ``name`` (``/ns/name``, or a bare name in ``/``)."""
        wanted = full_name(name)
        return {gid for nodes in self._nodes.values() for node, gids in nodes.items() if node == wanted for gid in gids}
