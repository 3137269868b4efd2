"""Message definitions: the ROS 2 Jazzy standard types from ``rosbags``, our ``swarm_msgs`` .msg files, and
the ``rcl_interfaces`` parameter services (``srv/``, which rosbags does not ship) as their ``_Request`` and
``_Response`` messages (``rcl_interfaces/srv/GetParameters_Request``, as rosidl names them).

Everything else (DDS types, MCAP schema text, type hashes, converters) is derived from the type store built
here, so that no message definition is ever written twice (ARCHITECTURE.md section 3).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

CUSTOM_PACKAGE = "swarm_msgs"
"""ROS interface package of the custom types: ``swarm_msgs/msg/WorldState`` and so on."""

MSG_DIR = Path(__file__).resolve().parent / "msg"
if not MSG_DIR.is_dir():  # source checkout: msg/ sits beside the Python package
    MSG_DIR = Path(__file__).resolve().parent.parent / "msg"
SRV_DIR = Path(__file__).resolve().parent / "srv"


def custom_type_names() -> list[str]:
    """Full names (``swarm_msgs/msg/Name``) of the custom types, one per ``.msg`` file."""
    return [f"{CUSTOM_PACKAGE}/msg/{path.stem}" for path in sorted(MSG_DIR.glob("*.msg"))]


def service_type_names() -> list[str]:
    """Full names (``rcl_interfaces/srv/Name``) of the services of ``srv/``, one per ``.srv`` file."""
    return [f"rcl_interfaces/srv/{path.stem}" for path in sorted(SRV_DIR.glob("*.srv"))]


def _service_types(name: str) -> dict:
    """The ``_Request`` and ``_Response`` messages of one ``.srv`` file, under rosidl's names."""
    package, _, base = name.split("/")
    request, response = (SRV_DIR / f"{base}.srv").read_text().split("\n---\n")
    types = {}
    for suffix, text in (("_Request", request), ("_Response", response)):
        # parsed as pkg/msg/ (where its field types live, as in rosidl), filed under pkg/srv/
        parsed = get_types_from_msg(text, f"{package}/msg/{base}{suffix}")
        types.update({f"{name}{suffix}": fields for fields in parsed.values()})
    return types


@cache
def typestore() -> Typestore:
    """The ROS 2 Jazzy type store with every custom ``.msg`` file and every ``.srv`` file registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name in custom_type_names():
        text = (MSG_DIR / f"{name.rsplit('/', 1)[1]}.msg").read_text()
        types.update(get_types_from_msg(text, name))
    for name in service_type_names():
        types.update(_service_types(name))
    store.register(types)
    return store


def normalize_type_name(name: str) -> str:
    """Accept ``pkg/msg/Name`` or ``pkg/Name`` and return ``pkg/msg/Name``; raise KeyError if unknown."""
    parts = name.split("/")
    full = f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name
    if full not in typestore().fielddefs:
        raise KeyError(f"unknown message type {name!r}")
    return full


def schema_text(name: str) -> str:
    """The ``ros2msg`` schema text of a type with its dependencies, as ROS 2 writes it into MCAP files."""
    text, _md5 = typestore().generate_msgdef(normalize_type_name(name), ros_version=2)
    return text


def type_hash(name: str) -> str:
    """The REP 2011 type hash (``RIHS01_<64 hex digits>``) that ROS 2 Jazzy computes for a type."""
    return typestore().hash_rihs01(normalize_type_name(name))


def dds_type_name(name: str) -> str:
    """The DDS type name of a ROS type: ``pkg/msg/Name`` becomes ``pkg::msg::dds_::Name_``."""
    pkg, kind, base = normalize_type_name(name).split("/")
    return f"{pkg}::{kind}::dds_::{base}_"
