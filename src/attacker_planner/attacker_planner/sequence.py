"""The sequence planner (planners ``*_cem``): plans that can wait, weave and time their way through the swarm
(beyond the paper's constant-action Monte Carlo, section 3.3, which stays as ``has``, ``dss1`` and ``dss3``).

A plan is K velocity commands held for the segments of ``durations`` (short first, longer later), tracked
with the attacker's real kinematics (:mod:`attacker_planner.tracking`): a zero command brakes and holds a
loiter point. Each cycle is an anytime cross-entropy search:

1. the first round samples around the previous cycle's best plan shifted by the ticks that passed (warm
   start), plus fixed families: full speed to the target, holding, waiting 1..K segments then going, and
   full speed at ±30°, ±60°, ±90° off the target bearing and away from it, and going round to the target
   from another side (``detour_angles``);
2. every round scores its candidates (:mod:`attacker_planner.plan_cost`: time to target plus the price of the
   expected captures, one near pass of ``encounter_ticks`` ticks counting as one encounter, the risk
   discounted by ``discount`` per tick of lookahead, or with ``departure_px`` per tick of approach: from the
   first tick the plan is that many px nearer the target, so that holding first does not make a dash's
   risk cheaper), refits a Gaussian to the best ``elite`` and samples the next round from it;
3. rounds stop at ``budget_s`` on the injected clock (or ``max_rounds``), and a round draws only as many
   samples as the budget still affords (at least ``elite``; at 1000 defenders the forecast and its grids take
   half the budget before the first round, docs/scaling.md); the best plan so far is always there;
   a plan that does not reach the target within the horizon still has to get there later: once the openings
   (plans that reach the target) of at least ``patience_ticks``/2 have been seen, it also costs what waiting
   for an opening has cost in this run (:meth:`SequencePlanner.later_cost`, optimal stopping on the openings
   of the last ``patience_ticks``: the cheapest rule "go at the first opening at most θ" over the thresholds
   θ, priced as the ticks waited plus the opening's own cost beyond the optimistic time to go), so the
   attacker waits for a gap that is worth its wait, not for one that never comes (both models);
4. when the hazard can re-score (DSS's interaction-aware forecast), the best candidates that come near the swarm are
   re-scored on a swarm that sees the attacker on their own path (the defenders of its neighbourhood,
   :meth:`~attacker_planner.plan_cost.DefenderHazard.neighbourhood`), best first: the first always, over as many of
   its ticks as the budget still affords at the measured cost of a simulated defender-tick (at least
   ``min_rescore_ticks`` where they end before ``deadline_s``), so that the cycle ends within its budget and the
   command reaches the simulator before its next tick; another only if all of its ticks fit. Near candidates that
   were not re-scored cannot be chosen while a checked one exists.

Deterministic for a seeded generator and a fixed number of rounds; no clock is read unless one is given.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from attacker_planner.plan_cost import TOP_SPEED, departure, expected_captures, time_to_go
from attacker_planner.tracking import segment_ends, track_commands


class Hazard(Protocol):
    """What a plan's capture risk is read from (:mod:`attacker_planner.plan_cost`): DSS's
    :class:`~attacker_planner.plan_cost.DefenderHazard` and HAS's :class:`~attacker_planner.plan_cost.EllipseHazard`."""

    def __call__(self, paths: np.ndarray) -> np.ndarray:
        """Per-tick capture intensity (H, k) of k paths (H, k, 2)."""

    def clearance(self, paths: np.ndarray) -> np.ndarray | None:
        """The paths' clearance (T, k) to the swarm it forecasts, px; None where it has none."""

    def interacting(self) -> np.ndarray:
        """Which rollouts of the last call are to be re-scored (k bools; none for a hazard that cannot)."""

    def rescore_ticks(self, ticks: int, until: int | None = None) -> int:
        """How many first ticks of a rollout of ``ticks`` a re-scoring simulates."""

    def neighbourhood(self, path: np.ndarray, ticks: int) -> np.ndarray:
        """The defenders (indices of the state's) a re-scoring of the first ``ticks`` of ``path`` (H, 2)
        simulates."""

    def rescore(
        self,
        path: np.ndarray,
        accels: np.ndarray,
        members: np.ndarray,
        until: int | None = None,
        most: int | None = None,
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """(hazard, clearance, ticks simulated) of a rollout re-scored on a swarm that sees the attacker."""


def smoothed(average: float, sample: float, rate: float = 0.2) -> float:
    """A measured cost's moving average moved ``rate`` of the way to ``sample`` (the sample itself while
    there is none, ``average`` <= 0)."""
    return sample if average <= 0.0 else average + rate * (sample - average)


class Candidate(NamedTuple):
    """One scored plan of the search's pool: its cost, segment commands, path and accelerations, reach tick,
    expected captures, departure tick (:func:`~attacker_planner.plan_cost.departure`, 0 without
    ``departure_px``) and whether it comes near the swarm (to be re-scored)."""

    cost: float
    commands: np.ndarray
    path: np.ndarray
    accels: np.ndarray
    reach: int
    captures: float
    start: int
    near: bool


@dataclass(frozen=True)
class SequencePlan:
    """The chosen plan: its first acceleration, per-tick commands and path, and what the cost predicted."""

    action: np.ndarray
    cost: float
    commands: np.ndarray
    path: np.ndarray
    ticks_to_target: int | None
    capture_probability: float
    clearance: float
    candidates: int
    rounds: int
    rescored: int


@dataclass
class SequencePlanner:
    """Anytime cross-entropy search over piecewise-constant velocity commands (module docstring)."""

    rng: np.random.Generator
    durations: tuple[int, ...] = (6, 6, 12, 12, 24, 36, 48, 96)
    samples: int = 48
    elite: int = 6
    max_rounds: int = 8
    budget_s: float = 0.012
    max_accel: float = 0.1
    drive_speed: float = 1.0
    init_std: float = 0.35
    min_std: float = 0.03
    failure_cost: float = 3000.0
    discount: float = 0.995
    reach_margin: float = 2.0
    patience_ticks: int = 900
    patience_levels: int = 16
    risk_slope: float = 0.05
    encounter_ticks: float = 10.0
    detour_angles: tuple[float, ...] = (45.0, -45.0, 90.0, -90.0, 135.0, -135.0)
    departure_px: float | None = None
    min_rescore_ticks: int = 30
    deadline_s: float = 0.014
    """Where a cycle must end whatever its budget (before the simulator's next tick, 16.7 ms, with room for
    the command's publication): the re-scoring's floor gives way to it."""
    best_: np.ndarray | None = field(default=None, init=False)
    best_tick_: int = field(default=-1, init=False)
    openings_: deque = field(default_factory=deque, init=False)
    rescore_tick_s_: float = field(default=0.0, init=False)
    """Measured seconds per simulated defender-tick of the re-scoring (moving average)."""
    rescore_defenders_: int = field(default=1, init=False)
    """Defenders the last re-scoring simulated (what the next is expected to)."""
    candidate_s_: float = field(default=0.0, init=False)
    """Measured seconds of scoring one candidate (moving average)."""

    def __post_init__(self) -> None:
        self.ends_ = segment_ends(self.durations)
        self.starts_ = np.concatenate([[0], self.ends_[:-1]])

    @property
    def horizon(self) -> int:
        return int(self.ends_[-1])

    @property
    def speed(self) -> float:
        return self.drive_speed + self.max_accel

    def _clip(self, commands: np.ndarray) -> np.ndarray:
        norm = np.linalg.norm(commands, axis=-1, keepdims=True)
        return commands * np.minimum(1.0, self.speed / np.maximum(norm, 1e-12))

    def _heading(self, angle: float) -> np.ndarray:
        return self.speed * np.array([math.cos(angle), math.sin(angle)])

    def _families(self, pos: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Fixed candidates (F, K, 2): go, hold, wait k segments then go, go at angles off the bearing, and
        go round: head for a point half the distance out from the target at ``detour_angles`` off the side
        the attacker is on, for the segments whose end is nearest its arrival there, then for the target
        from where that leg ends (both at :data:`TOP_SPEED`), so that a way in from another side of the
        swarm is a starting point of the search, not only of its noise."""
        k = len(self.durations)
        to_target = target - pos
        bearing = math.atan2(to_target[1], to_target[0])
        go = self._heading(bearing)
        plans = [np.tile(go, (k, 1)), np.zeros((k, 2))]
        for wait in range(1, k):
            plan = np.tile(go, (k, 1))
            plan[:wait] = 0.0
            plans.append(plan)
        for off in (30, -30, 60, -60, 90, -90, 180):
            plans.append(np.tile(self._heading(bearing + math.radians(off)), (k, 1)))
        radius = 0.5 * float(np.linalg.norm(to_target))
        for off in self.detour_angles:
            side = bearing + math.pi + math.radians(off)
            via = target + radius * np.array([math.cos(side), math.sin(side)]) - pos
            segments = int(np.argmin(np.abs(self.ends_ - np.linalg.norm(via) / TOP_SPEED))) + 1
            leg = math.atan2(via[1], via[0])
            turn = target - pos - TOP_SPEED * self.ends_[segments - 1] * np.array([math.cos(leg), math.sin(leg)])
            plan = np.tile(self._heading(math.atan2(turn[1], turn[0])), (k, 1))
            plan[:segments] = self._heading(leg)
            plans.append(plan)
        return np.array(plans)

    def _warm(self, tick: int) -> np.ndarray | None:
        """The previous best plan's per-tick commands shifted by the ticks that passed, per segment."""
        if self.best_ is None or tick < self.best_tick_:
            return None
        shift = tick - self.best_tick_
        if shift >= len(self.best_):
            return None
        per_tick = np.concatenate([self.best_[shift:], np.repeat(self.best_[-1:], shift, axis=0)])
        return per_tick[self.starts_]

    def later(self, tick: int) -> float:
        """Ticks a plan that has not reached the target still costs beyond its own risk and optimistic time to
        go: :meth:`later_cost` once openings of ``patience_ticks``/2 have been seen, else nothing."""
        while self.openings_ and tick - self.openings_[0][0] > self.patience_ticks:
            self.openings_.popleft()
        if not self.openings_ or tick - self.openings_[0][0] < self.patience_ticks // 2:
            return 0.0
        return self.later_cost()

    def later_cost(self) -> float:
        """Ticks a plan that has not reached the target still costs beyond its optimistic time to go.

        Optimal stopping on this run's openings: each plan cycle of the last ``patience_ticks`` recorded its
        cheapest reaching plan's excess e_j (cost minus the optimistic time to go). For a threshold θ (one of
        ``patience_levels`` quantiles of e) the rule "go at the first opening with e <= θ" costs, from a start
        s, the ticks to that opening plus its e; the window is read as repeating, so every start has one. The
        cheapest rule's mean over the starts is the price.
        """
        ticks, excess = np.array(self.openings_, float).T
        n, span = len(ticks), ticks[-1] - ticks[0] + 1.0
        thresholds = np.quantile(excess, np.linspace(0.0, 1.0, self.patience_levels))
        index = np.arange(2 * n)
        go = np.tile(excess, 2)[None, :] <= thresholds[:, None]
        first = np.minimum.accumulate(np.where(go, index, 2 * n)[:, ::-1], axis=1)[:, ::-1][:, :n]
        when = np.concatenate([ticks, ticks + span])
        value = when[first] - ticks[None, :] + excess[first % n]
        return float(value.mean(axis=1).min())

    def _score(self, commands, pos, vel, target, reach_radius, hazard: Hazard, later: float):
        paths, accels = track_commands(pos, vel, commands, self.ends_, self.drive_speed, self.max_accel)
        ticks, reach = time_to_go(paths, target, reach_radius)
        h = hazard(paths)
        if self.departure_px is None:
            start = np.zeros(len(reach), np.int64)  # γ's lookahead from the first tick
        else:
            start = departure(paths, target, float(np.linalg.norm(target - pos)), self.departure_px)
        captures = expected_captures(h, reach, self.discount, self.encounter_ticks, start)
        waits = reach >= paths.shape[0]  # not there yet: the usual price of waiting
        cost = ticks + self.risk_cost(captures) + np.where(waits, later, 0.0)
        return cost, paths, accels, reach, captures, start

    def risk_cost(self, captures: np.ndarray | float) -> np.ndarray | float:
        """Ticks that E expected captures cost: failure_cost·P(caught), plus a small share per capture so
        that plans stay ranked where P saturates."""
        return self.failure_cost * (-np.expm1(-captures) + self.risk_slope * captures)

    def plan(
        self,
        tick: int,
        attacker_pos: np.ndarray,
        attacker_vel: np.ndarray,
        target: np.ndarray,
        target_radius: float,
        hazard: Hazard,
        clock: Callable[[], float] | None = None,
        started: float | None = None,
    ) -> SequencePlan:
        """The best plan from the attacker's state at ``tick`` against ``hazard`` (see the module docstring);
        the budget counts from ``started`` on ``clock`` (the cycle's start, when the forecast came first)."""
        if started is None:
            started = clock() if clock is not None else 0.0
        pos, vel = np.asarray(attacker_pos, float), np.asarray(attacker_vel, float)
        target = np.asarray(target, float)
        reach_radius = max(target_radius - self.reach_margin, 0.5 * target_radius)
        to_target = target - pos
        fixed = self._families(pos, target)
        warm = self._warm(tick)
        mean = warm if warm is not None else fixed[0]
        std = np.full_like(mean, self.init_std)
        pool: list[Candidate] = []
        rounds = 0
        later = self.later(tick)
        opening = math.inf
        scored = 0
        while True:
            seeds = [mean[None]] if rounds else [fixed, *(() if warm is None else (warm[None],))]
            if pool:
                seeds.append(pool[0].commands[None])
            seeded = sum(len(seed) for seed in seeds)
            noise = self.rng.standard_normal((self._affordable(clock, started, seeded), *mean.shape))
            drawn = self._clip(mean + std * noise)
            commands = np.ascontiguousarray(np.concatenate([*seeds, drawn]))
            t0 = clock() if clock is not None else 0.0
            cost, paths, accels, reach, captures, start = self._score(
                commands, pos, vel, target, reach_radius, hazard, later
            )
            if clock is not None:
                self.candidate_s_ = smoothed(self.candidate_s_, (clock() - t0) / len(commands))
            scored += len(commands)
            reaching = reach < self.horizon
            if reaching.any():
                excess = float(cost[reaching].min()) - float(np.linalg.norm(to_target)) / TOP_SPEED
                opening = min(opening, excess)
            near = hazard.interacting()
            if len(near) == 0:
                near = np.zeros(len(cost), bool)
            for i in np.argsort(cost)[: self.elite]:
                row = (cost[i], commands[i], paths[:, i], accels[:, i], reach[i], captures[i], start[i], near[i])
                pool.append(Candidate(*row))
            pool.sort(key=lambda item: item.cost)
            del pool[2 * self.elite :]
            rounds += 1
            elite = np.array([item.commands for item in pool[: self.elite]])
            mean = elite.mean(axis=0)
            std = np.maximum(elite.std(axis=0), self.min_std)
            # leave room for re-scoring the best near candidate on the interaction-aware forecast
            any_near = any(item.near for item in pool)  # only a hazard that re-scores marks candidates near
            reserve = self._rescore_s(hazard.rescore_ticks(self.horizon)) if any_near else 0.0
            if rounds >= self.max_rounds or (clock is not None and clock() - started + reserve >= self.budget_s):
                break
        chosen, rescored = self._rescore(pool, hazard, clock, started)
        if math.isfinite(opening):
            self.openings_.append((tick, opening))
        cost_, commands, path, accels, reach, captures, _, _ = chosen
        per_tick = np.repeat(commands, self.durations, axis=0)
        self.best_, self.best_tick_ = per_tick, tick
        return SequencePlan(
            action=accels[0].copy(),
            cost=float(cost_),
            commands=per_tick,
            path=path,
            ticks_to_target=int(reach) + 1 if reach < self.horizon else None,
            capture_probability=float(-np.expm1(-captures)),
            clearance=self._clearance_of(path, reach, hazard),
            candidates=scored,
            rounds=rounds,
            rescored=rescored,
        )

    def _rescore_s(self, ticks: int) -> float:
        """Expected seconds of re-scoring ``ticks`` ticks of the neighbourhood the last one simulated."""
        return self.rescore_tick_s_ * self.rescore_defenders_ * ticks

    def _left(self, clock: Callable[[], float], started: float, until_s: float | None = None) -> float:
        """Ticks of re-scoring that still fit before ``until_s`` (the budget) at the last neighbourhood's size."""
        return ((self.budget_s if until_s is None else until_s) - (clock() - started)) / self._rescore_s(1)

    def _affordable_ticks(self, clock: Callable[[], float], started: float) -> int:
        """Ticks the first re-scoring simulates: what the budget still affords, at least ``min_rescore_ticks``
        but never past ``deadline_s`` (at least one)."""
        floor = min(self.min_rescore_ticks, int(self._left(clock, started, self.deadline_s)))
        return max(1, floor, int(self._left(clock, started)))

    def _affordable(self, clock: Callable[[], float] | None, started: float, seeded: int) -> int:
        """Samples a round draws beside its ``seeded`` fixed and carried candidates: ``samples``, or with a
        clock as many as the budget still affords at the measured cost of a candidate once the floor of the
        re-scoring (``min_rescore_ticks`` at the measured cost of a tick) is set aside, at least ``elite``
        (module docstring, item 3)."""
        if clock is None or self.candidate_s_ <= 0.0:
            return self.samples
        left = self.budget_s - (clock() - started) - self._rescore_s(self.min_rescore_ticks)
        return int(np.clip(left / self.candidate_s_ - seeded, self.elite, self.samples))

    def _rescore(self, pool, hazard, clock, started):
        """Re-score the best near candidates on the interaction-aware forecast, best first, within the budget
        (the module docstring, item 4)."""
        if not any(item.near for item in pool):
            return pool[0], 0
        checked, rescored = [], 0
        for item in pool:
            if not item.near:
                checked.append(item)
                continue
            until = int(item.reach) + 1  # the ticks it counts
            timed = clock is not None and self.rescore_tick_s_ > 0.0
            if rescored and timed and self._left(clock, started) < hazard.rescore_ticks(len(item.path), until):
                continue  # another one would end past the budget (at the last neighbourhood's size)
            t0 = clock() if clock is not None else 0.0
            ticks = hazard.rescore_ticks(len(item.path), until)
            if timed:
                ticks = min(ticks, self._affordable_ticks(clock, started))
            members = hazard.neighbourhood(item.path, ticks)
            self.rescore_defenders_ = max(len(members), 1)
            if timed:  # the same at the size of this neighbourhood
                ticks = min(ticks, self._affordable_ticks(clock, started))
            h, _, simulated = hazard.rescore(item.path, item.accels, members, until, ticks)
            if clock is not None:
                per = (clock() - t0) / (simulated * self.rescore_defenders_)
                self.rescore_tick_s_ = smoothed(self.rescore_tick_s_, per)
            start, reach = np.array([item.start]), np.array([item.reach])
            captures = expected_captures(h[:, None], reach, self.discount, self.encounter_ticks, start)[0]
            ticks = item.cost - self.risk_cost(item.captures)  # its time to go, with the ticks of waiting if it waits
            checked.append(item._replace(cost=ticks + self.risk_cost(captures), captures=captures))
            rescored += 1
        return min(checked, key=lambda item: item.cost), rescored

    def _clearance_of(self, path, reach, hazard) -> float:
        """The chosen path's smallest clearance to the model's swarm before it reaches the target (px)."""
        c = hazard.clearance(path[:, None])
        return float(c[: int(reach) + 1].min()) if c is not None and len(c) else math.inf
