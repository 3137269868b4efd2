"""The parameter services every rclcpp and rclpy node offers, so that ``ros2 param list/get/describe/dump/set``
work on our nodes: ``~/list_parameters``, ``~/get_parameters``, ``~/get_parameter_types``,
``~/describe_parameters``, ``~/set_parameters`` and ``~/set_parameters_atomically`` (``rcl_interfaces/srv``),
and ``/parameter_events`` (``rcl_interfaces/msg/ParameterEvent``: the declared parameters when the services
start, then every change).

Only the parameters a node lets change while it runs (:meth:`Node.allow_live_change`) can be set; every other
one is described as ``read_only`` and a request to set it fails with a reason, as does a value of the wrong
type or out of range (the same checks as on the command line). A malformed request is dropped and counted.
"""

from __future__ import annotations

import math
from typing import Any

from swarm_msgs_py.runtime.arguments import UsageError
from swarm_msgs_py.runtime.parameters import ParameterSpec
from swarm_msgs_py.runtime.qos import QoSProfile
from swarm_msgs_py.runtime.types import message_type

PARAMETER_EVENTS = "/parameter_events"
QOS_PARAMETER_EVENTS = QoSProfile(depth=1000)
"""rmw_qos_profile_parameter_events: reliable, keep-last 1000, volatile."""
SEPARATOR = "."
INT64 = (-(2**63), 2**63 - 1)

_Type = message_type("rcl_interfaces/msg/ParameterType")
_Value = message_type("rcl_interfaces/msg/ParameterValue")
_Parameter = message_type("rcl_interfaces/msg/Parameter")
_Descriptor = message_type("rcl_interfaces/msg/ParameterDescriptor")
_FloatRange = message_type("rcl_interfaces/msg/FloatingPointRange")
_IntRange = message_type("rcl_interfaces/msg/IntegerRange")
_Result = message_type("rcl_interfaces/msg/SetParametersResult")
_ListResult = message_type("rcl_interfaces/msg/ListParametersResult")
_Event = message_type("rcl_interfaces/msg/ParameterEvent")

_SCALARS = (
    (bool, _Type.PARAMETER_BOOL, "bool_value"),
    (int, _Type.PARAMETER_INTEGER, "integer_value"),
    (float, _Type.PARAMETER_DOUBLE, "double_value"),
    (str, _Type.PARAMETER_STRING, "string_value"),
)
_ARRAYS = (
    (bool, _Type.PARAMETER_BOOL_ARRAY, "bool_array_value"),
    (int, _Type.PARAMETER_INTEGER_ARRAY, "integer_array_value"),
    (float, _Type.PARAMETER_DOUBLE_ARRAY, "double_array_value"),
    (str, _Type.PARAMETER_STRING_ARRAY, "string_array_value"),
)
_FIELD_OF = {kind: name for _, kind, name in (*_SCALARS, *_ARRAYS)}
_FIELD_OF[_Type.PARAMETER_BYTE_ARRAY] = "byte_array_value"


def _is(value: Any, kind: type) -> bool:
    if kind is bool:
        return isinstance(value, bool)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, kind)


def parameter_value(value: Any) -> Any:
    """A Python value as ``rcl_interfaces/msg/ParameterValue`` (None: not set; a list: the first array type
    that all its items fit, bool before integer before double before string, as rclpy picks it)."""
    if value is None:
        return _Value(type=_Type.PARAMETER_NOT_SET)
    if isinstance(value, list):
        for kind, code, name in _ARRAYS:
            if all(_is(v, kind) or (kind is float and _is(v, int)) for v in value):
                return _Value(type=code, **{name: [kind(v) for v in value]})
    for kind, code, name in _SCALARS:
        if _is(value, kind):
            return _Value(type=code, **{name: value})
    raise TypeError(f"parameter value {value!r} has no ROS parameter type")


def python_value(msg: Any) -> Any:
    """The Python value of a ``ParameterValue`` (None when not set); ValueError for an unknown type."""
    if msg.type == _Type.PARAMETER_NOT_SET:
        return None
    if msg.type not in _FIELD_OF:
        raise ValueError(f"parameter type {msg.type} is not one of rcl_interfaces/msg/ParameterType")
    value = getattr(msg, _FIELD_OF[msg.type])
    return list(value) if isinstance(value, (list, tuple, bytes)) else value


def _type_code(spec: ParameterSpec, value: Any) -> int:
    if value is not None:
        return parameter_value(value).type
    return next((code for kind, code, _ in _SCALARS if spec.value_type is kind), _Type.PARAMETER_NOT_SET)


def descriptor(spec: ParameterSpec, value: Any, read_only: bool) -> Any:
    """``rcl_interfaces/msg/ParameterDescriptor`` of a declared parameter: its type, description, what it
    accepts (``additional_constraints``), whether it can change now, and its range."""
    desc = spec.descriptor
    kind = spec.value_type
    out = _Descriptor(
        name=spec.name,
        type=_type_code(spec, value),
        description=desc.description,
        additional_constraints=f"accepts {desc.accepted(kind)}",
        read_only=read_only,
    )
    bounded = desc.from_value is not None or desc.to_value is not None
    if bounded and kind is float:
        low = -math.inf if desc.from_value is None else float(desc.from_value)
        high = math.inf if desc.to_value is None else float(desc.to_value)
        out.floating_point_range = [_FloatRange(from_value=low, to_value=high, step=0.0)]
    elif bounded and kind is int:
        low = INT64[0] if desc.from_value is None else math.ceil(desc.from_value)
        high = INT64[1] if desc.to_value is None else math.floor(desc.to_value)
        out.integer_range = [_IntRange(from_value=low, to_value=high, step=0)]
    return out


class ParameterServices:
    """The six parameter services of ``node`` and its ``/parameter_events`` publisher (module docstring)."""

    def __init__(self, node: Any) -> None:
        self.node = node
        handlers = {
            "list_parameters": ("ListParameters", self.list_parameters),
            "get_parameters": ("GetParameters", self.get_parameters),
            "get_parameter_types": ("GetParameterTypes", self.get_parameter_types),
            "describe_parameters": ("DescribeParameters", self.describe_parameters),
            "set_parameters": ("SetParameters", self.set_parameters),
            "set_parameters_atomically": ("SetParametersAtomically", self.set_parameters_atomically),
        }
        self.services = [
            node.create_service(f"rcl_interfaces/srv/{srv}", name, handler) for name, (srv, handler) in handlers.items()
        ]
        self.events = node.create_publisher(_Event, PARAMETER_EVENTS, QOS_PARAMETER_EVENTS)
        self._publish_event(new=[self._parameter(name) for name in node.parameter_specs()])

    def _parameter(self, name: str) -> Any:
        return _Parameter(name=name, value=parameter_value(self.node.get_parameter(name)))

    def _publish_event(self, new: list[Any] = (), changed: list[Any] = ()) -> None:
        self.events.publish(
            _Event(
                stamp=self.node.get_clock().now().to_msg(),
                node=self.node.get_fully_qualified_name(),
                new_parameters=list(new),
                changed_parameters=list(changed),
            )
        )

    def list_parameters(self, request: Any) -> dict[str, Any]:
        """Names under the requested prefixes (all without one), at most ``depth`` levels of ``.`` below."""
        names, prefixes = [], set()
        for name in self.node.parameter_specs():
            under = not request.prefixes or any(name == p or name.startswith(p + SEPARATOR) for p in request.prefixes)
            if under and (request.depth == 0 or name.count(SEPARATOR) < request.depth):
                names.append(name)
                if SEPARATOR in name:
                    prefixes.add(name.rsplit(SEPARATOR, 1)[0])
        return {"result": _ListResult(names=names, prefixes=sorted(prefixes))}

    def get_parameters(self, request: Any) -> dict[str, Any]:
        specs = self.node.parameter_specs()
        return {"values": [parameter_value(self.node.get_parameter(n) if n in specs else None) for n in request.names]}

    def get_parameter_types(self, request: Any) -> dict[str, Any]:
        specs = self.node.parameter_specs()
        return {
            "types": [
                _type_code(specs[n], self.node.get_parameter(n)) if n in specs else _Type.PARAMETER_NOT_SET
                for n in request.names
            ]
        }

    def describe_parameters(self, request: Any) -> dict[str, Any]:
        specs = self.node.parameter_specs()
        return {
            "descriptors": [
                descriptor(specs[n], self.node.get_parameter(n), not self.node.is_live(n))
                if n in specs
                else _Descriptor(name=n, type=_Type.PARAMETER_NOT_SET)
                for n in request.names
            ]
        }

    def _checked(self, parameter: Any) -> Any:
        try:
            value = python_value(parameter.value)
        except ValueError as exc:
            raise UsageError(f"parameter '{parameter.name}': {exc}") from None
        return self.node.check_parameter(parameter.name, value)

    def _apply(self, items: list[tuple[str, Any]]) -> None:
        for name, value in items:
            self.node.set_parameter(name, value)
        self._publish_event(changed=[self._parameter(name) for name, _ in items])

    def set_parameters(self, request: Any) -> dict[str, Any]:
        """Each parameter on its own: set if it may change now and the value is valid, else the reason."""
        results = []
        for parameter in request.parameters:
            try:
                self._apply([(parameter.name, self._checked(parameter))])
                results.append(_Result(successful=True))
            except UsageError as exc:
                results.append(_Result(successful=False, reason=str(exc)))
        return {"results": results}

    def set_parameters_atomically(self, request: Any) -> dict[str, Any]:
        """All of them or none: the first refusal is the reason."""
        try:
            items = [(p.name, self._checked(p)) for p in request.parameters]
            self._apply(items)
        except UsageError as exc:
            return {"result": _Result(successful=False, reason=str(exc))}
        return {"result": _Result(successful=True)}
