"""The one registry of swarm models (ARCHITECTURE.md section 10, after Gymnasium's registry): a name maps to
a factory, its parameters dataclass, the topic and message type of its output and the reader that turns that
message into what a planner needs. The model node, the planner node, the offline loop and the launcher read
it; nobody else compares model names.

Entry points are ``"module:attribute"`` strings, resolved on first use, so that this module stays light to
import (a launch file reads it). Other packages add models through the Python entry-point group
``swarm_infiltration.models``: an entry named ``NAME`` whose object is a :class:`ModelSpec`.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module, metadata
from typing import Any, Protocol

ENTRY_POINT_GROUP = "swarm_infiltration.models"


class SwarmModel(Protocol):
    """A swarm model as the model node and the offline loop drive it (paper section 3)."""

    def warm_up(self) -> None:
        """Compile or load what the first update needs, before the episode starts."""

    def observe(self, world: Any) -> None:
        """Take in an admitted state (:class:`swarm_msgs_py.convert.WorldArrays`)."""

    def update(self, clock: Any) -> Any | None:
        """One bounded learning cycle from the newest state: the output message, or None when nothing new."""

    def diagnostics(self) -> dict[str, Any]:
        """Key values for /diagnostics."""

    def quality(self, scenario: Any, published: list[Any], states: dict[int, Any]) -> dict[str, Any]:
        """How well it learned, against the true ``scenario`` and defender positions ``states`` by tick."""


def resolve(entry_point: str) -> Any:
    """The object a ``"module:attribute"`` string names."""
    module, _, attribute = entry_point.partition(":")
    return getattr(import_module(module), attribute)


@dataclass(frozen=True)
class ModelSpec:
    """A registered model: ``factory(params, seed) -> SwarmModel`` and ``parameters`` (a dataclass of
    :mod:`swarm_msgs_py.settings`), as entry-point strings; its output's ``topic`` and ROS ``message`` type,
    and ``reader(message) -> dict`` (raises MalformedMessageError), which gives at least the output's
    ``tick``; ``learned``: the boids parameters it learns (for the learning-curve figure); ``truth``: it is
    given the episode's scenario (``scenario=`` a :class:`~swarm_sim.scenario.Scenario` to the factory; the
    model node loads it from its ``scenario`` parameter): a model that knows the truth, for measurement only."""

    name: str
    factory: str
    parameters: str
    topic: str
    message: str
    reader: str
    label: str
    learned: tuple[str, ...] = ()
    truth: bool = False

    def build(self, values: dict[str, Any], seed: int = 0, **extra: Any) -> SwarmModel:
        """The model, with ``values`` (name -> value) over its parameters' defaults (and ``extra`` to its
        factory: the ``scenario`` of a model given the truth)."""
        from swarm_msgs_py.settings import with_values

        return resolve(self.factory)(with_values(self.params_class, values), seed, **extra)

    @property
    def params_class(self) -> type:
        return resolve(self.parameters)

    @property
    def read(self) -> Any:
        return resolve(self.reader)


_ELLIPSES = ("/swarm_model/ellipses", "swarm_msgs/msg/EllipseForecast", "swarm_models.outputs:forecast_of")
_ESTIMATE = ("/swarm_model/estimate", "swarm_msgs/msg/SwarmEstimate", "swarm_models.outputs:estimate_of")


class Registry(dict):
    """Specs by name, with the entry-point group's plugins loaded on first lookup; ``what`` names the kind
    in errors."""

    def __init__(self, what: str, group: str) -> None:
        super().__init__()
        self.what, self.group, self.plugins_loaded = what, group, False

    def register(self, spec: Any) -> Any:
        """Add ``spec`` (a name may be registered once)."""
        if spec.name in self and self[spec.name] != spec:
            raise ValueError(f"{self.what} {spec.name!r} is registered already")
        self[spec.name] = spec
        return spec

    def all(self) -> dict[str, Any]:
        """Every registered spec, the entry-point group's included, by name."""
        if not self.plugins_loaded:
            self.plugins_loaded = True
            for entry in metadata.entry_points(group=self.group):
                self.register(entry.load())
        return self

    def get_spec(self, name: str) -> Any:
        """The spec ``name``; a ValueError that lists the names otherwise."""
        found = self.all()
        if name not in found:
            raise ValueError(f"{self.what} {name!r} is invalid: expected one of {', '.join(found)}")
        return found[name]


MODELS = Registry("model", ENTRY_POINT_GROUP)
register = MODELS.register
register(ModelSpec("has", "swarm_models.models:HASModel", "swarm_models.models:HASParams", *_ELLIPSES, "HAS"))
register(
    ModelSpec(
        "dss1",
        "swarm_models.models:dss1",
        "swarm_models.models:DSSParams",
        *_ESTIMATE,
        "DSS-1",
        ("separation_radius",),
    )
)
register(
    ModelSpec(
        "dss3",
        "swarm_models.models:dss3",
        "swarm_models.models:DSSParams",
        *_ESTIMATE,
        "DSS-3",
        ("separation_radius", "alignment_radius", "cohesion_radius"),
    )
)

register(
    ModelSpec(
        "oracle",
        "swarm_models.oracle:OracleModel",
        "swarm_models.oracle:OracleParams",
        *_ESTIMATE,
        "oracle (true swarm)",
        truth=True,
    )
)


def models() -> dict[str, ModelSpec]:
    """Every registered model, the entry-point group's included, by name."""
    return MODELS.all()


def model(name: str) -> ModelSpec:
    """The registered model ``name``; a ValueError that lists the names otherwise."""
    return MODELS.get_spec(name)
