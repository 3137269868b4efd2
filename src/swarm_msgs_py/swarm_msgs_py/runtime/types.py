"""DDS types derived from the ROS message definitions of :mod:`swarm_msgs_py.definitions`.

Each ROS type ``pkg/msg/Name`` becomes a Cyclone DDS ``IdlStruct`` named ``pkg::msg::dds_::Name_``, marked
``@final`` and serialized as XCDR1, which is what rmw_cyclonedds_cpp accepts (ARCHITECTURE.md section 3).
The mapping of field types follows the ROS 2 IDL mapping: ``byte`` is an octet, ``char`` a uint8.
Message classes are dataclasses with ROS defaults (zeros, empty strings and sequences), and constants of the
definition become class attributes, as in rclpy.
"""

from __future__ import annotations

import dataclasses
from functools import cache
from typing import Any

from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t
from cyclonedds.idl._main import IdlMeta
from rosbags.interfaces import Nodetype

from swarm_msgs_py.definitions import dds_type_name, normalize_type_name, typestore
from swarm_msgs_py.runtime.binding import OCTET

_BASE_TYPES: dict[str, Any] = {
    "bool": bool,
    "byte": OCTET,
    "char": t.uint8,
    "int8": t.int8,
    "uint8": t.uint8,
    "int16": t.int16,
    "uint16": t.uint16,
    "int32": t.int32,
    "uint32": t.uint32,
    "int64": t.int64,
    "uint64": t.uint64,
    "float32": t.float32,
    "float64": t.float64,
}

_BASE_DEFAULTS: dict[str, Any] = {"bool": False, "float32": 0.0, "float64": 0.0, "string": ""}


def _base(name: str, bound: int) -> tuple[Any, Any]:
    """IDL type and default of a ROS base type (``string`` with an optional bound)."""
    if name == "string":
        return (t.bounded_str[bound] if bound else str), ""
    if name not in _BASE_TYPES:
        raise TypeError(f"ROS base type {name!r} has no DDS mapping")
    return _BASE_TYPES[name], _BASE_DEFAULTS.get(name, 0)


def _field(desc: tuple[Nodetype, Any]) -> tuple[Any, dataclasses.Field]:
    """IDL annotation and dataclass field (with its ROS default) of one rosbags field description."""
    kind, detail = desc
    if kind == Nodetype.BASE:
        idl, default = _base(*detail)
        return idl, dataclasses.field(default=default)
    if kind == Nodetype.NAME:
        cls = message_type(detail)
        return cls, dataclasses.field(default_factory=cls)
    (subkind, subdetail), size = detail
    sub, sub_default = _field((subkind, subdetail))
    if kind == Nodetype.ARRAY:
        if sub in (t.uint8, OCTET):
            return t.array[sub, size], dataclasses.field(default_factory=lambda: bytes(size))
        default = sub_default.default if sub_default.default is not dataclasses.MISSING else None
        factory = sub_default.default_factory
        return t.array[sub, size], dataclasses.field(
            default_factory=lambda: [factory() if default is None else default for _ in range(size)]
        )
    return (t.sequence[sub, size] if size else t.sequence[sub]), dataclasses.field(default_factory=list)


def _struct(full: str, leading: tuple[tuple[str, Any], ...] = ()) -> type[IdlStruct]:
    """The ``@final`` IdlStruct of a ROS type under its DDS name, with ``leading`` (name, IDL type) fields first."""
    consts, fields = typestore().fielddefs[full]
    class_name = full.rsplit("/", 1)[1]
    namespace = IdlMeta.__prepare__(class_name, (IdlStruct,), typename=dds_type_name(full))
    for field_name, idl in leading:
        namespace["__annotations__"][field_name] = idl
        namespace[field_name] = dataclasses.field(default=0)
    for field_name, desc in fields:
        idl, field = _field(desc)
        namespace["__annotations__"][field_name] = idl
        namespace[field_name] = field
    namespace["__idl_annotations__"]["extensibility"] = "final"
    cls = dataclasses.dataclass(IdlMeta(class_name, (IdlStruct,), namespace))
    for const_name, _ctype, value in consts:
        setattr(cls, const_name, value)
    cls.__ros_type__ = full
    return cls


@cache
def message_type(name: str) -> type[IdlStruct]:
    """The DDS message class of a ROS type, built once from its definition.

    Parameters
    ----------
    name : str
        ``pkg/msg/Name`` (or ``pkg/Name``), a custom swarm_msgs type or a ROS 2 Jazzy standard type.
    """
    return _struct(normalize_type_name(name))


REQUEST_HEADER = (("client_id", t.uint64), ("sequence_number", t.int64))
"""What rmw_cyclonedds_cpp puts before a service request or reply (``cdds_request_header_t``): the client's
request writer id and the request's sequence number, which the reply repeats so that the client can match it."""


@cache
def service_wire_type(name: str) -> type[IdlStruct]:
    """The DDS class of a service's ``_Request`` or ``_Response`` message as it travels on its ``rq/``/``rr/``
    topic: :data:`REQUEST_HEADER`, then the message's fields, under the message's DDS type name."""
    return _struct(normalize_type_name(name), REQUEST_HEADER)


def ros_type_name(cls: type[IdlStruct]) -> str:
    """``pkg/msg/Name`` of a message class made by :func:`message_type`."""
    return cls.__ros_type__


def serialize(msg: IdlStruct) -> bytes:
    """XCDR1 bytes of a message with the 4-byte encapsulation header, exactly as a DDS writer sends them."""
    return msg.serialize(use_version_2=False)


def deserialize(cls: type[IdlStruct], data: bytes) -> IdlStruct:
    """Decode XCDR1 bytes (with encapsulation header) into a message of class ``cls``."""
    return cls.deserialize(data, has_header=True)
