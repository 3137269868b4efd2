"""A campaign spec file for ``swarm-infiltration sweep --campaign FILE`` (paper 4.2's experiment as a file).

YAML with any of ``scenarios``, ``defenders``, ``repeats``, ``seed``, ``rate_hz``, ``time_limit_s``, either
``planners`` (names) or ``series`` (each a ``planner`` with its own ``sim_params``, ``model_params`` and
``planner_params``), and ``sim_params``, ``model_params``, ``planner_params`` for every series. Options given on
the command line override the file; ``--*-param`` options add to every series.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from attacker_planner.registry import planners

NODES = ("sim", "model", "planner")
OPTIONS = ("scenarios", "defenders", "repeats", "seed", "rate_hz", "time_limit_s")
KEYS = (*OPTIONS, "planners", "series", *(f"{node}_params" for node in NODES))
DEFAULTS: dict[str, Any] = {
    "scenarios": ["medium", "hard"],
    "defenders": [60, 120, 240],
    "repeats": 30,
    "seed": 0,
    "rate_hz": 60.0,
    "time_limit_s": 300.0,
}
"""A sweep's options where neither the command line nor a campaign file gives them (every planner runs)."""


class CampaignSpecError(ValueError):
    """A campaign file that cannot be run (one line, naming the value and what is accepted)."""


@dataclass(frozen=True)
class Series:
    """A planner with its non-default node parameters (``NAME:=VALUE`` items): one series of a campaign."""

    planner: str
    sim_params: tuple[str, ...] = ()
    model_params: tuple[str, ...] = ()
    planner_params: tuple[str, ...] = ()

    def with_params(self, sim: tuple[str, ...], model: tuple[str, ...], planner: tuple[str, ...]) -> Series:
        """This series with more parameters after its own (a later item of a name wins)."""
        return Series(self.planner, self.sim_params + sim, self.model_params + model, self.planner_params + planner)

    @property
    def params(self) -> dict[str, list[str]]:
        return {"sim": list(self.sim_params), "model": list(self.model_params), "planner": list(self.planner_params)}


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign file sets: the sweep options it gives and its series (empty where it names none)."""

    options: dict[str, Any]
    series: tuple[Series, ...]


def load_campaign(path: Path) -> CampaignSpec:
    """Read and check a campaign file; every problem is a :class:`CampaignSpecError`."""
    where = str(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise CampaignSpecError(f"{where!r}: cannot be read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise CampaignSpecError(f"{where!r}: not YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise CampaignSpecError(f"{where!r}: expected a mapping with any of {', '.join(KEYS)}")
    unknown = [key for key in data if key not in KEYS]
    if unknown:
        raise CampaignSpecError(f"{where!r}: unknown key {unknown[0]!r}; a campaign file has {', '.join(KEYS)}")
    if "planners" in data and "series" in data:
        raise CampaignSpecError(f"{where!r}: give 'planners' or 'series', not both")
    options = {key: _option(where, key, data[key]) for key in OPTIONS if key in data}
    common = {node: _params(where, f"{node}_params", data.get(f"{node}_params")) for node in NODES}
    if "planners" in data:
        entries = [{"planner": name} for name in _strings(where, "planners", data["planners"])]
    else:
        entries = data.get("series") or []
        if not isinstance(entries, list):
            raise CampaignSpecError(f"{where!r}: 'series' is {entries!r}: expected a list of mappings")
    series = tuple(
        _series(where, index, entry).with_params(common["sim"], common["model"], common["planner"])
        for index, entry in enumerate(entries)
    )
    return CampaignSpec(options, series)


def _series(where: str, index: int, entry: Any) -> Series:
    what = f"series[{index}]"
    if not isinstance(entry, dict) or "planner" not in entry:
        raise CampaignSpecError(f"{where!r}: {what} is {entry!r}: expected a mapping with a 'planner'")
    extra = [key for key in entry if key not in ("planner", *(f"{node}_params" for node in NODES))]
    if extra:
        raise CampaignSpecError(
            f"{where!r}: {what} has unknown key {extra[0]!r}; a series has planner, sim_params, model_params, "
            "planner_params"
        )
    name = _planner(where, f"{what}.planner", entry["planner"])
    params = {node: _params(where, f"{what}.{node}_params", entry.get(f"{node}_params")) for node in NODES}
    return Series(name, params["sim"], params["model"], params["planner"])


def _option(where: str, key: str, value: Any) -> Any:
    if key == "scenarios":
        return _strings(where, key, value)
    if key == "defenders":
        if not isinstance(value, list) or not value or not all(_count(v) and v > 0 for v in value):
            raise CampaignSpecError(f"{where!r}: 'defenders' is {value!r}: expected a list of positive integers")
        return value
    if key in ("repeats", "seed"):
        if not _count(value) or (key == "repeats" and value == 0):
            least = "positive" if key == "repeats" else "non-negative"
            raise CampaignSpecError(f"{where!r}: {key!r} is {value!r}: expected a {least} integer")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float) or not (math.isfinite(value) and value > 0):
        raise CampaignSpecError(f"{where!r}: {key!r} is {value!r}: expected a positive number")
    return float(value)


def _count(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _strings(where: str, key: str, value: Any) -> list[str]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise CampaignSpecError(f"{where!r}: {key!r} is {value!r}: expected a list of names")
    if key == "planners":
        for name in value:
            _planner(where, "planner", name)
    return value


def _planner(where: str, what: str, name: Any) -> str:
    if name not in planners():
        raise CampaignSpecError(f"{where!r}: {what} {name!r} is not a planner; choose from {', '.join(planners())}")
    return name


def _params(where: str, key: str, value: Any) -> tuple[str, ...]:
    if value is None:
        return ()
    if not isinstance(value, dict) or not all(isinstance(k, str) and k for k in value):
        raise CampaignSpecError(f"{where!r}: {key!r} is {value!r}: expected a mapping of parameter names to values")
    return tuple(f"{name}:={_text(v)}" for name, v in value.items())


def _text(value: Any) -> str:
    """A value as the ``NAME:=VALUE`` text that ROS 2 reads back (as YAML) to the same value."""
    return value if isinstance(value, str) else json.dumps(value)
