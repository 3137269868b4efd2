"""Parameters dataclasses: a model's or planner's settings as one frozen dataclass whose fields say what they
mean and accept, so that node parameters (:func:`swarm_msgs_py.runtime.parameters.specs_of`), sweeps and the
offline loop all derive from one definition (ARCHITECTURE.md section 10). Pure: no DDS, no numpy."""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any

_KINDS = (bool, int, float, str)


def setting(
    default: Any,
    description: str,
    *,
    low: float | None = None,
    high: float | None = None,
    choices: tuple[Any, ...] = (),
    live: bool = False,
) -> Any:
    """A dataclass field with what a node parameter needs: its meaning, its range or choices, and whether it
    may change while the node runs (``ros2 param set``)."""
    meta = {"description": description, "low": low, "high": high, "choices": choices, "live": live}
    return dataclasses.field(default=default, metadata=meta)


def kind_of(cls: type, name: str) -> type:
    """The scalar type of field ``name`` (``float | None`` is float)."""
    hint = typing.get_type_hints(cls)[name]
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        hint = next(arg for arg in typing.get_args(hint) if arg is not type(None))
    if hint not in _KINDS:
        raise TypeError(f"{cls.__name__}.{name}: a setting is one of bool, int, float, str (not {hint!r})")
    return hint


def live_settings(cls: type) -> tuple[str, ...]:
    """The names of the fields of ``cls`` that may change while a node runs."""
    return tuple(f.name for f in dataclasses.fields(cls) if f.metadata.get("live"))


def with_values(cls: type, values: dict[str, Any]) -> Any:
    """An instance of ``cls`` from the entries of ``values`` that name its fields (the rest are ignored)."""
    names = {f.name for f in dataclasses.fields(cls)}
    return cls(**{k: v for k, v in values.items() if k in names})
