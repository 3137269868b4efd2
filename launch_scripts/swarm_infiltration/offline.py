"""Offline episodes: the pure cores of an episode (world, model, decision) in one process and without DDS,
as fast as they compute, with each model update and each decision charged its measured compute time, so
that the swarm moves on while they think, as it does in a real-time episode (paper 4.2.2: the world does
not wait).

The timeline per tick: the world steps with the command in force; the model and the decider observe the new
state; the model works through the tick, update after update from the newest state (HAS:
:meth:`EllipseForecaster.update`, DSS: :meth:`DSSModel.iterate`), each output reaching the planner when its
compute time has passed, as the same message the model node publishes; a planner that is free decides from
the newest state and model output (:class:`attacker_planner.decision.Decider`), and its command is in force
from the first step that starts after its compute time (within one tick: the next step, as the simulator
node applies the newest command at each tick). The model and the planner each have a core of their own
here; in a real-time episode on two shared cores they also wait for each other and for the simulator, so
these episodes are an optimistic approximation.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numba
import numpy as np
from threadpoolctl import threadpool_limits

from attacker_planner.decision import Decider
from attacker_planner.episode_graph import MONTE_CARLO, OBSERVE_TICKS, SEQUENCE, model_of
from attacker_planner.model_outputs import estimate_of, forecast_of
from attacker_planner.planner_node import DEFAULTS as PLANNER_DEFAULTS
from swarm_infiltration.recording import LEAD_TICKS, dss_errors, has_coverage
from swarm_models.dss import DSSModel
from swarm_models.has.forecast import EllipseForecaster
from swarm_models.model_node import dss_message, has_message
from swarm_msgs_py.convert import WorldArrays, unpack_ellipse_forecast
from swarm_sim.scenario import TICKS_PER_SECOND, Scenario, tick_stamp_ns
from swarm_sim.world import World, reset, simulate_swarm, step


def measured(seconds: float) -> float:
    """The compute time charged for a measured one: itself."""
    return seconds


def _percentiles(values: list[float], name: str) -> dict[str, float | None]:
    arr = np.asarray(values, dtype=np.float64) * 1e3
    if not len(arr):
        return {f"{name}_p50": None, f"{name}_p99": None, f"{name}_max": None}
    return {
        f"{name}_p50": float(np.median(arr)),
        f"{name}_p99": float(np.percentile(arr, 99)),
        f"{name}_max": float(arr.max()),
    }


@dataclass
class ExactMembers:
    """The seen defenders over the next ticks as the true swarm of ``episode`` moves them, without the attacker
    (the waypoint index is the episode's own): ``OfflineEpisode(exact_members=True)``'s forecast."""

    episode: OfflineEpisode

    def observe(self, tick: int, defender_pos: np.ndarray, defender_vel: np.ndarray) -> None:
        pass

    def __call__(self, state: WorldArrays, ticks: int) -> np.ndarray:
        world, sc = self.episode.world_, self.episode.scenario
        current = world.waypoint_index if world is not None else 0
        boids = sc.boids.as_array()[None]
        return simulate_swarm(state.defender_pos, state.defender_vel, current, sc.waypoint_array, boids, ticks)[:, 0]


@dataclass
class OfflineEpisode:
    """One episode of ``planner`` (a name of :data:`attacker_planner.episode_graph.PLANNERS`) on ``scenario``.

    ``exact_members`` (a what-if for research, HAS's sequence search only): the seen defenders' forecast
    over the planner's reflex ticks is the true defender-only simulation from the true state
    (:class:`ExactMembers`) instead of the one the ``reflex_forecast`` parameter names; it measures what
    HAS's plans lack, not what an attacker can know (``benchmarks/has_members.py``, docs/results).
    """

    scenario: Scenario
    defenders: int
    planner: str
    seed: int = 0
    time_limit_s: float = 300.0
    charge: Callable[[float], float] = measured
    has_budget_ms: float = 0.0
    planner_params: dict[str, Any] = field(default_factory=dict)
    learning_s: float = 60.0
    clock: Callable[[], float] = time.perf_counter
    exact_members: bool = False

    def __post_init__(self) -> None:
        learns = self.planner in MONTE_CARLO
        self.scenario = replace(self.scenario, max_accel=0.1 if learns else 0.5)
        self.observe_ticks = OBSERVE_TICKS if learns else 0
        p = dict(PLANNER_DEFAULTS)
        p.update(planner="dss" if self.planner.startswith("dss") else model_of(self.planner), seed=self.seed)
        if learns:
            p["search"] = "cem" if self.planner in SEQUENCE else "paper"
        p.update(self.planner_params)
        self.decider = Decider(p, ExactMembers(self) if self.exact_members else None)
        self.world_: World | None = None
        self.model_kind = model_of(self.planner) if learns else None
        if self.model_kind == "has":
            self.has = EllipseForecaster(budget_s=self.has_budget_ms / 1e3)
        elif self.model_kind is not None:
            self.dss = DSSModel(self.model_kind, seed=self.seed, observe_ticks=self.observe_ticks)

    def _arrays(self, world: World) -> WorldArrays:
        sc = self.scenario
        return WorldArrays(
            world.tick,
            tick_stamp_ns(world.tick),
            world.defender_pos,
            world.defender_vel,
            world.attacker_pos,
            world.attacker_vel,
            np.asarray(sc.target, dtype=np.float64),
            sc.target_radius,
            sc.capture_radius,
        )

    def _model_update(self) -> Any | None:
        """One model cycle from the newest state: the message the model node would publish, or None."""
        if self.model_kind == "has":
            clock = self.clock if self.has_budget_ms > 0 else None
            return has_message(self.has) if self.has.update(clock) else None
        return dss_message(self.dss) if self.dss.iterate() else None

    def run(self) -> dict[str, Any]:
        """Play the episode; its outcome, timings and model quality (module docstring). One thread, as
        each node runs (numba's and the BLAS's)."""
        numba.set_num_threads(1)
        with threadpool_limits(1):
            return self._play()

    def _play(self) -> dict[str, Any]:
        limit = round(self.time_limit_s * TICKS_PER_SECOND)
        world = reset(self.scenario, self.defenders, np.random.default_rng(self.seed))
        if self.decider.learns:
            self.decider.warm_up()
        if self.model_kind not in (None, "has"):
            self.dss.learner.warm_up()  # as the model node does before its first state: no compile in the episode
        command, commands, outputs = np.zeros(2), deque(), deque()
        model: dict[str, Any] | None = None
        model_free, planner_free = 0.0, 0
        model_s, planner_s, published = [], [], []
        samples: dict[int, np.ndarray] = {}
        stale = 0
        while world.outcome is None:
            while commands and commands[0][0] <= world.tick:
                command = commands.popleft()[1]
            world = self.world_ = step(world, command, self.scenario, limit)
            state = self._arrays(world)
            if self.model_kind == "has":
                if len(world.defender_pos) >= 2:
                    self.has.observe(world.defender_pos, world.tick)
                if world.tick % self.has.sample_every == 0:
                    samples[world.tick] = world.defender_pos
            elif self.model_kind is not None:
                self.dss.observe(world.tick, world.defender_pos, world.defender_vel)
            self.decider.observe(state)
            now = world.tick / TICKS_PER_SECOND
            model_free = max(model_free, now)
            while self.model_kind is not None and model_free < now + 1.0 / TICKS_PER_SECOND:
                t0 = self.clock()
                message = self._model_update()
                if message is None:  # nothing new to learn from until the next state
                    break
                spent = self.clock() - t0
                model_s.append(spent)
                model_free += self.charge(spent)
                outputs.append((math.ceil(model_free * TICKS_PER_SECOND), message))
                published.append(message)
            while outputs and outputs[0][0] <= world.tick:
                message = outputs.popleft()[1]
                model = forecast_of(message) if self.model_kind == "has" else estimate_of(message)
            if world.tick >= planner_free and world.tick >= self.observe_ticks:
                t0 = self.clock()
                accel = self.decider.plan(state, model, self.clock)
                spent = self.clock() - t0
                planner_s.append(spent)
                planner_free = world.tick + max(1, math.ceil(self.charge(spent) * TICKS_PER_SECOND))
                commands.append((planner_free - 1, np.asarray(accel, dtype=np.float64)))  # the next step's
                if model is not None and world.tick - model["tick"] > self.decider.p["stale_ticks"]:
                    stale += 1
        return self._summary(world, model_s, planner_s, published, samples, stale)

    def _summary(self, world, model_s, planner_s, published, samples, stale) -> dict[str, Any]:
        reached = world.outcome == "reached"
        out: dict[str, Any] = {
            "scenario": self.scenario.name,
            "defenders": self.defenders,
            "planner": self.planner,
            "seed": self.seed,
            "outcome": str(world.outcome),
            "ticks": world.tick,
            "time_to_target_s": world.tick / TICKS_PER_SECOND if reached else None,
            "decisions": len(planner_s),
            **_percentiles(planner_s, "planner_ms"),
            "model_updates": len(model_s),
            **_percentiles(model_s, "model_ms"),
            "stale_decisions": stale,
            **self.decider.counts,
        }
        if self.model_kind == "has":
            series = [unpack_ellipse_forecast(m) for m in published]
            coverage = has_coverage(samples, series)
            out["coverage_observed"] = coverage["observed_mean"]
            for lead in LEAD_TICKS:
                seconds = lead // TICKS_PER_SECOND
                out[f"coverage_{seconds}s"] = coverage[f"predicted_{seconds}s_mean"]
        elif self.model_kind is not None:
            out.update(self._dss_quality(published))
        return out

    def _dss_quality(self, published: list[Any]) -> dict[str, Any]:
        """Waypoints found and parameter errors ``learning_s`` after the observation phase (or at the end)."""
        until = self.observe_ticks + int(self.learning_s * TICKS_PER_SECOND)
        learned = [m for m in published if m.source_tick <= until] or published[:1]
        errors = dss_errors(learned, self.scenario.boids) if learned else {}
        truth = np.unique(self.scenario.waypoint_array, axis=0)
        tracker, wtilde = self.dss.tracker, self.dss.waypoints.waypoints_
        out: dict[str, Any] = {
            "learning_s": (learned[-1].source_tick - self.observe_ticks) / TICKS_PER_SECOND if learned else None,
            "waypoints_inferred": bool(tracker.complete_),
            "inferred_error_px": _route_error(truth, np.asarray(tracker.waypoints)) if tracker.complete_ else None,
            "wtilde_error_px": _route_error(truth, wtilde) if wtilde is not None else None,
        }
        for name in self.dss.learner.learned:
            out[f"nse_{name}"] = errors[name]["nse_final"] if name in errors else None
        return out


def _route_error(truth: np.ndarray, estimated: np.ndarray) -> float | None:
    """Mean distance (px) from each true waypoint to the nearest estimated one."""
    if estimated is None or len(estimated) == 0:
        return None
    return float(np.linalg.norm(truth[:, None] - np.asarray(estimated)[None], axis=2).min(axis=1).mean())
