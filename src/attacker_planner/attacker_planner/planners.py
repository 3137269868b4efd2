"""The planners behind one shape (:class:`attacker_planner.registry.Planner`): from a world state and the
newest model output to an acceleration, for every planner of the registry: naive and naive_flee (paper
4.2.2 and the authors' code), HAS and DSS with the paper's Monte Carlo search (section 3.3), and HAS and DSS
with our sequence search (:mod:`attacker_planner.sequence`). The planner node wires them to topics and the
offline episode loop drives them directly. Pure apart from the clock each plan is given.

Each planner's settings are a parameters dataclass (:mod:`swarm_msgs_py.settings`), from which the planner
node's parameters are derived; the fields marked live can change while it runs (``ros2 param set``).
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from attacker_planner.kinematics import rollout_paths
from attacker_planner.montecarlo import MonteCarloPlanner
from attacker_planner.naive import flee_accel, naive_accel
from attacker_planner.patrol_flow import PatrolFlow
from attacker_planner.sequence import SequencePlan, SequencePlanner
from attacker_planner.sequence_models import (
    DSS_DEPARTURE_PX,
    DSS_DISCOUNT,
    HAS_DISCOUNT,
    ConstantVelocity,
    DSSSequence,
    HASSequence,
    MemberForecast,
)
from attacker_planner.swarm_forecast import SwarmForecast
from swarm_models.has.ellipse import PAPER_CONFIDENCE, chi2_scale
from swarm_msgs_py.convert import WorldArrays
from swarm_msgs_py.settings import live_settings, setting
from swarm_sim.params import BoidsParams

Clock = Callable[[], float] | None


@dataclass(frozen=True)
class FleeParams:
    """naive_flee has no settings: the authors' rule (:func:`attacker_planner.naive.flee_accel`)."""


@dataclass(frozen=True)
class NaiveParams:
    """The naive planner's settings (paper 4.2.2)."""

    naive_accel: float = setting(0.5, "naive attraction m_w (and its clip)", low=0.0)


@dataclass(frozen=True)
class ModelParams(NaiveParams):
    """What every planner on a model's output shares."""

    action_magnitude: float = setting(0.1, "|v| of Monte Carlo actions", low=0.0)
    reanchor_ticks: int = setting(
        60, "DSS: re-simulate the swarm from the newest state at least this often (extend it in between)", low=0
    )
    stale_ticks: int = setting(120, "model output older than this: naive (paper search) or counted (cem)", low=1)


@dataclass(frozen=True)
class PaperParams(ModelParams):
    """The paper's Monte Carlo search (section 3.3)."""

    rollouts: int = setting(300, "|V|, sampled actions per plan", low=1, live=True)
    horizon: int = setting(800, "h, ticks per rollout", low=1)
    collision_margin: float | None = setting(
        None, "DSS rollout collision distance; the capture radius when unset", low=0.0
    )


@dataclass(frozen=True)
class SequenceParams(ModelParams):
    """Our sequence search (:mod:`attacker_planner.sequence`)."""

    budget_ms: float = setting(12.0, "cem: wall-clock budget of one plan cycle", low=0.0, live=True)
    failure_cost: float = setting(3000.0, "cem: ticks a capture costs (the risk's price)", low=0.0, live=True)
    encounter_ticks: float = setting(
        10.0,
        "cem: consecutive ticks of one near pass, counted as one chance to be caught (the forecast's error "
        "persists from tick to tick)",
        low=1.0,
        live=True,
    )
    interaction: bool = setting(True, "cem, DSS: re-score candidates near the swarm on a swarm that sees the attacker")
    interaction_ticks: int = setting(90, "cem, DSS: ticks of the interaction-aware forecast", low=1)
    reflex_ticks: int = setting(
        40,
        "cem, HAS: ticks over which the plan's hazard hands over from the observed defenders, forecast by "
        "reflex_forecast, to the ellipse",
        low=1,
    )
    reflex_forecast: str = setting(
        "patrol_flow",
        "cem, HAS: the observed defenders' forecast over reflex_ticks: patrol_flow (where the swarm's members "
        "went before from the same place, velocity and phase of the patrol, learned in the run, and their own "
        "acceleration over the first ticks) or constant_velocity",
        choices=("constant_velocity", "patrol_flow"),
    )
    has_confidence: float = setting(
        PAPER_CONFIDENCE, "cem, HAS: the model's ellipse confidence", low=0.5, high=0.99999999
    )


WARM_UP_ATTACKER = np.array([600.0, 500.0])
WARM_UP_TARGET = np.array([550.0, 500.0])
"""Where the warm-up plans are made: a small world near the default target, for the kernels' first compile."""


def warm_up_world() -> WorldArrays:
    """Two defenders beside the attacker, for a warm-up plan."""
    defenders = WARM_UP_ATTACKER + np.array([[-20.0, 0.0], [-20.0, 8.0]])
    return WorldArrays(0, 0, defenders, np.zeros((2, 2)), WARM_UP_ATTACKER, np.zeros(2), WARM_UP_TARGET, 10.0, 6.0)


class BasePlanner(ABC):
    """What every planner has: its settings, counters for /diagnostics and, by default, nothing to learn,
    warm up, show or report."""

    def __init__(self, params: Any, seed: int = 0) -> None:
        self.params = params
        self.seed = seed
        self.counts = {"naive_fallbacks": 0, "no_model": 0}
        self.last_candidates: int | None = None
        """Candidates the last plan scored (None for planners without a search pool)."""

    def warm_up(self) -> None:
        """Compile (or load) the rollout kernels before the episode, so that the first plan is not late."""
        return None  # a planner without kernels has nothing to compile

    def observe(self, world: Any) -> None:
        """Every admitted state, whether planned from or not."""
        return None  # a planner that learns nothing from states

    @abstractmethod
    def plan(self, world: Any, output: dict[str, Any] | None, clock: Clock) -> np.ndarray:
        """The acceleration for ``world`` given the newest model output (None before the first), within the
        planner's budget on ``clock`` (None: unbounded, deterministic)."""

    def planned_path(self, world: Any) -> np.ndarray | None:
        """The attacker's positions (T, 2) on the plan chosen last from ``world``; None without one."""
        return None

    def diagnostics(self) -> dict[str, Any]:
        return {}

    def tune(self, name: str, value: Any) -> None:
        """Put a checked new value of a live setting into effect from the next decision on."""
        if name not in live_settings(type(self.params)):
            raise KeyError(f"parameter {name!r} cannot change while the planner runs")
        self.params = dataclasses.replace(self.params, **{name: value})
        self._retune()

    def _retune(self) -> None:
        """Hand a tuned setting to the search; a planner whose settings are read at each plan has none."""
        return None


def clipped_naive(world: Any, magnitude: float) -> np.ndarray:
    """The naive rule's acceleration (paper 4.2.2), clipped to ``magnitude``."""
    accel = naive_accel(world.attacker_pos, world.target, world.defender_pos, magnitude)
    norm = np.hypot(*accel)
    return accel * (magnitude / norm) if norm > magnitude else accel


class NaivePlanner(BasePlanner):
    """Attraction to the target plus repulsion from defenders within r_s (paper 4.2.2)."""

    def plan(self, world: Any, output: dict[str, Any] | None, clock: Clock) -> np.ndarray:
        return clipped_naive(world, self.params.naive_accel)


class FleePlanner(BasePlanner):
    """The naive rule of the authors' released code: flee from the nearest defender within r_s."""

    def plan(self, world: Any, output: dict[str, Any] | None, clock: Clock) -> np.ndarray:
        return flee_accel(world.attacker_pos, world.target, world.defender_pos)


class PaperPlanner(BasePlanner):
    """The paper's Monte Carlo search (section 3.3): |V| constant actions rolled out for h ticks on the
    model's output; a missing output, or one more than ``stale_ticks`` old, falls back to naive (counted)."""

    def __init__(self, params: PaperParams, seed: int = 0) -> None:
        super().__init__(params, seed)
        self.mc = MonteCarloPlanner(
            np.random.default_rng(seed), params.rollouts, params.horizon, params.action_magnitude
        )
        self.last_action: np.ndarray | None = None

    def _retune(self) -> None:
        self.mc.rollouts = self.params.rollouts

    def plan(self, world: Any, output: dict[str, Any] | None, clock: Clock) -> np.ndarray:
        if output is None or world.tick - output["tick"] > self.params.stale_ticks:
            self.counts["naive_fallbacks"] += 1
            self.last_action = None  # no plan to show
            return clipped_naive(world, self.params.naive_accel)
        self.last_action = self._search(world, output).action
        return self.last_action

    @abstractmethod
    def _search(self, world: Any, output: dict[str, Any]) -> Any:
        """The Monte Carlo plan on this model's output (paper 3.3)."""

    def planned_path(self, world: Any) -> np.ndarray | None:
        """The last constant action rolled out over the horizon (paper 3.3)."""
        if self.last_action is None:
            return None
        paths = rollout_paths(
            world.attacker_pos, world.attacker_vel, self.last_action[None], self.params.horizon, self.mc.drive_speed
        )
        return paths[:, 0]


class PaperHAS(PaperPlanner):
    """HAS's rollouts: capture is entering the forecast ellipse (paper 3.3)."""

    def warm_up(self) -> None:
        ellipses = np.tile([0.0, 0.0, 1.0, 1.0, 0.0], (self.params.horizon, 1))
        self.mc.plan_has(WARM_UP_ATTACKER, np.zeros(2), WARM_UP_TARGET, 10.0, ellipses)

    def _search(self, world: Any, output: dict[str, Any]) -> Any:
        """The Monte Carlo plan on this model's output (paper 3.3)."""
        ahead = world.tick - output["tick"]  # the forecast starts at its source tick
        forecast = output["forecast"]
        index = np.clip(np.arange(ahead, ahead + self.params.horizon), 0, len(forecast) - 1)
        return self.mc.plan_has(
            world.attacker_pos, world.attacker_vel, world.target, world.target_radius, forecast[index]
        )


class PaperDSS(PaperPlanner):
    """DSS's rollouts: capture is meeting a defender of the estimated swarm, simulated (paper 3.3)."""

    def __init__(self, params: PaperParams, seed: int = 0) -> None:
        super().__init__(params, seed)
        self.swarm = SwarmForecast(params.horizon, params.reanchor_ticks)

    def warm_up(self) -> None:
        swarm = SwarmForecast(self.params.horizon).positions(
            0, np.zeros((2, 2)), np.zeros((2, 2)), 0, np.zeros((1, 2)), BoidsParams().as_array()
        )
        self.mc.plan_dss(WARM_UP_ATTACKER, np.zeros(2), WARM_UP_TARGET, 10.0, swarm, 6.0)

    def _search(self, world: Any, output: dict[str, Any]) -> Any:
        """The Monte Carlo plan on this model's output (paper 3.3)."""
        defenders = self.swarm.positions(
            world.tick,
            world.defender_pos,
            world.defender_vel,
            output["current"],
            output["waypoints"],
            output["params"].as_array(),
        )
        margin = self.params.collision_margin
        return self.mc.plan_dss(
            world.attacker_pos,
            world.attacker_vel,
            world.target,
            world.target_radius,
            defenders,
            world.capture_radius if margin is None else margin,
        )


class SequenceSearch(BasePlanner):
    """Our sequence search on a model's output (:mod:`attacker_planner.sequence_models`); without an output
    yet it keeps still (no naive fallback)."""

    discount = HAS_DISCOUNT
    departure_px: float | None = None

    def __init__(self, params: SequenceParams, seed: int = 0) -> None:
        super().__init__(params, seed)
        self.sequence = self._sequence()
        self.last_plan: SequencePlan | None = None

    def _planner(self) -> SequencePlanner:
        p = self.params
        return SequencePlanner(
            np.random.default_rng(self.seed),
            budget_s=p.budget_ms / 1e3,
            max_accel=p.action_magnitude,
            failure_cost=p.failure_cost,
            encounter_ticks=p.encounter_ticks,
            discount=self.discount,
            departure_px=self.departure_px,
        )

    @abstractmethod
    def _sequence(self) -> DSSSequence | HASSequence:
        """A fresh search state on this model's forecast."""

    def _retune(self) -> None:
        planner, p = self.sequence.planner, self.params
        planner.budget_s = p.budget_ms / 1e3
        planner.failure_cost = p.failure_cost
        planner.encounter_ticks = p.encounter_ticks

    def warm_up(self) -> None:
        self.sequence.plan(warm_up_world(), self._warm_up_output(), None)
        self.sequence = self._sequence()  # a fresh search state

    @abstractmethod
    def _warm_up_output(self) -> dict[str, Any]:
        """A model output for the warm-up world."""

    def observe(self, world: Any) -> None:
        self.sequence.observe(world.tick, world.defender_pos, world.defender_vel, world.ids)

    def plan(self, world: Any, output: dict[str, Any] | None, clock: Clock) -> np.ndarray:
        if output is None:
            self.counts["no_model"] += 1
            return np.zeros(2)
        self.last_plan = self.sequence.plan(world, output, clock)
        self.last_candidates = self.last_plan.candidates
        return self.last_plan.action

    def planned_path(self, world: Any) -> np.ndarray | None:
        return None if self.last_plan is None else self.last_plan.path

    def diagnostics(self) -> dict[str, Any]:
        """What the last plan predicted, and the forecasts' measured error."""
        plan = self.last_plan
        values: dict[str, Any] = {"search": "cem"}
        if plan is not None:
            values.update(
                predicted_clearance_px=plan.clearance if np.isfinite(plan.clearance) else -1.0,
                predicted_ticks_to_target=plan.ticks_to_target if plan.ticks_to_target is not None else -1,
                predicted_capture_probability=plan.capture_probability,
                rounds=plan.rounds,
                rescored=plan.rescored,
            )
        values.update({f"forecast_error_px.lag_{lag}": e for lag, e in sorted(self.sequence.audit.error_.items())})
        return values


class SequenceDSS(SequenceSearch):
    """The sequence search on a DSS estimate, with the interaction-aware re-scoring."""

    discount = DSS_DISCOUNT
    departure_px = DSS_DEPARTURE_PX

    def _sequence(self) -> DSSSequence:
        p = self.params
        return DSSSequence(self._planner(), p.interaction, p.interaction_ticks, p.reanchor_ticks)

    def _warm_up_output(self) -> dict[str, Any]:
        """A model output for the warm-up world."""
        return {"tick": 0, "params": BoidsParams(), "waypoints": WARM_UP_TARGET[None], "current": 0}


class SequenceHAS(SequenceSearch):
    """The sequence search on a HAS forecast; ``members``: the seen defenders' forecast over the reflex ticks
    (default: the one ``reflex_forecast`` names)."""

    def __init__(self, params: SequenceParams, seed: int = 0, members: MemberForecast | None = None) -> None:
        self.given_members = members
        super().__init__(params, seed)

    def _members(self) -> MemberForecast:
        if self.given_members is not None:
            return self.given_members
        if self.params.reflex_forecast == "patrol_flow":
            return PatrolFlow(ticks=self.params.reflex_ticks, seed=self.seed)
        return ConstantVelocity()

    def _sequence(self) -> HASSequence:
        p = self.params
        return HASSequence(
            self._planner(), chi2_scale(p.has_confidence), p.reflex_ticks, self._members(), p.stale_ticks
        )

    def _warm_up_output(self) -> dict[str, Any]:
        """A model output for the warm-up world."""
        return {"tick": 0, "forecast": np.tile([530.0, 500.0, 20.0, 10.0, 0.0], (10, 1))}

    def diagnostics(self) -> dict[str, Any]:
        return {**super().diagnostics(), "stale_forecasts": self.sequence.stale_}
