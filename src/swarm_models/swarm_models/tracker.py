"""Tracks from detections (ARCHITECTURE.md section 11): what HAS, DSS and the planner learn from when the attacker
sees only what a sensor reports.

The paper's models take every defender's exact position and velocity (section 4.1). A sensor gives unordered,
noisy positions, misses some and sees only so far, at its own rate. The tracker keeps one constant-velocity
Kalman filter per defender it has seen (state x, y, vx, vy; white-acceleration process noise of ``accel_sigma``
px/s², plus ``position_jitter`` px/√s of independent position noise, which keeps the process noise full rank:
with the white-acceleration model alone, rank one per axis, a near-exact measurement of position and velocity
left 0.08 px of error, a boids tick being two half-steps and not the model's motion; measurement noise
``sigma_px`` per axis on positions, and ``velocity_sigma`` px/s on the velocities a tracking sensor reports with
its identities), and per frame:

1. predicts every track to the frame's stamp (seconds, whatever the rate);
2. associates: with identities, by id; without, by the assignment of least total Mahalanobis distance
   (:func:`scipy.optimize.linear_sum_assignment`) among the pairs inside the ``gate`` (the chi-square quantile
   of 2 degrees of freedom: a detection outside a track's gate is never its);
3. updates the matched tracks (with the measured velocities too, where the frame has them), starts a
   tentative track at each unmatched detection that is outside every track's gate (its velocity unknown,
   ``initial_speed_sigma``, unless measured; one inside a gate is a defender already tracked, seen twice or
   left over by an ambiguous assignment in a dense swarm, and a track started there would be its duplicate),
   confirms a track after ``confirm_hits`` detections, drops a tentative one at its first miss, and
   forgets a confirmed one not detected for ``forget_s`` seconds.

A confirmed track is reported while its last detection is at most ``report_s`` old: coasting beyond that, at
constant velocity, it drifts from a defender that turns (tens of px in a second), so it is kept only to
re-acquire its defender.

Deterministic, numpy and scipy only, vectorised over tracks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

NS = 1e-9


@dataclass(frozen=True)
class Tracks:
    """Confirmed tracks at ``stamp_ns``: ``ids`` (n,), ``pos`` and ``vel`` (n, 2), ``cov`` (n, 4, 4) over
    (x, y, vx, vy), and the age of each track's last detection ``unseen_s`` (n,)."""

    stamp_ns: int
    ids: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    cov: np.ndarray
    unseen_s: np.ndarray


@dataclass
class Tracker:
    """Constant-velocity Kalman tracks with gated assignment (module docstring)."""

    sigma_px: float = 2.0
    velocity_sigma: float = 24.0
    accel_sigma: float = 600.0
    position_jitter: float = 0.1
    initial_speed_sigma: float = 120.0
    gate: float = float(chi2.ppf(0.9999, 2))
    confirm_hits: int = 3
    forget_s: float = 1.0
    report_s: float = 0.25
    stamp_ns_: int | None = None
    state_: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    cov_: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    ids_: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    hits_: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    seen_ns_: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    next_id_: int = 0

    def update(
        self,
        stamp_ns: int,
        positions: np.ndarray,
        ids: np.ndarray | None = None,
        velocities: np.ndarray | None = None,
    ) -> Tracks:
        """Take one frame (``positions`` (k, 2) measured at ``stamp_ns``, with the sensor's ``ids`` where it keeps
        identities and its ``velocities`` (k, 2) px/s where it measures them) and return the confirmed tracks. A
        frame older than the last one is refused (ValueError)."""
        if self.stamp_ns_ is not None and stamp_ns < self.stamp_ns_:
            raise ValueError(f"stamp {stamp_ns} ns is before the last frame's {self.stamp_ns_} ns")
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        measured = positions if velocities is None else np.column_stack([positions, np.reshape(velocities, (-1, 2))])
        self._predict(stamp_ns)
        if ids is None:
            rows, cols, gated = self._assign(positions)
        else:
            rows, cols = self._by_id(np.asarray(ids, dtype=np.int64))
            gated = np.zeros(len(positions), dtype=bool)
        self._correct(rows, measured[cols], stamp_ns)
        fresh = np.setdiff1d(np.flatnonzero(~gated), cols)
        self._start(measured[fresh], None if ids is None else np.asarray(ids, dtype=np.int64)[fresh], stamp_ns)
        missed = self.seen_ns_ != stamp_ns
        keep = ((stamp_ns - self.seen_ns_) * NS <= self.forget_s) & ~(missed & (self.hits_ < self.confirm_hits))
        self._select(keep)
        return self.tracks()

    def tracks(self) -> Tracks:
        """The reported tracks: confirmed, and detected within ``report_s``."""
        stamp = self.stamp_ns_ or 0
        confirmed = (self.hits_ >= self.confirm_hits) & ((stamp - self.seen_ns_) * NS <= self.report_s)
        return Tracks(
            stamp,
            self.ids_[confirmed],
            self.state_[confirmed, :2].copy(),
            self.state_[confirmed, 2:].copy(),
            self.cov_[confirmed].copy(),
            (stamp - self.seen_ns_[confirmed]) * NS,
        )

    def _predict(self, stamp_ns: int) -> None:
        dt = 0.0 if self.stamp_ns_ is None else (stamp_ns - self.stamp_ns_) * NS
        self.stamp_ns_ = stamp_ns
        if dt == 0.0 or not len(self.state_):
            return
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        q = self.accel_sigma**2 * np.array(
            [
                [dt**4 / 4, 0, dt**3 / 2, 0],
                [0, dt**4 / 4, 0, dt**3 / 2],
                [dt**3 / 2, 0, dt**2, 0],
                [0, dt**3 / 2, 0, dt**2],
            ]
        )
        self.state_ = self.state_ @ f.T
        q[0, 0] += self.position_jitter**2 * dt
        q[1, 1] += self.position_jitter**2 * dt
        self.cov_ = f @ self.cov_ @ f.T + q

    def _innovation_inverse(self, cov: np.ndarray, k: int = 2) -> np.ndarray:
        """The inverse of each track's innovation covariance (n, k, k), from its state covariance (n, 4, 4), for a
        measurement of the first ``k`` of (x, y, vx, vy)."""
        noise = np.array([self.sigma_px, self.sigma_px, self.velocity_sigma, self.velocity_sigma])[:k] ** 2
        return np.linalg.inv(cov[:, :k, :k] + np.diag(noise))

    def _assign(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The assigned (track, detection) pairs, and which detections lie inside some track's gate."""
        if not len(self.state_) or not len(positions):
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty, np.zeros(len(positions), dtype=bool)
        s_inv = self._innovation_inverse(self.cov_)
        diff = positions[None, :, :] - self.state_[:, None, :2]
        d2 = np.einsum("tdi,tij,tdj->td", diff, s_inv, diff)
        inside = d2 <= self.gate
        cost = np.where(inside, d2, self.gate * 1e3)
        rows, cols = linear_sum_assignment(cost)
        ok = inside[rows, cols]
        return rows[ok], cols[ok], inside.any(axis=0)

    def _by_id(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        index = {int(i): n for n, i in enumerate(self.ids_)}
        pairs = [(index[int(i)], k) for k, i in enumerate(ids) if int(i) in index]
        if not pairs:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        rows, cols = np.array(pairs, dtype=np.int64).T
        return rows, cols

    def _correct(self, rows: np.ndarray, measured: np.ndarray, stamp_ns: int) -> None:
        """The Kalman update of tracks ``rows`` by ``measured`` (m, k): positions (k = 2), or with velocities (4)."""
        if not len(rows):
            return
        k = measured.shape[1]
        p = self.cov_[rows]
        gain = p[:, :, :k] @ self._innovation_inverse(p, k)  # (m, 4, k)
        residual = measured - self.state_[rows, :k]
        self.state_[rows] += np.einsum("mij,mj->mi", gain, residual)
        self.cov_[rows] = p - gain @ p[:, :k, :]
        self.hits_[rows] += 1
        self.seen_ns_[rows] = stamp_ns

    def _start(self, measured: np.ndarray, ids: np.ndarray | None, stamp_ns: int) -> None:
        """Tentative tracks at ``measured`` (n, 2) positions, or (n, 4) positions and velocities."""
        n = len(measured)
        if not n:
            return
        state = np.zeros((n, 4))
        state[:, : measured.shape[1]] = measured
        cov = np.zeros((n, 4, 4))
        cov[:, 0, 0] = cov[:, 1, 1] = self.sigma_px**2
        speed_sigma = self.velocity_sigma if measured.shape[1] == 4 else self.initial_speed_sigma
        cov[:, 2, 2] = cov[:, 3, 3] = speed_sigma**2
        if ids is None:
            ids = np.arange(self.next_id_, self.next_id_ + n, dtype=np.int64)
            self.next_id_ += n
        self.state_ = np.concatenate([self.state_, state])
        self.cov_ = np.concatenate([self.cov_, cov])
        self.ids_ = np.concatenate([self.ids_, ids])
        self.hits_ = np.concatenate([self.hits_, np.ones(n, dtype=np.int64)])
        self.seen_ns_ = np.concatenate([self.seen_ns_, np.full(n, stamp_ns, dtype=np.int64)])

    def _select(self, keep: np.ndarray) -> None:
        self.state_, self.cov_, self.ids_ = self.state_[keep], self.cov_[keep], self.ids_[keep]
        self.hits_, self.seen_ns_ = self.hits_[keep], self.seen_ns_[keep]
