"""Forecasting the ellipse parameters with ARIMA and the paper's order-switch rule (HAS, paper section 3.1).

One time series per ellipse parameter (xc, yc, a, b, θ), sampled every ``sample_every`` ticks. Each series
has an order list l = (o, o') (o = (2,1,3), o' = (2,0,3)); l₁'s forecast is checked against the observed
window, and when its mean or standard deviation differs by more than t_μ or t_σ (relative), l₂ is run too
and the list is swapped; when l₁ failed on σ its forecast is kept if l₂'s is even worse on σ or on μ,
otherwise l₂'s is used.

Real time is the point, so statsmodels' ARIMA is driven incrementally:
- new samples are filtered into the current results (``ARIMAResults.extend``, no refit);
- one series per update is refitted, warm-started from its previous parameters with a few iterations,
  on a bounded window of the history;
- the other order of a series is brought up to date only when the switch rule needs it
  (``ARIMAResults.apply`` of its last parameters to the window).
A fit or forecast that fails, or gives non-finite values, is counted and falls back to the series' last good
model or, with none, to a constant-velocity forecast; it never raises.

Real time on any swarm. A cold fit (the optimizer from scratch: far slower than a warm refit,
docs/evidence.md) happens only while the model warms up, one per update: the active
order of every series first, then the other one. Until its active order is fitted a series forecasts at
constant velocity, and until its other order is fitted the switch rule keeps l1 (counted as ``deferred_``);
so after ten updates, long before the observation phase ends, no update waits for a cold fit. An update
with a cold fit makes no warm refit. With a clock and a budget (``update(clock)``, ``budget_s``), every fit
stops at the update's deadline (the optimizer's callback ends it after its current iteration, and the
parameters reached so far are used), a warm refit starts only while half the budget is left, the series just
refitted (another every update) is forecast while any budget is left and each other series only while the
budget affords one more forecast (the slowest of the last :data:`FORECAST_COSTS`; most of an update's time goes
to forecasts, docs/status.md), the oldest forecasts first; a series not forecast holds its last forecast moved
on to the new sample. An update that finds several new samples jumps to the newest: the missed samples are
filtered into the current models (``extend``), not refitted one by one. Without a clock every sample is one
update, in order, and forecasts
are a function of the sample series alone (replays and offline evaluation).
"""

from __future__ import annotations

import warnings
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from statsmodels.tsa.arima.model import ARIMA

from swarm_models.has.ellipse import PAPER_CONFIDENCE, Ellipse, chi2_scale, fit_ellipse
from swarm_models.sampling import GridSampler

PARAMETERS = Ellipse._fields
ORDER_O = (2, 1, 3)
ORDER_O_PRIME = (2, 0, 3)
FORECAST_COSTS = 20
"""How many recent series forecasts' times an update reads its next forecast's cost from (their maximum)."""


def _quiet(fn, *args, **kwargs):
    """statsmodels warns about convergence and start values at every warm refit; those are expected here."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*args, **kwargs)


def deltas(observed: np.ndarray, forecast: np.ndarray) -> tuple[float, float]:
    """(Δμ, Δσ): relative differences of mean and standard deviation, forecast against observation.

    The mean difference is relative to |mean| of the observation, but never to less than its standard
    deviation (an angle near 0 rad would otherwise switch on noise).
    """
    mu, sd = float(np.mean(observed)), float(np.std(observed))
    scale_mu = max(abs(mu), sd, 1e-9)
    return abs(float(np.mean(forecast)) - mu) / scale_mu, abs(float(np.std(forecast)) - sd) / max(sd, 1e-9)


@dataclass
class SeriesForecaster:
    """ARIMA forecasting of one series with the order list and switch rule; counters for /diagnostics."""

    orders: list[tuple[int, int, int]] = field(default_factory=lambda: [ORDER_O, ORDER_O_PRIME])
    t_mu: float = 0.15
    t_sigma: float = 0.40
    refit_iterations: int = 5
    results_: dict[tuple, Any] = field(default_factory=dict)
    seen_: dict[tuple, int] = field(default_factory=dict)
    switches_: int = 0
    failures_: int = 0
    last_forecast_: np.ndarray | None = None
    forecast_samples_: int = 0
    deadline_: Callable[[], bool] | None = None
    cutoffs_: int = 0
    deferred_: int = 0
    held_: int = 0

    def _stop_at_deadline(self, _params: np.ndarray) -> None:
        """Optimizer callback: end the fit after this iteration once the update's deadline has passed."""
        if self.deadline_ is not None and self.deadline_():
            self.cutoffs_ += 1
            raise StopIteration

    def _fit(self, order: tuple, window: np.ndarray, total: int) -> None:
        previous = self.results_.get(order)
        method_kwargs: dict[str, Any] = {"callback": self._stop_at_deadline}
        if previous is not None:
            method_kwargs["maxiter"] = self.refit_iterations
        start = previous.params if previous is not None else None
        self.results_[order] = _quiet(
            ARIMA(window, order=order).fit, start_params=start, cov_type="none", method_kwargs=method_kwargs
        )
        self.seen_[order] = total

    def _synced(self, order: tuple, history: np.ndarray, window: np.ndarray) -> Any:
        """Results of the fitted ``order`` that have seen the whole history (extend with what is new, or
        re-apply)."""
        total = len(history)
        results = self.results_[order]
        if self.seen_[order] < total:
            new = history[self.seen_[order] :]
            if len(new) <= len(window) // 2:
                self.results_[order] = _quiet(results.extend, new)
            else:
                self.results_[order] = _quiet(results.apply, window)
            self.seen_[order] = total
        return self.results_[order]

    def unfitted(self) -> list[tuple[int, int, int]]:
        """The orders of the list that have no model yet, the active one first."""
        return [order for order in self.orders if order not in self.results_]

    def refit(self, history: np.ndarray, window: np.ndarray, order: tuple | None = None) -> None:
        """Fit ``order`` (default: the active one) on the window, warm when it has a model and cold when not;
        keeps the last good model if it fails."""
        try:
            self._fit(self.orders[0] if order is None else order, window, len(history))
        except Exception:
            self.failures_ += 1

    def _forecast(self, order: tuple, history: np.ndarray, window: np.ndarray, steps: int) -> np.ndarray | None:
        try:
            values = np.asarray(_quiet(self._synced(order, history, window).forecast, steps), dtype=np.float64)
        except Exception:
            self.failures_ += 1
            return None
        if not np.all(np.isfinite(values)):
            self.failures_ += 1
            return None
        return values

    def forecast(self, history: np.ndarray, window: np.ndarray, steps: int) -> np.ndarray:
        """Forecast ``steps`` samples ahead with the switch rule; never raises and never fits cold: without a
        model of l1 the forecast is constant velocity, without one of l2 l1's forecast stands and the list
        is not swapped (``deferred_``)."""
        if self.orders[0] not in self.results_:
            chosen = self._fallback(history, steps)
            self.last_forecast_ = chosen
            return chosen
        first = self._forecast(self.orders[0], history, window, steps)
        chosen = first
        d1 = deltas(window, first) if first is not None else (np.inf, np.inf)
        wants_second = d1[0] > self.t_mu or d1[1] > self.t_sigma
        if wants_second and self.orders[1] not in self.results_:
            self.deferred_ += 1
        elif wants_second:
            second = self._forecast(self.orders[1], history, window, steps)
            self.orders.reverse()
            self.switches_ += 1
            if second is not None:
                d2 = deltas(window, second)
                # paper 3.1: when l1 failed on σ, l1 is kept if l2 is even worse on σ or on μ
                keep_first = first is not None and d1[1] > self.t_sigma and (d2[1] > d1[1] or d2[0] > d1[0])
                chosen = first if keep_first else second
        if chosen is None:
            chosen = self._fallback(history, steps)
        self.last_forecast_ = chosen
        self.forecast_samples_ = len(history)
        return chosen

    def held(self, history: np.ndarray, steps: int) -> np.ndarray:
        """The last forecast moved on to the newest sample, without statsmodels (an update that is out of time
        holds it): its rows from the new sample on, the last row repeated to ``steps``; constant velocity when
        there is none or it is all behind."""
        self.held_ += 1
        shift = len(history) - self.forecast_samples_
        if self.last_forecast_ is None or shift >= len(self.last_forecast_):
            return self._fallback(history, steps)
        rest = self.last_forecast_[shift:steps]
        return np.concatenate([rest, np.repeat(rest[-1:], steps - len(rest))])

    def _fallback(self, history: np.ndarray, steps: int) -> np.ndarray:
        """Constant velocity from the last two samples (or constant, with one)."""
        slope = history[-1] - history[-2] if len(history) > 1 else 0.0
        return history[-1] + slope * np.arange(1, steps + 1)


@dataclass
class EllipseForecaster:
    """HAS learner: ``update(positions, tick)`` with each observed state, ``predict(ticks)`` for the planner.

    Learned state: ``history_`` (the sampled ellipse parameters, one row per sample), ``sample_ticks_``,
    ``series_`` (one :class:`SeriesForecaster` per parameter) and ``forecast_`` (the last forecast, one row
    per future sample).
    """

    confidence: float = PAPER_CONFIDENCE
    sample_every: int = 10
    window: int = 40
    min_samples: int = 30
    horizon_ticks: int = 800
    t_mu: float = 0.15
    t_sigma: float = 0.40
    history_limit: int = 100_000
    budget_s: float = 0.1
    history_: deque = field(default_factory=deque)
    sample_ticks_: deque = field(default_factory=deque)
    series_: list[SeriesForecaster] = field(default_factory=list)
    forecast_: np.ndarray | None = None
    forecast_tick_: int = -1
    samples_used_: int = 0
    updates_: int = 0
    samples_skipped_: int = 0
    refits_skipped_: int = 0
    forecast_costs_: deque = field(default_factory=lambda: deque(maxlen=FORECAST_COSTS))

    def __post_init__(self) -> None:
        self.c_prime_ = chi2_scale(self.confidence)
        self.series_ = [SeriesForecaster(t_mu=self.t_mu, t_sigma=self.t_sigma) for _ in PARAMETERS]
        self.history_ = deque(maxlen=self.history_limit)
        self.sample_ticks_ = deque(maxlen=self.history_limit)
        self.grid_ = GridSampler(self.sample_every)

    @property
    def steps(self) -> int:
        return -(-self.horizon_ticks // self.sample_every)

    def observe(self, positions: np.ndarray, tick: int) -> Ellipse:
        """The observed ellipse of a state; it joins the series when it is on the sampling grid
        (:class:`~swarm_models.sampling.GridSampler`)."""
        previous = self.history_[-1][4] if self.history_ else None
        ellipse = fit_ellipse(positions, self.c_prime_, previous)
        if self.grid_.take(tick):
            self.history_.append(np.array(ellipse))
            self.sample_ticks_.append(tick)
        return ellipse

    def ready(self) -> bool:
        return len(self.history_) >= self.min_samples

    def update(self, clock: Callable[[], float] | None = None) -> bool:
        """Forecast every parameter from the samples so far; False while there are too few samples or no new one.

        Without ``clock`` each new sample is one update, in order, however late the call: the forecasts are
        then a function of the sample series alone (a replay of the same swarm gives the same forecasts). With
        ``clock`` the update is bounded by ``budget_s`` and jumps to the newest sample (module docstring). One
        series per update is refitted (round robin).
        """
        if not self.ready() or self.forecast_tick_ == self.sample_ticks_[-1]:
            return False
        history = np.array(self.history_)
        first = max(self.samples_used_ + 1, self.min_samples)
        if clock is None:
            for end in range(first, len(history) + 1):
                self._update_to(history[:end], None)
        else:
            self.samples_skipped_ += len(history) - first
            started = clock()
            self._update_to(history, lambda: clock() - started)
        self.samples_used_ = len(history)
        self.forecast_tick_ = self.sample_ticks_[-1]
        return True

    def _cold_fit(self) -> tuple[int, tuple] | None:
        """The next (series, order) that the warm-up fits: every series' active order, then the others."""
        for rank in range(2):
            for k, series in enumerate(self.series_):
                unfitted = series.unfitted()
                if len(unfitted) > 1 - rank:
                    return k, unfitted[0]
        return None

    def _update_to(self, history: np.ndarray, elapsed: Callable[[], float] | None) -> None:
        window = history[-self.window :]
        refit = self.updates_ % len(PARAMETERS)
        deadline = None if elapsed is None else (lambda: elapsed() >= self.budget_s)
        for series in self.series_:
            series.deadline_ = deadline
        cold = self._cold_fit()
        if cold is not None:
            k, order = cold
            self.series_[k].refit(history[:, k], window[:, k], order)
        if cold is None and self.series_[refit].results_:
            if elapsed is None or elapsed() < self.budget_s / 2:
                self.series_[refit].refit(history[:, refit], window[:, refit])
            else:
                self.refits_skipped_ += 1
        rows: list[np.ndarray | None] = [None] * len(self.series_)
        for rank, k in enumerate(self._forecast_order(refit)):
            series = self.series_[k]
            if elapsed is not None:
                slowest = max(self.forecast_costs_, default=0.0)
                if elapsed() >= self.budget_s or (rank and elapsed() + slowest > self.budget_s):
                    rows[k] = series.held(history[:, k], self.steps)
                    continue
                started = elapsed()
            rows[k] = series.forecast(history[:, k], window[:, k], self.steps)
            if elapsed is not None:
                self.forecast_costs_.append(elapsed() - started)
        forecast = np.column_stack(rows)
        forecast[:, 2:4] = np.clip(forecast[:, 2:4], 0.5, None)  # semi-axes stay positive
        self.forecast_ = forecast
        self.updates_ += 1

    def _forecast_order(self, refit: int) -> list[int]:
        """The series in the order they are forecast: the one just refitted, then the others oldest forecast
        first, so that an update out of time holds the freshest ones and none is held twice in a row while
        another is forecast twice."""
        others = sorted(
            (k for k in range(len(self.series_)) if k != refit), key=lambda k: self.series_[k].forecast_samples_
        )
        return [refit, *others]

    def predict(self, ticks: int | None = None) -> np.ndarray:
        """Per-tick ellipses for ticks 1..``ticks`` after the last sample, shape (ticks, 5): the forecast
        samples interpolated linearly, starting from the last observed sample."""
        ticks = self.horizon_ticks if ticks is None else ticks
        if self.forecast_ is None:
            raise RuntimeError("no forecast yet: call update() once ready()")
        knots = np.vstack([self.history_[-1], self.forecast_])
        grid = np.arange(len(knots)) * self.sample_every
        wanted = np.arange(1, ticks + 1)
        return np.column_stack([np.interp(wanted, grid, knots[:, k]) for k in range(len(PARAMETERS))])

    @property
    def switches_(self) -> int:
        return sum(s.switches_ for s in self.series_)

    @property
    def failures_(self) -> int:
        return sum(s.failures_ for s in self.series_)

    @property
    def cutoffs_(self) -> int:
        """Fits ended at an update's deadline."""
        return sum(s.cutoffs_ for s in self.series_)

    @property
    def held_(self) -> int:
        """Series forecasts an update held (moved on, not recomputed) because its budget was spent."""
        return sum(s.held_ for s in self.series_)

    @property
    def deferred_(self) -> int:
        """Switch-rule checks that kept l1 because l2 had no model yet (the warm-up)."""
        return sum(s.deferred_ for s in self.series_)
