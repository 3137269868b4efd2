"""The model's own forecast error by lookahead, measured on-line against what the swarm then did (the margin
of the sequence planner's clearance term; beyond the paper).

Every ``every`` ticks a snapshot of the forecast the planner used is kept; the first time the swarm is observed
``lag`` or more ticks after a snapshot, for each lag of ``lags``, the forecast's error there is measured and
folded into that lag's running estimate (exponential moving average): every tick with the simulator's states,
the first frame at or after it at a sensor's rate (sensing mode, ARCHITECTURE.md section 11). With the tracks'
identities (sensing mode), only the defenders the snapshot's state held are measured: one that has come into
view since was not in the forecast, and says nothing of its error. The error is model-specific:

- DSS (:func:`defender_error`): the ``quantile`` of the distance from each observed defender to the nearest
  forecast defender, so the forecast swarm's members, not their identities, count;
- HAS (:func:`ellipse_error`): the ``quantile`` of how far observed defenders lie outside the forecast
  ellipse (0 inside): the coverage HAS's past forecasts achieved, in pixels.

Before any measurement, the estimate is ``prior_per_tick`` px per tick of lookahead.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

ErrorFn = Callable[[np.ndarray, np.ndarray], float]

DEFENDER_QUANTILE = 0.9
"""The quantile of :func:`defender_error`."""


def defender_error(forecast: np.ndarray, observed: np.ndarray, quantile: float = DEFENDER_QUANTILE) -> float:
    """Quantile of the distance from each observed defender (N, 2) to the nearest forecast one (M, 2)."""
    if len(observed) == 0 or len(forecast) == 0:
        return 0.0
    distances, _ = cKDTree(forecast).query(observed)
    return float(np.quantile(distances, quantile))


def per_axis_sigma(radial: np.ndarray, quantile: float = DEFENDER_QUANTILE) -> np.ndarray:
    """σ per axis of an isotropic 2-D Gaussian position error whose distance has the ``quantile`` ``radial``
    (:func:`defender_error`'s measure): that distance is Rayleigh, with quantile σ·sqrt(-2 ln(1 - q)),
    2.15 σ at q = 0.9. A clearance to one defender is off by about one axis of its error."""
    return radial / radial_quantile(1.0, quantile)


def radial_quantile(sigma: float | np.ndarray, quantile: float = DEFENDER_QUANTILE) -> float | np.ndarray:
    """The inverse of :func:`per_axis_sigma`: the ``quantile`` of the distance error of a 2-D Gaussian position
    error of ``sigma`` per axis."""
    return sigma * math.sqrt(-2.0 * math.log1p(-quantile))


def ellipse_error(forecast: np.ndarray, observed: np.ndarray, quantile: float = 0.95) -> float:
    """Quantile of the radial distance of observed defenders outside a forecast ellipse (xc, yc, a, b, θ)."""
    if len(observed) == 0:
        return 0.0
    xc, yc, a, b, theta = forecast
    d = observed - (xc, yc)
    c, s = np.cos(theta), np.sin(theta)
    rho = np.hypot((d[:, 0] * c + d[:, 1] * s) / a, (-d[:, 0] * s + d[:, 1] * c) / b)
    outside = np.linalg.norm(d, axis=1) * np.clip(1.0 - 1.0 / np.maximum(rho, 1e-12), 0.0, None)
    return float(np.quantile(outside, quantile))


@dataclass
class ForecastAudit:
    """Running forecast error (px) at each lag of ``lags``; ``margin(ticks)`` interpolates it per tick."""

    error_fn: ErrorFn
    lags: tuple[int, ...] = (10, 30, 60, 120, 240)
    every: int = 15
    smoothing: float = 0.1
    prior_per_tick: float = 0.05
    snapshots_: deque = field(default_factory=deque)
    error_: dict[int, float] = field(default_factory=dict)
    measurements_: int = 0

    def record(self, tick: int, forecast: np.ndarray, ids: np.ndarray | None = None) -> None:
        """Keep ``forecast`` (indexed by lag - 1) made at ``tick`` from a state of the defenders ``ids`` (None:
        the simulator's whole swarm), every ``every`` ticks."""
        if self.snapshots_ and tick - self.snapshots_[-1][0] < self.every:
            return
        self.snapshots_.append((tick, forecast[: max(self.lags)].copy(), ids, set()))
        while self.snapshots_ and tick - self.snapshots_[0][0] > max(self.lags):
            self.snapshots_.popleft()

    def observe(self, tick: int, defenders: np.ndarray, ids: np.ndarray | None = None) -> None:
        """Measure every kept snapshot at each lag of ``lags`` that it has reached and not been measured at
        (its forecast at ``tick``: at that lag itself when every tick is observed)."""
        for made, forecast, made_ids, measured in self.snapshots_:
            elapsed = tick - made
            for lag in self.lags:
                if lag in measured or lag > elapsed or elapsed > len(forecast):
                    continue
                measured.add(lag)
                seen = defenders if ids is None or made_ids is None else defenders[np.isin(ids, made_ids)]
                error = self.error_fn(forecast[elapsed - 1], seen)
                old = self.error_.get(lag)
                self.error_[lag] = error if old is None else old + self.smoothing * (error - old)
                self.measurements_ += 1

    def margin(self, ticks: int) -> np.ndarray:
        """Estimated error at lookahead 1..``ticks``, non-decreasing (linear between measured lags, the prior
        slope where none is measured yet)."""
        lags = np.array([0, *self.lags], dtype=np.float64)
        values = np.array([0.0, *(self.error_.get(lag, self.prior_per_tick * lag) for lag in self.lags)])
        return np.maximum.accumulate(np.interp(np.arange(1, ticks + 1), lags, values))
