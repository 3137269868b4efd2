"""Scenarios of the infiltration game (paper section 4.2.1; ARCHITECTURE.md section 5; reference-facts 3-4).

The three built-in difficulty levels differ only in the defenders' waypoints (the "old settings" of the
original DSS code). A scenario file (YAML) may set any field; unknown fields and out-of-range values are
rejected with a one-line :class:`ScenarioError` that names the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from swarm_sim.params import BoidsParams

TICKS_PER_SECOND = 60
"""Sim time: one tick is 1/60 s whatever the wall-clock rate (the original's frameRate(60))."""
PX_S_PER_VELOCITY = 2 * TICKS_PER_SECOND
"""px/s of one world velocity unit: an agent moves by about twice its velocity per tick (two half-steps)."""
PX_S2_PER_ACCEL = PX_S_PER_VELOCITY * TICKS_PER_SECOND
"""px/s² of one unit of commanded acceleration (added to the velocity once per tick)."""


def tick_stamp_ns(tick: int) -> int:
    """Sim time of a tick, in nanoseconds (the stamp of everything computed from that tick)."""
    return tick * 1_000_000_000 // TICKS_PER_SECOND


def stamp_tick(stamp_ns: int) -> int:
    """The tick a sim-time stamp belongs to (inverse of :func:`tick_stamp_ns`)."""
    return round(stamp_ns * TICKS_PER_SECOND / 1_000_000_000)


BUILTIN_WAYPOINTS: dict[str, tuple[tuple[float, float], ...]] = {
    "hard": ((550.0, 535.0), (550.0, 485.0)),
    "medium": ((450.0, 550.0), (650.0, 500.0), (450.0, 405.0)),
    "easy": ((450.0, 550.0), (650.0, 500.0), (450.0, 405.0), (590.0, 305.0)),
}


class ScenarioError(ValueError):
    """A scenario name or file that cannot be used; the message is one line naming the field."""


@dataclass(frozen=True)
class Scenario:
    """Everything about the world except the number of defenders and the seed.

    Attributes
    ----------
    waypoints : tuple of (x, y)
        The defenders' cyclic waypoint list W (one shared current index).
    target, target_radius : the attacker wins within target_radius of target (<= 10 px).
    capture_radius : a defender closer than this (< 6 px) captures the attacker.
    spawn, spawn_speed : defenders start at ``spawn`` with random directions times ``spawn_speed``.
    attacker_distance : the attacker starts this far from the target, on its right-hand side.
    max_accel : the simulator clips commanded accelerations to this magnitude.
    waypoint_radius : a defender this close to the current waypoint moves the swarm on to the next one.
    defenders_see_attacker : defenders count the attacker as a flock-mate (as in the original game).
    boids : the defenders' true parameters.
    """

    name: str
    waypoints: tuple[tuple[float, float], ...]
    target: tuple[float, float] = (550.0, 500.0)
    target_radius: float = 10.0
    capture_radius: float = 6.0
    spawn: tuple[float, float] = (450.0, 510.0)
    spawn_speed: float = 2.0
    attacker_distance: float = 3500.0
    max_accel: float = 0.5
    waypoint_radius: float = 5.0
    defenders_see_attacker: bool = True
    boids: BoidsParams = field(default_factory=BoidsParams)

    @property
    def waypoint_array(self) -> np.ndarray:
        return np.array(self.waypoints, dtype=np.float64)

    def as_dict(self) -> dict[str, Any]:
        """Plain data (for YAML, JSON and MCAP metadata)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["waypoints"] = [list(w) for w in self.waypoints]
        out["target"], out["spawn"] = list(self.target), list(self.spawn)
        out["boids"] = self.boids.as_dict()
        return out


_POSITIVE = ("target_radius", "capture_radius", "attacker_distance", "waypoint_radius")
_NON_NEGATIVE = ("spawn_speed", "max_accel")


def _point(value: Any) -> tuple[float, float] | None:
    if (
        isinstance(value, list | tuple)
        and len(value) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    ):
        return float(value[0]), float(value[1])
    return None


def _check(where: str, name: str, value: Any, accepted: str, ok: bool) -> None:
    if not ok:
        raise ScenarioError(f"{where}: field '{name}' = {value!r} is invalid: expected {accepted}")


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def scenario_from_dict(data: Any, where: str, base: Scenario | None = None) -> Scenario:
    """Validate plain data (a parsed YAML file) into a Scenario; missing fields keep ``base``'s values."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: expected a mapping of scenario fields, got {type(data).__name__}")
    known = {f.name for f in fields(Scenario)}
    for key in data:
        _check(where, str(key), data[key], "a known field (" + ", ".join(sorted(known)) + ")", key in known)
    values: dict[str, Any] = {}
    if "name" in data:
        _check(where, "name", data["name"], "a non-empty string", isinstance(data["name"], str) and data["name"])
        values["name"] = data["name"]
    if "waypoints" in data:
        raw = data["waypoints"]
        points = [_point(p) for p in raw] if isinstance(raw, list) else [None]
        _check(where, "waypoints", raw, "a non-empty list of [x, y] pairs", bool(points) and None not in points)
        values["waypoints"] = tuple(points)
    for name in ("target", "spawn"):
        if name in data:
            point = _point(data[name])
            _check(where, name, data[name], "an [x, y] pair of finite numbers", point is not None)
            values[name] = point
    for name in _POSITIVE + _NON_NEGATIVE:
        if name in data:
            value, positive = data[name], name in _POSITIVE
            in_range = _number(value) and (value > 0 if positive else value >= 0)
            _check(where, name, value, f"a finite number {'> 0' if positive else '>= 0'}", in_range)
            values[name] = float(value)
    if "defenders_see_attacker" in data:
        value = data["defenders_see_attacker"]
        _check(where, "defenders_see_attacker", value, "true or false", isinstance(value, bool))
        values["defenders_see_attacker"] = value
    if "boids" in data:
        values["boids"] = boids_from_dict(data["boids"], where, base.boids if base else BoidsParams())
    if base is None:
        _check(where, "waypoints", None, "a non-empty list of [x, y] pairs", "waypoints" in values)
        values.setdefault("name", Path(where).stem)
        return Scenario(**values)
    return replace(base, **values)


def boids_from_dict(data: Any, where: str, base: BoidsParams) -> BoidsParams:
    """Validate a mapping of boids parameters (every value a finite number >= 0)."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: field 'boids' = {data!r} is invalid: expected a mapping of boids parameters")
    known = base.as_dict()
    values = {}
    for key, value in data.items():
        _check(where, f"boids.{key}", value, "a boids parameter (" + ", ".join(known) + ")", key in known)
        _check(where, f"boids.{key}", value, "a finite number >= 0", _number(value) and value >= 0)
        values[key] = float(value)
    return base.with_values(**values)


def load_scenario(spec: str) -> Scenario:
    """A built-in scenario by name (easy, medium, hard) or a YAML scenario file by path."""
    if spec in BUILTIN_WAYPOINTS:
        return Scenario(name=spec, waypoints=BUILTIN_WAYPOINTS[spec])
    path = Path(spec)
    if not path.is_file():
        raise ScenarioError(
            f"scenario {spec!r} is invalid: expected one of {', '.join(BUILTIN_WAYPOINTS)} or a YAML scenario file"
        )
    try:
        data = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError):
        raise ScenarioError(f"scenario file {spec!r}: not valid YAML") from None
    return scenario_from_dict(data, f"scenario file {spec!r}")
