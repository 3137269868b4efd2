"""Waypoint inference: the swarm's true waypoints and current index, read off two consecutive observed states
by inverting the drive half-step. This is our addition to DSS (paper section 3.2.2 learns W~ from the
centroid instead, whose points, as the paper says in 4.2.1, "are not close to the true waypoints").

DSS assumes the swarm runs a known algorithm with unknown parameters and waypoints (paper section 3.2). In
that algorithm (ARCHITECTURE.md section 5) a tick moves every defender twice: the flocking half-step
``v1 = limit(v0 + a, max_speed); x1 = x0 + v1``, then the drive half-step
``v2 = limit(v1, drive_speed) + m_w * unit(w - x1); x2 = x1 + v2``, towards the shared current waypoint w.
From the observed x0 (tick t-1) and x2, v2 (tick t) alone, whatever the flocking did: ``x1 = x2 - v2``,
``v1 = x1 - x0``, and ``v2 - limit(v1, drive_speed)`` points from x1 at w. Every defender gives one such ray;
w is their least-squares intersection. No boids parameter enters, so this does not depend on the learned
estimates. On exact observations (the simulator publishes float64 states) the intersection is the true
waypoint to about 1e-10 px. Rays that do not meet (noisy observations, or a swarm that does not steer this
way) are rejected by their residual, and DSS then keeps to W~. The force is tiny (m_w = 0.04 px/tick), so
this needs nearly exact observations: 3e-5 px of noise still gives the true waypoints, 2e-4 px none. Sensed
states (ARCHITECTURE.md section 11) with identities are matched by id, so an exact tracking sensor (the
``perfect`` profile) gives the same waypoints as the simulator's states; noisy ones are rejected.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np


def steering_rays(
    prev_pos: np.ndarray, pos: np.ndarray, vel: np.ndarray, drive_speed: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """(origins, unit directions), each (N, 2): where each defender was after the flocking half-step of the
    tick from ``prev_pos`` to ``pos`` (velocities ``vel`` after it), and the direction of its waypoint force
    (a zero vector where there was none)."""
    origins = pos - vel
    flocking_vel = origins - prev_pos
    speed = np.linalg.norm(flocking_vel, axis=1, keepdims=True)
    saturated = np.where(
        speed > drive_speed, flocking_vel * (drive_speed / np.where(speed > 0, speed, 1.0)), flocking_vel
    )
    force = vel - saturated
    norm = np.linalg.norm(force, axis=1, keepdims=True)
    return origins, np.where(norm > 0, force / np.where(norm > 0, norm, 1.0), 0.0)


def ray_intersection(origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The point nearest to all the lines (least squares over their perpendicular distances) and the RMS of
    those distances; None when the lines do not fix a point (fewer than two, or all parallel)."""
    used = np.any(directions != 0, axis=1)
    o, u = origins[used], directions[used]
    if len(o) < 2:
        return None
    projectors = np.eye(2)[None] - u[:, :, None] * u[:, None, :]  # onto each line's normal
    a = projectors.sum(axis=0)
    if np.linalg.cond(a) > 1e8:
        return None
    point = np.linalg.solve(a, np.einsum("nij,nj->i", projectors, o))
    residual = np.einsum("nij,nj->ni", projectors, point - o)
    return point, float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))


def matched_defenders(
    prev_pos: np.ndarray, prev_ids: np.ndarray | None, pos: np.ndarray, ids: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray] | None:
    """Indices into two states of the same defenders: matched by id (None when fewer than two match), or every
    one in order without ids (None when the states differ in size)."""
    if ids is None or prev_ids is None:
        if ids is not None or prev_ids is not None or len(pos) != len(prev_pos):
            return None
        index = np.arange(len(pos))
        return index, index
    _, before, now = np.intersect1d(prev_ids, ids, assume_unique=True, return_indices=True)
    return (before, now) if len(now) >= 2 else None


@dataclass
class WaypointTracker:
    """Builds the cyclic waypoint list, and the index the swarm steers to at every tick, from consecutive
    observed states.

    Each revealed point either matches (within ``match_px``) the current waypoint, or, once the list is
    complete, the next one; or it is unexpected. An unexpected point is acted on only when ``confirm_ticks``
    consecutive ticks agree on it (a tick before that reveals no index): in the first lap it is appended as
    a new waypoint, or, when it is the first waypoint again, completes and freezes the list; in a complete
    list it means the route changed, and the tracker starts a new list. Estimates of a waypoint are averaged
    until the list is complete. ``waypoint_radius`` is the known rule by which the swarm's index advances
    (a defender within it of the current waypoint), used to tell the index of the newest state before the
    tick that reveals it.
    """

    drive_speed: float = 1.0
    waypoint_radius: float = 5.0
    match_px: float = 1.0
    max_residual_px: float = 0.5
    confirm_ticks: int = 2
    remembered_ticks: int = 240
    sums_: list[np.ndarray] = field(default_factory=list)
    counts_: list[int] = field(default_factory=list)
    complete_: bool = False
    index_: int = -1
    rejected_: int = 0
    restarts_: int = 0
    previous_: tuple[int, np.ndarray, np.ndarray | None] | None = None
    unexpected_: list[np.ndarray] = field(default_factory=list)
    history_: deque = field(init=False)

    def __post_init__(self) -> None:
        self.history_ = deque(maxlen=self.remembered_ticks)

    @property
    def waypoints(self) -> np.ndarray:
        """(K, 2) the waypoints found so far, in the order the swarm visits them."""
        return np.array([s / c for s, c in zip(self.sums_, self.counts_, strict=True)]).reshape(-1, 2)

    def observe(self, tick: int, positions: np.ndarray, velocities: np.ndarray, ids: np.ndarray | None = None) -> None:
        """Take the state observed at ``tick`` (with the defenders' track ``ids`` when sensed); a state that
        follows the previous one by exactly one tick reveals the waypoint steered to in between, from the
        defenders in both (all of them, in the same order, without ids)."""
        previous, self.previous_ = self.previous_, (tick, positions, ids)
        if previous is None:
            return
        found = None
        pairs = matched_defenders(previous[1], previous[2], positions, ids) if previous[0] == tick - 1 else None
        if pairs is not None:
            before, now = pairs
            rays = steering_rays(previous[1][before], positions[now], velocities[now], self.drive_speed)
            found = ray_intersection(*rays)
            if found is None or found[1] > self.max_residual_px:
                self.rejected_ += 1
                found = None
        if found is None:  # a gap: a waypoint may have gone unseen
            self.unexpected_ = []
            if not self.complete_:
                self._start_over()
            return
        if self._place(found[0]):
            self.history_.append((tick - 1, self.index_))

    def _matches(self, point: np.ndarray, waypoint: np.ndarray) -> bool:
        return bool(np.hypot(*(point - waypoint)) <= self.match_px)

    def _place(self, point: np.ndarray) -> bool:
        """Place one revealed point; whether it revealed the index."""
        waypoints = self.waypoints
        if self.index_ >= 0 and self._matches(point, waypoints[self.index_]):
            self.unexpected_ = []
            if not self.complete_:
                self.sums_[self.index_] = self.sums_[self.index_] + point
                self.counts_[self.index_] += 1
            return True
        if self.complete_ and self._matches(point, waypoints[(self.index_ + 1) % len(waypoints)]):
            self.unexpected_ = []
            self.index_ = (self.index_ + 1) % len(waypoints)
            return True
        if self.unexpected_ and not self._matches(point, np.mean(self.unexpected_, axis=0)):
            self.unexpected_ = []
        self.unexpected_.append(point)
        if len(self.unexpected_) < self.confirm_ticks:
            return False
        confirmed, self.unexpected_ = np.mean(self.unexpected_, axis=0), []
        if self.complete_:
            self.restarts_ += 1
            self._start_over()
        elif len(waypoints) > 1 and self._matches(confirmed, waypoints[0]):
            self.complete_, self.index_ = True, 0
            return True
        self.sums_.append(confirmed * self.confirm_ticks)
        self.counts_.append(self.confirm_ticks)
        self.index_ = len(self.sums_) - 1
        return True

    def _start_over(self) -> None:
        self.sums_, self.counts_, self.complete_, self.index_ = [], [], False, -1
        self.history_.clear()

    def index_at(self, tick: int) -> int | None:
        """The index the swarm steered to from its state at ``tick`` (None when not seen or not complete)."""
        if not self.complete_:
            return None
        return next((index for t, index in reversed(self.history_) if t == tick), None)

    def current(self, positions: np.ndarray) -> int | None:
        """The index the swarm steers to from its newest state (defenders at ``positions``): the last revealed
        index, advanced when a defender is within ``waypoint_radius`` of that waypoint (None when not
        complete). That is exact when the newest state follows the last revealed one."""
        if not self.complete_ or not self.history_:
            return None
        index = self.history_[-1][1]
        waypoints = self.waypoints
        if np.any(np.sum((positions - waypoints[index]) ** 2, axis=1) <= self.waypoint_radius**2):
            index = (index + 1) % len(waypoints)
        return index
