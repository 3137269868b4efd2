"""Offline episodes: the pure cores of an episode (world, model, decision) in one process and without DDS,
as fast as they compute, with each model update and each decision charged its measured compute time, so
that the swarm moves on while they think, as it does in a real-time episode (paper 4.2.2: the world does
not wait).

The timeline per tick: the world steps with the command in force; the model and the decider observe the new
state; the model works through the tick, update after update from the newest state
(:meth:`swarm_models.registry.SwarmModel.update`), each output reaching the planner when its
compute time has passed, as the same message the model node publishes; a planner that is free decides from
the newest state and model output (a planner of :mod:`attacker_planner.registry`), and its command is in force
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

from attacker_planner.approach import ApproachParams, SensedPlanner
from attacker_planner.episode_graph import episode_settings
from attacker_planner.planner_node import defaults as planner_defaults
from attacker_planner.registry import planner as planner_spec
from swarm_models.perception import Perception, perception_params
from swarm_msgs_py.convert import WorldArrays
from swarm_msgs_py.robot import Goal, Odom
from swarm_msgs_py.settings import with_values
from swarm_sim.scenario import PX_S_PER_VELOCITY, TICKS_PER_SECOND, Scenario, tick_stamp_ns
from swarm_sim.sensing import SENSING_STREAM, SensingModel, SensingParams
from swarm_sim.world import World, reset, simulate_swarm, step

OFFLINE_MODEL_PARAMS = {"budget_ms": 0.0}
"""Model settings the offline loop changes: HAS's updates unbounded, each sample in order (its forecasts are
then a function of the samples alone), since the loop charges every update its compute time anyway."""
TRUTH_EVERY = 10
"""Ticks between the true defender positions kept for the model's quality (HAS samples its series as often)."""
Sensor = tuple[SensingModel, Perception]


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
    """One episode of ``planner`` (a name of :mod:`attacker_planner.registry`) on ``scenario``, with
    ``planner_params`` and ``model_params`` (name -> value) over the nodes' defaults.

    ``exact_members`` (a what-if for research, planners that take a members forecast only: HAS's sequence
    search): the seen defenders' forecast over the planner's reflex ticks is the true defender-only
    simulation from the true state (:class:`ExactMembers`) instead of the one the ``reflex_forecast``
    parameter names; it measures what HAS's plans lack, not what an attacker can know
    (``benchmarks/has_members.py``; docs/results/LOG.md).
    """

    scenario: Scenario
    defenders: int
    planner: str
    seed: int = 0
    time_limit_s: float = 300.0
    charge: Callable[[float], float] = measured
    planner_params: dict[str, Any] = field(default_factory=dict)
    model_params: dict[str, Any] = field(default_factory=dict)
    clock: Callable[[], float] = time.perf_counter
    exact_members: bool = False
    sensing: SensingParams | None = None

    def __post_init__(self) -> None:
        spec = planner_spec(self.planner)
        settings = episode_settings(self.planner, sensed=self.sensing is not None)
        self.scenario = replace(self.scenario, max_accel=settings["max_accel"])
        self.observe_ticks = settings["observe_ticks"]
        extra = {"members": ExactMembers(self)} if self.exact_members else {}
        values = {**planner_defaults(), **self.planner_params}
        self.decider = spec.build(values, self.seed, **extra)
        if self.sensing is not None and spec.learns:
            self.decider = SensedPlanner(self.decider, with_values(ApproachParams, values), settings["max_accel"])
        self.stale_ticks = values["stale_ticks"]  # a decision on an older model output is counted stale
        self.learns = spec.learns
        self.world_: World | None = None
        self.model_spec = spec.model_spec
        self.model = None
        if self.model_spec is not None:
            truth = {"scenario": self.scenario} if self.model_spec.truth else {}
            self.model = self.model_spec.build({**OFFLINE_MODEL_PARAMS, **self.model_params}, self.seed, **truth)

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

    def run(self) -> dict[str, Any]:
        """Play the episode; its outcome, timings and model quality (module docstring). One thread, as
        each node runs (numba's and the BLAS's)."""
        numba.set_num_threads(1)
        with threadpool_limits(1):
            return self._play()

    def _sensed(self, world: World, sensor: Sensor) -> WorldArrays | None:
        """The newest sensed snapshot of the frames that reach the attacker at this tick; without one, the last
        frame's tracks moved on to this tick's odometry (planned from, not learned from, as the planner node
        does); None before the first frame."""
        stamp = tick_stamp_ns(world.tick)
        now = stamp / 1e9
        sensing, perception = sensor
        perception.odometry(lambda: Odom(stamp, world.attacker_pos, world.attacker_vel * PX_S_PER_VELOCITY), now)
        if perception.goal is None:
            perception.goal_at(lambda: Goal(stamp, np.asarray(self.scenario.target, dtype=np.float64)), now)
        sensing.sense(stamp, world.attacker_pos, world.defender_pos, world.defender_vel * PX_S_PER_VELOCITY)
        newest = None
        for frame in sensing.arrived(stamp):
            snapshot = perception.sensed(frame, now)
            if snapshot is not None:
                newest = snapshot
                if self.model is not None:
                    self.model.observe(snapshot)
                self.decider.observe(snapshot)
        return newest if newest is not None else perception.moved_on()

    def _sensor(self) -> Sensor | None:
        """The sensing model and the attacker's perception of it (sensing mode), or None (exact states)."""
        if self.sensing is None:
            return None
        params = perception_params(self.sensing, self.scenario)
        return SensingModel(self.sensing, np.random.default_rng([self.seed, SENSING_STREAM])), Perception(params)

    def _play(self) -> dict[str, Any]:
        limit = round(self.time_limit_s * TICKS_PER_SECOND)
        world = reset(self.scenario, self.defenders, np.random.default_rng(self.seed))
        if self.learns:
            self.decider.warm_up()
            self.model.warm_up()  # as the model node does before its first state: no compile in the episode
        command, commands, outputs = np.zeros(2), deque(), deque()
        model: dict[str, Any] | None = None
        model_free, planner_free = 0.0, 0
        model_s, planner_s, published = [], [], []
        truth: dict[int, np.ndarray] = {}
        stale = 0
        sensor = self._sensor()
        state: WorldArrays | None = None
        planned: tuple[int, int] | None = None
        while world.outcome is None:
            while commands and commands[0][0] <= world.tick:
                command = commands.popleft()[1]
            world = self.world_ = step(world, command, self.scenario, limit)
            if self.model is not None and world.tick % TRUTH_EVERY == 0:
                truth[world.tick] = world.defender_pos
            if sensor is None:
                state = self._arrays(world)
                if self.model is not None:
                    self.model.observe(state)
                self.decider.observe(state)
            else:
                state = self._sensed(world, sensor) or state
            now = world.tick / TICKS_PER_SECOND
            model_free = max(model_free, now)
            while self.model is not None and model_free < now + 1.0 / TICKS_PER_SECOND:
                t0 = self.clock()
                message = self.model.update(self.clock)
                if message is None:  # nothing new to learn from until the next state
                    break
                spent = self.clock() - t0
                model_s.append(spent)
                model_free += self.charge(spent)
                outputs.append((math.ceil(model_free * TICKS_PER_SECOND), message))
                published.append(message)
            while outputs and outputs[0][0] <= world.tick:
                message = outputs.popleft()[1]
                model = self.model_spec.read(message)
            fresh = state is not None and (state.stamp_ns, state.tick) != planned
            if fresh and world.tick >= planner_free and world.tick >= self.observe_ticks:
                planned = (state.stamp_ns, state.tick)
                t0 = self.clock()
                accel = self.decider.plan(state, model, self.clock)
                spent = self.clock() - t0
                planner_s.append(spent)
                planner_free = world.tick + max(1, math.ceil(self.charge(spent) * TICKS_PER_SECOND))
                commands.append((planner_free - 1, np.asarray(accel, dtype=np.float64)))  # the next step's
                if model is not None and world.tick - model["tick"] > self.stale_ticks:
                    stale += 1
        return self._summary(world, model_s, planner_s, published, truth, stale)

    def _summary(self, world, model_s, planner_s, published, truth, stale) -> dict[str, Any]:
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
        if self.model is not None:
            out.update(self.model.quality(self.scenario, published, truth))
        return out
