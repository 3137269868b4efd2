"""HAS's forecast of the seen defenders over the next ticks, learned within the run: a defender goes on
as the swarm's members went before from the same place at the same velocity, in the same phase of the
swarm's patrol (the patrol's flow), and over the first few ticks as its own acceleration takes it.

The ellipse abstraction (paper 3.1) forecasts the swarm's spread, not its members, and the members' constant
velocity misplaces them by 20-30 px after half a second, where 6 px decide a capture. A patrolling swarm
passes the same places again and again (its waypoints are fixed), so where each member went from a similar
state is in the run's own history: a nearest-neighbour regression (a k-d tree over position and scaled
velocity, and the swarm's phase: the member's place relative to the swarm's centre, scaled by
``centre_scale``, and the swarm's mean velocity, :class:`scipy.spatial.cKDTree`) of the displacement over
each of the next ticks, on top of the member's own velocity decaying over ``velocity_ticks`` (what the
neighbours' mean cannot know: how this member differs from them). Over the first ticks, where a few pixels
decide a capture, the forecast hands over (weight exp(-k / ``blend_ticks``) at lookahead k) from the
member's own motion: its velocity and its acceleration over the last observed tick, the acceleration decaying
over ``accel_ticks`` (:func:`accelerate`). No boids rules, waypoints or parameters are learned; that is DSS.

The history is the last ``memory_ticks`` observed ticks (fewer for a swarm too large for
``history_pairs``); every ``refit_every`` ticks ``samples`` of its (tick, defender) pairs whose next
``ticks`` are all observed are drawn, their residuals (at every ``knot_ticks``-th tick, linear between)
gathered a share per tick over ``fit_ticks`` ticks, and the tree rebuilt on the last (the previous fit
serves meanwhile). Until the first fit, and for ticks beyond those it learned, the flow is constant
velocity (:func:`~attacker_planner.plan_cost.extrapolate`). Pure numpy and scipy, deterministic for a
seed. How close it comes: docs/evidence.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from attacker_planner.plan_cost import extrapolate


def accelerate(
    defender_pos: np.ndarray, defender_vel: np.ndarray, accel: np.ndarray, ticks: int, accel_ticks: float
) -> np.ndarray:
    """Defenders (N, 2) moved on for ticks 1..``ticks`` with their acceleration ``accel`` (N, 2, velocity per
    tick) decaying over ``accel_ticks``: (ticks, N, 2); with ``accel`` 0, :func:`extrapolate`."""
    gain = accel_ticks * -np.expm1(-np.arange(1, ticks + 1) / accel_ticks)  # velocity gained by tick j, per a
    return extrapolate(defender_pos, defender_vel, ticks) + 2.0 * np.cumsum(gain)[:, None, None] * accel[None]


def phase(defender_pos: np.ndarray, defender_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The swarm's phase in its patrol: its centre and mean velocity, (2,) each."""
    return defender_pos.mean(axis=0), defender_vel.mean(axis=0)


@dataclass
class _Fit:
    """A refit in progress: the drawn samples, their features and the residuals computed so far."""

    start: np.ndarray
    member: np.ndarray
    features: np.ndarray
    residual: np.ndarray
    done: int = 0


@dataclass
class PatrolFlow:
    """The learned member forecast, (world, ticks) -> (ticks, N, 2), fed every state by :meth:`observe`."""

    ticks: int = 60
    memory_ticks: int = 1800
    history_pairs: int = 432_000
    """the most (tick, defender) pairs kept (14 MB): fewer ticks for a larger swarm, none below a whole window"""
    samples: int = 20_000
    refit_every: int = 60
    fit_ticks: int = 10
    """ticks over which one refit's residuals are gathered (a share each tick; the tree is built on the last)."""
    knot_ticks: int = 5
    neighbours: int = 16
    velocity_scale: float = 40.0
    """px of position that count as much as 1 px/half-step of velocity in the nearest-neighbour distance."""
    velocity_ticks: float = 30.0
    centre_scale: float = 0.5
    """weight of a px of the member's place relative to the swarm's centre against a px of its position."""
    accel_ticks: float = 10.0
    blend_ticks: float = 15.0
    gap_ticks: int = 3
    """the most ticks between two observed states over which a member's acceleration is measured."""
    seed: int = 0
    rng: np.random.Generator = field(init=False)
    _pos: np.ndarray | None = field(init=False, default=None)
    _vel: np.ndarray | None = field(init=False, default=None)
    _tick: np.ndarray = field(init=False)
    _centre: np.ndarray = field(init=False)
    _mean_vel: np.ndarray = field(init=False)
    _accel: np.ndarray | None = field(init=False, default=None)
    _last: tuple[int, np.ndarray] | None = field(init=False, default=None)
    _tree: cKDTree | None = field(init=False, default=None)
    _residual: np.ndarray | None = field(init=False, default=None)
    _fit: _Fit | None = field(init=False, default=None)
    _begun_at: int | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self._span = 0
        self._tick = np.zeros(0, dtype=np.int64)
        self._centre = self._mean_vel = np.zeros((0, 2))
        steps = np.arange(1, self.ticks + 1, dtype=np.float64)
        # ticks of the member's own velocity kept after k ticks: tau (1 - exp(-k / tau))
        self._kept = self.velocity_ticks * (1.0 - np.exp(-steps / self.velocity_ticks))
        # the residual is learned at every knot_ticks-th tick and interpolated linearly between (0 at tick 0)
        self._knots = np.unique(np.append(np.arange(self.knot_ticks, self.ticks + 1, self.knot_ticks), self.ticks))
        self._between = np.stack(
            [
                np.interp(steps, np.append(0, self._knots), np.eye(len(self._knots) + 1)[j])
                for j in range(1, len(self._knots) + 1)
            ],
            axis=1,
        )

    @property
    def fitted(self) -> bool:
        """Whether the forecast is learned yet (before, it is constant velocity)."""
        return self._tree is not None

    def observe(self, tick: int, defender_pos: np.ndarray, defender_vel: np.ndarray) -> None:
        """One observed state (positions member-major, so a sample's next ticks are contiguous); a different
        swarm size starts the history afresh."""
        n = len(defender_pos)
        self._measure_accel(tick, defender_vel)
        if self._pos is None or self._pos.shape[0] != n:
            span = min(self.memory_ticks, self.history_pairs // max(n, 1))
            self._span = span if n and span > self.ticks + self.fit_ticks else 0
            self._pos = np.zeros((n, self._span, 2))
            self._vel = np.zeros((n, self._span, 2))
            self._centre, self._mean_vel = np.zeros((self._span, 2)), np.zeros((self._span, 2))
            self._tick = np.full(self._span, -1, dtype=np.int64)
            self._tree, self._fit, self._begun_at = None, None, None
        if not self._span:  # too large a swarm to keep a window of: its own motion only
            return
        slot = tick % self._span
        self._pos[:, slot], self._vel[:, slot], self._tick[slot] = defender_pos, defender_vel, tick
        self._centre[slot], self._mean_vel[slot] = phase(defender_pos, defender_vel)
        if self._fit is not None:
            self._advance()
        elif self._begun_at is None or tick - self._begun_at >= self.refit_every:
            self._begin(tick)

    def _measure_accel(self, tick: int, defender_vel: np.ndarray) -> None:
        """Each member's acceleration (velocity per tick) since the last observed state, if that is at most
        ``gap_ticks`` old and of the same swarm; otherwise none (0)."""
        last, self._last = self._last, (tick, np.array(defender_vel, dtype=np.float64))
        gap = tick - last[0] if last is not None else 0
        if last is not None and 0 < gap <= self.gap_ticks and last[1].shape == defender_vel.shape:
            self._accel = (defender_vel - last[1]) / gap
        else:
            self._accel = np.zeros_like(self._last[1])

    def _features(self, pos: np.ndarray, vel: np.ndarray, centre: np.ndarray, mean_vel: np.ndarray) -> np.ndarray:
        """The k-d tree's coordinates of members (N, 2) in a swarm of ``centre`` and ``mean_vel`` (2,) or (N, 2)."""
        return np.concatenate(
            [
                pos,
                self.velocity_scale * vel,
                self.centre_scale * (pos - centre),
                self.velocity_scale * np.broadcast_to(mean_vel, pos.shape),
            ],
            axis=1,
        )

    def _begin(self, now: int) -> None:
        """Draw (tick, defender) samples whose next ``ticks`` ticks are all in the history and stay there
        while the residuals are gathered."""
        first = max(0, now - self._span + 1 + self.fit_ticks)
        if now - self.ticks < first:
            return
        ticks = np.arange(first, now + 1)
        seen = np.concatenate([[0], np.cumsum(self._tick[ticks % self._span] == ticks)])
        whole = ticks[: len(ticks) - self.ticks][seen[self.ticks + 1 :] - seen[: -self.ticks - 1] == self.ticks + 1]
        if not len(whole):
            return
        start = self.rng.choice(whole, self.samples)
        member = self.rng.integers(0, self._pos.shape[0], self.samples)
        slot = start % self._span
        row = member * self._span + slot
        features = self._features(
            self._rows(self._pos, row), self._rows(self._vel, row), self._centre[slot], self._mean_vel[slot]
        )
        residual = np.empty((self.samples, len(self._knots), 2), dtype=np.float32)
        self._fit, self._begun_at = _Fit(start, member, features, residual), now

    @staticmethod
    def _rows(history: np.ndarray, row: np.ndarray) -> np.ndarray:
        """Entries (member, slot) of a history (N, span, 2) by flat index member * span + slot, any shape:
        a take on the (N * span, 2) view, several times faster than indexing two axes with arrays."""
        return np.take(history.reshape(-1, 2), row, axis=0)

    def _advance(self) -> None:
        """Gather the next share of the residuals: the displacement at each knot less the member's kept
        velocity; after the last share, build the tree and put the fit in use."""
        fit = self._fit
        share = -(-len(fit.start) // self.fit_ticks)
        rows = slice(fit.done, fit.done + share)
        start, member = fit.start[rows], fit.member[rows]
        base = member * self._span
        row = base + start % self._span
        ahead = base[:, None] + (start[:, None] + self._knots[None]) % self._span
        here, vel = self._rows(self._pos, row), self._rows(self._vel, row)
        kept = self._kept[self._knots - 1]
        fit.residual[rows] = self._rows(self._pos, ahead) - here[:, None] - 2.0 * kept[None, :, None] * vel[:, None]
        fit.done += share
        if fit.done >= len(fit.start):
            self._tree = cKDTree(fit.features, balanced_tree=False, compact_nodes=False)
            self._residual, self._fit = fit.residual, None

    def __call__(self, world: Any, ticks: int) -> np.ndarray:
        """The seen defenders of ``world`` over the next ``ticks`` ticks: (ticks, N, 2)."""
        forecast = self._flow(world, ticks)
        if self._accel is None or self._accel.shape != world.defender_vel.shape:
            return forecast
        own = accelerate(world.defender_pos, world.defender_vel, self._accel, ticks, self.accel_ticks)
        handover = np.exp(-np.arange(1, ticks + 1) / self.blend_ticks)[:, None, None]
        return forecast + handover * (own - forecast)

    def _flow(self, world: Any, ticks: int) -> np.ndarray:
        """The patrol's flow of the seen defenders (constant velocity before the first fit and beyond it)."""
        forecast = extrapolate(world.defender_pos, world.defender_vel, ticks)
        if self._tree is None or len(world.defender_pos) != self._pos.shape[0] or not len(world.defender_pos):
            return forecast
        learned = min(ticks, self.ticks)
        query = self._features(world.defender_pos, world.defender_vel, *phase(world.defender_pos, world.defender_vel))
        _, nearest = self._tree.query(query, self.neighbours)
        at_knots = self._residual[nearest].mean(axis=1)  # (N, knots, 2)
        residual = (self._between[:learned] @ at_knots.transpose(1, 0, 2).reshape(len(self._knots), -1)).reshape(
            learned, -1, 2
        )
        kept = 2.0 * self._kept[:learned, None, None] * world.defender_vel[None]
        forecast[:learned] = world.defender_pos[None] + kept + residual
        return forecast
