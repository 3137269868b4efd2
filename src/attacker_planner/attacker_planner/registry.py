"""The one registry of planners (ARCHITECTURE.md section 10, after Gymnasium's registry): a name maps to a
factory, its parameters dataclass, the model it plans on (a name of :mod:`swarm_models.registry`, or None),
and how it is drawn in the figures. The planner node, the episode graph, the offline loop, sweeps,
campaigns and plots read it; nobody else compares planner names.

Entry points are ``"module:attribute"`` strings, resolved on first use, so that this module stays light to
import (a launch file reads it). Other packages add planners through the Python entry-point group
``swarm_infiltration.planners``: an entry named ``NAME`` whose object is a :class:`PlannerSpec`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from swarm_models.registry import ModelSpec, Registry, model, resolve

ENTRY_POINT_GROUP = "swarm_infiltration.planners"


class Planner(Protocol):
    """A planner as the planner node and the offline loop drive it: one call signature for every planner,
    from the state, the newest model output and the clock that bounds the cycle."""

    counts: dict[str, int]
    last_candidates: int | None

    def warm_up(self) -> None:
        """Compile what the first plan needs, before the episode starts."""

    def observe(self, world: Any) -> None:
        """Take in every admitted state, planned from or not."""

    def plan(self, world: Any, output: dict[str, Any] | None, clock: Any) -> Any:
        """The acceleration (2,) from ``world`` and the newest model output (None before the first)."""

    def planned_path(self, world: Any) -> Any:
        """The attacker's positions (T, 2) on the last plan, or None."""

    def diagnostics(self) -> dict[str, Any]:
        """Key values for /diagnostics."""

    def tune(self, name: str, value: Any) -> None:
        """Put a new value of a live setting into effect."""


@dataclass(frozen=True)
class PlannerSpec:
    """A registered planner: ``factory(params, seed) -> Planner`` and ``parameters`` (a dataclass of
    :mod:`swarm_msgs_py.settings`) as entry-point strings; ``model``: the model whose output it plans on
    (its episodes observe first and move at the Monte Carlo planners' acceleration), None for a planner
    that acts at once on the state alone; ``paper``: the paper reports its results (the campaign table);
    ``baseline``: the campaign tests the others against it; ``compared_with``: the planners it is compared
    with on the same seeds."""

    name: str
    factory: str
    parameters: str
    model: str | None
    label: str
    colour: str
    paper: bool = False
    baseline: bool = False
    compared_with: tuple[str, ...] = ()

    @property
    def learns(self) -> bool:
        return self.model is not None

    @property
    def model_spec(self) -> ModelSpec | None:
        return None if self.model is None else model(self.model)

    @property
    def params_class(self) -> type:
        return resolve(self.parameters)

    def build(self, values: dict[str, Any], seed: int = 0, **extra: Any) -> Planner:
        """The planner, with ``values`` (name -> value) over its parameters' defaults."""
        from swarm_msgs_py.settings import with_values

        return resolve(self.factory)(with_values(self.params_class, values), seed, **extra)


PLANNERS = Registry("planner", ENTRY_POINT_GROUP)
register = PLANNERS.register
DEFAULT_PLANNER = "dss1_cem"
"""What an episode uses unless told: the strongest planner of the committed campaign (docs/results/README.md)."""
_P = "attacker_planner.planners:"
_SEQUENCE_BASELINES = ("dss1", "naive_flee")
register(PlannerSpec("naive", _P + "NaivePlanner", _P + "NaiveParams", None, "naive", "tab:gray", baseline=True))
register(PlannerSpec("naive_flee", _P + "FleePlanner", _P + "FleeParams", None, "naive (original rule)", "tab:brown"))
register(PlannerSpec("has", _P + "PaperHAS", _P + "PaperParams", "has", "HAS", "tab:blue", paper=True))
register(PlannerSpec("dss1", _P + "PaperDSS", _P + "PaperParams", "dss1", "DSS-1", "tab:orange", paper=True))
register(PlannerSpec("dss3", _P + "PaperDSS", _P + "PaperParams", "dss3", "DSS-3", "tab:green", paper=True))
for _name, _factory, _model, _label, _colour in (
    ("has_cem", "SequenceHAS", "has", "HAS", "tab:purple"),
    ("dss1_cem", "SequenceDSS", "dss1", "DSS-1", "tab:red"),
    ("dss3_cem", "SequenceDSS", "dss3", "DSS-3", "tab:olive"),
):
    register(
        PlannerSpec(
            _name,
            _P + _factory,
            _P + "SequenceParams",
            _model,
            f"{_label} + sequence search",
            _colour,
            compared_with=_SEQUENCE_BASELINES,
        )
    )
register(
    PlannerSpec(
        "oracle",
        _P + "SequenceDSS",
        _P + "SequenceParams",
        "oracle",
        "oracle: sequence search on the true swarm (measurement only)",
        "black",
    )
)


def planners() -> dict[str, PlannerSpec]:
    """Every registered planner, the entry-point group's included, by name."""
    return PLANNERS.all()


def planner(name: str) -> PlannerSpec:
    """The registered planner ``name``; a ValueError that lists the names otherwise."""
    return PLANNERS.get_spec(name)
