"""The planner's decision without a node: from a world state and the newest model output to an acceleration,
for every planner of ``swarm-planner`` (naive, naive_flee; HAS or DSS with the paper's Monte Carlo search,
section 3.3, or our sequence search, :mod:`attacker_planner.sequence`). The node
(:mod:`attacker_planner.planner_node`) wires it to topics; the offline episode loop
(:mod:`swarm_infiltration.offline`) drives it directly. Pure apart from the clock it is given.

Model outputs arrive as messages and are read by :mod:`attacker_planner.model_outputs`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from attacker_planner.kinematics import rollout_paths
from attacker_planner.montecarlo import MonteCarloPlanner
from attacker_planner.naive import flee_accel, naive_accel
from attacker_planner.patrol_flow import PatrolFlow
from attacker_planner.sequence import SequencePlan, SequencePlanner
from attacker_planner.sequence_models import (
    DEPARTURE_PX,
    RISK_DISCOUNT,
    ConstantVelocity,
    DSSSequence,
    HASSequence,
    MemberForecast,
)
from attacker_planner.swarm_forecast import SwarmForecast
from swarm_models.has.ellipse import chi2_scale
from swarm_msgs_py.convert import WorldArrays
from swarm_sim.params import BoidsParams

NAIVE = ("naive", "naive_flee")
LIVE = ("rollouts", "budget_ms", "failure_cost", "encounter_ticks")
"""Parameters that can change while the planner runs (:meth:`Decider.tune`, ``ros2 param set``)."""


class Decider:
    """One planner's decisions, configured by the planner node's parameters ``p`` (name -> value);
    ``members``: the sequence search's forecast of the seen defenders with HAS
    (:class:`~attacker_planner.sequence_models.HASSequence`; default: the one ``reflex_forecast`` names)."""

    def __init__(self, p: dict[str, Any], members: MemberForecast | None = None) -> None:
        self.p = p
        self.given_members = members
        self.kind = p["planner"]
        self.mc = MonteCarloPlanner(
            np.random.default_rng(p["seed"]), p["rollouts"], p["horizon"], p["action_magnitude"]
        )
        self.swarm = SwarmForecast(p["horizon"], p["reanchor_ticks"])
        self.search = p["search"] if self.kind in ("has", "dss") else "paper"
        self.sequence = self._sequence() if self.search == "cem" else None
        self.last_plan: SequencePlan | None = None
        self.last_action: np.ndarray | None = None  # the paper search's last constant action
        self.counts = {"naive_fallbacks": 0, "no_model": 0}

    def tune(self, name: str, value: Any) -> None:
        """Put a checked new value of a :data:`LIVE` parameter into effect from the next decision on."""
        if name not in LIVE:
            raise KeyError(f"parameter {name!r} cannot change while the planner runs")
        self.p[name] = value
        self.mc.rollouts = self.p["rollouts"]
        if self.sequence is not None:
            self.sequence.planner.budget_s = self.p["budget_ms"] / 1e3
            self.sequence.planner.failure_cost = self.p["failure_cost"]
            self.sequence.planner.encounter_ticks = self.p["encounter_ticks"]

    @property
    def learns(self) -> bool:
        """Whether this planner needs a model (and holds still while the episode observes)."""
        return self.kind not in NAIVE

    def _sequence(self) -> DSSSequence | HASSequence:
        p = self.p
        planner = SequencePlanner(
            np.random.default_rng(p["seed"]),
            budget_s=p["budget_ms"] / 1e3,
            max_accel=p["action_magnitude"],
            failure_cost=p["failure_cost"],
            encounter_ticks=p["encounter_ticks"],
            discount=RISK_DISCOUNT[self.kind],
            departure_px=DEPARTURE_PX[self.kind],
        )
        if self.kind == "dss":
            return DSSSequence(planner, p["interaction"], p["interaction_ticks"], p["reanchor_ticks"])
        return HASSequence(planner, chi2_scale(p["has_confidence"]), p["reflex_ticks"], self._members())

    def _members(self) -> MemberForecast:
        if self.given_members is not None:
            return self.given_members
        if self.p["reflex_forecast"] == "patrol_flow":
            return PatrolFlow(ticks=self.p["reflex_ticks"], seed=self.p["seed"])
        return ConstantVelocity()

    def warm_up(self) -> None:
        """Compile (or load) the rollout kernels before the episode, so that the first plan is not late."""
        here, target = np.array([600.0, 500.0]), np.array([550.0, 500.0])
        if self.sequence is not None:
            defenders = here + np.array([[-20.0, 0.0], [-20.0, 8.0]])
            world = WorldArrays(0, 0, defenders, np.zeros((2, 2)), here, np.zeros(2), target, 10.0, 6.0)
            if self.kind == "dss":
                self.sequence.plan(world, BoidsParams().as_array(), target[None], 0, None)
            else:
                self.sequence.plan(world, 0, np.tile([530.0, 500.0, 20.0, 10.0, 0.0], (10, 1)), 10**6, None)
            self.sequence = self._sequence()  # a fresh search state
        elif self.kind == "has":
            self.mc.plan_has(
                here, np.zeros(2), target, 10.0, np.tile([0.0, 0.0, 1.0, 1.0, 0.0], (self.p["horizon"], 1))
            )
        elif self.kind == "dss":
            swarm = SwarmForecast(self.p["horizon"]).positions(
                0, np.zeros((2, 2)), np.zeros((2, 2)), 0, np.zeros((1, 2)), BoidsParams().as_array()
            )
            self.mc.plan_dss(here, np.zeros(2), target, 10.0, swarm, 6.0)

    def observe(self, world: Any) -> None:
        """Every state, whether planned from or not (the sequence search measures its forecasts' error)."""
        if self.sequence is not None:
            self.sequence.observe(world.tick, world.defender_pos, world.defender_vel)

    def plan(self, world: Any, model: dict[str, Any] | None, clock: Callable[[], float] | None) -> np.ndarray:
        """The acceleration for ``world`` given the newest model output (None before the first)."""
        if self.sequence is not None:  # no naive fallback: without a model output yet, keep still
            if model is None:
                self.counts["no_model"] += 1
                return np.zeros(2)
            return self._plan_sequence(world, model, clock)
        if self.kind == "naive_flee":
            return flee_accel(world.attacker_pos, world.target, world.defender_pos)
        if self.kind == "naive" or model is None or world.tick - model["tick"] > self.p["stale_ticks"]:
            if self.kind != "naive":
                self.counts["naive_fallbacks"] += 1
            self.last_action = None  # no plan to show
            accel = naive_accel(world.attacker_pos, world.target, world.defender_pos, self.p["naive_accel"])
            norm = np.hypot(*accel)
            return accel * (self.p["naive_accel"] / norm) if norm > self.p["naive_accel"] else accel
        horizon = self.p["horizon"]
        if self.kind == "has":
            ahead = world.tick - model["tick"]  # the forecast starts at its source tick
            index = np.clip(np.arange(ahead, ahead + horizon), 0, len(model["forecast"]) - 1)
            plan = self.mc.plan_has(
                world.attacker_pos, world.attacker_vel, world.target, world.target_radius, model["forecast"][index]
            )
        else:
            defenders = self.swarm.positions(
                world.tick,
                world.defender_pos,
                world.defender_vel,
                model["current"],
                model["waypoints"],
                model["params"].as_array(),
            )
            margin = self.p["collision_margin"]
            plan = self.mc.plan_dss(
                world.attacker_pos,
                world.attacker_vel,
                world.target,
                world.target_radius,
                defenders,
                world.capture_radius if margin is None else margin,
            )
        self.last_action = plan.action
        return plan.action

    def planned_path(self, world: Any) -> np.ndarray | None:
        """The attacker's positions (T, 2) on the plan chosen last from ``world``: the sequence search's path,
        or the paper search's constant action rolled out over its horizon (paper 3.3); None for the naive
        planners and while no plan was made."""
        if self.sequence is not None:
            return None if self.last_plan is None else self.last_plan.path
        if self.last_action is None:
            return None
        paths = rollout_paths(
            world.attacker_pos, world.attacker_vel, self.last_action[None], self.p["horizon"], self.mc.drive_speed
        )
        return paths[:, 0]

    def _plan_sequence(self, world: Any, model: dict[str, Any], clock: Callable[[], float] | None) -> np.ndarray:
        """One cycle of the sequence search (``search:=cem``) on the newest model output."""
        if self.kind == "has":
            plan = self.sequence.plan(world, model["tick"], model["forecast"], self.p["stale_ticks"], clock)
        else:
            plan = self.sequence.plan(world, model["params"].as_array(), model["waypoints"], model["current"], clock)
        self.last_plan = plan
        return plan.action

    def sequence_diagnostics(self) -> dict[str, Any]:
        """What the sequence search's last plan predicted, and its forecasts' measured error."""
        plan = self.last_plan
        values: dict[str, Any] = {"search": "cem"}
        if self.kind == "has":
            values["stale_forecasts"] = self.sequence.stale_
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
