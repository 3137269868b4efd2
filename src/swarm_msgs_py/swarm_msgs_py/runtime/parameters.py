"""Node parameters as rclpy declares them: a name, a default whose type is the parameter's type, a descriptor.

Values are checked when they are set: the type (an integer is accepted for a float parameter, as YAML
writes ``60`` for ``60.0``), the descriptor's range and its choices. Every failure is a
:class:`~swarm_msgs_py.runtime.arguments.UsageError` naming the parameter, the value and what is accepted.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from swarm_msgs_py.runtime.arguments import UsageError
from swarm_msgs_py.settings import kind_of

_TYPE_NAMES = {bool: "a boolean", int: "an integer", float: "a float", str: "a string", list: "a list"}


@dataclass(frozen=True)
class ParameterDescriptor:
    """What a parameter means and accepts (rcl_interfaces/ParameterDescriptor, plus ``choices``)."""

    description: str = ""
    from_value: float | None = None
    to_value: float | None = None
    choices: tuple[Any, ...] = ()
    read_only: bool = False

    def accepted(self, kind: type) -> str:
        text = _TYPE_NAMES[kind]
        if self.choices:
            return f"one of {', '.join(map(str, self.choices))}"
        if self.from_value is not None and self.to_value is not None:
            return f"{text} in [{self.from_value:g}, {self.to_value:g}]"
        if self.from_value is not None:
            return f"{text} >= {self.from_value:g}"
        if self.to_value is not None:
            return f"{text} <= {self.to_value:g}"
        return text


@dataclass(frozen=True)
class ParameterSpec:
    """A parameter a node declares; ``kind`` is needed only when the default is None (an unset value)."""

    name: str
    default: Any
    descriptor: ParameterDescriptor = field(default_factory=ParameterDescriptor)
    kind: type | None = None

    @property
    def value_type(self) -> type:
        if self.kind is not None:
            return self.kind
        if self.default is None:
            raise TypeError(f"parameter {self.name!r}: a None default needs an explicit kind")
        return type(self.default)

    def help_line(self) -> str:
        shown = "unset" if self.default is None else repr(self.default)
        return f"{self.name} (default {shown}; {self.descriptor.accepted(self.value_type)}): " + (
            self.descriptor.description
        )


def coerce(spec: ParameterSpec, value: Any, node_name: str, source: str = "") -> Any:
    """Check ``value`` against ``spec`` and return it in the parameter's type; raise UsageError if invalid."""
    kind = spec.value_type
    where = f" (from {source})" if source else ""

    def fail() -> UsageError:
        return UsageError(
            f"parameter '{spec.name}' of node '{node_name}' = {value!r}{where} is invalid: "
            f"expected {spec.descriptor.accepted(kind)}"
        )

    if value is None and spec.default is None:
        return None
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if kind is list:
        if not isinstance(value, list):
            raise fail()
    elif type(value) is not kind:
        raise fail()
    if kind is float and not math.isfinite(value):
        raise fail()
    desc = spec.descriptor
    if desc.choices and value not in desc.choices:
        raise fail()
    if kind in (int, float):
        if desc.from_value is not None and value < desc.from_value:
            raise fail()
        if desc.to_value is not None and value > desc.to_value:
            raise fail()
    return value


def specs_of(cls: type) -> tuple[ParameterSpec, ...]:
    """The node parameters of a parameters dataclass (:mod:`swarm_msgs_py.settings`): one per field, with its
    default, type, meaning, range and choices."""
    out = []
    for f in dataclasses.fields(cls):
        meta = f.metadata
        descriptor = ParameterDescriptor(
            meta.get("description", ""), meta.get("low"), meta.get("high"), tuple(meta.get("choices", ()))
        )
        out.append(ParameterSpec(f.name, f.default, descriptor, kind_of(cls, f.name)))
    return tuple(out)


def union_of(common: tuple[ParameterSpec, ...], entries: Any, what: str) -> tuple[ParameterSpec, ...]:
    """A node's parameters: ``common``, then the settings of every registered entry (a spec with
    ``name`` and ``params_class``), one spec per name; two entries may share a name only with one spec."""
    specs = {spec.name: spec for spec in common}
    for entry in entries:
        for spec in specs_of(entry.params_class):
            if specs.setdefault(spec.name, spec) != spec:
                raise ValueError(f"{what} {entry.name!r} declares parameter {spec.name!r} unlike another {what}")
    return tuple(specs.values())
