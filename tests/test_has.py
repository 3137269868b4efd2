"""HAS (paper 3.1): the ellipse abstraction, its coverage, and the ARIMA forecaster with the switch rule."""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from swarm_models.has import forecast as forecast_module
from swarm_models.has.ellipse import Ellipse, chi2_scale, coverage, fit_ellipse, inside
from swarm_models.has.forecast import EllipseForecaster, SeriesForecaster, deltas
from swarm_sim.scenario import load_scenario
from swarm_sim.world import reset, step


def test_confidence_99_9955_gives_c_prime_20():
    assert chi2_scale(0.999955) == pytest.approx(20.0, abs=0.02)  # 20.018
    with pytest.raises(ValueError, match="expected a probability"):
        chi2_scale(1.0)


def test_ellipse_of_a_gaussian_sample():
    rng = np.random.default_rng(0)
    angle = 0.6
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    pts = rng.normal(size=(20000, 2)) * [40.0, 10.0] @ rot.T + [300.0, 200.0]
    e = fit_ellipse(pts, 20.0)
    assert (e.xc, e.yc) == pytest.approx((300.0, 200.0), abs=1.0)
    assert e.a == pytest.approx(math.sqrt(20.0) * 40.0 / 2, rel=0.03)
    assert e.b == pytest.approx(math.sqrt(20.0) * 10.0 / 2, rel=0.03)
    assert math.remainder(e.theta - angle, math.pi) == pytest.approx(0.0, abs=0.02)
    # semi-axes sqrt(c'·λ)/2 with c' = 20 cover a χ²₂ CDF(5) = 91.8 % of a Gaussian
    assert coverage(pts, e) == pytest.approx(1 - math.exp(-5 / 2), abs=0.01)


def test_angle_series_is_unwrapped_without_jumps():
    base = np.random.default_rng(1).normal(size=(500, 2)) * [30.0, 5.0]
    thetas, previous = [], None
    for k in range(200):  # the swarm's major axis turns steadily through several half turns
        a = k * 0.05
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        previous = fit_ellipse(base @ rot.T, 20.0, previous).theta
        thetas.append(previous)
    steps = np.diff(thetas)
    assert np.all(np.abs(steps - 0.05) < 0.01)
    assert thetas[-1] - thetas[0] == pytest.approx(199 * 0.05, abs=0.05)


def test_inside_uses_the_rotated_axes():
    e = Ellipse(0.0, 0.0, 10.0, 2.0, math.pi / 2)  # major axis along y
    assert inside(np.array([[0.0, 9.0], [9.0, 0.0]]), *e).tolist() == [True, False]


def test_switch_rule_swaps_the_order_list_and_keeps_l1_when_l2_is_worse():
    observed = np.sin(np.arange(60) / 3.0) * 10 + 100
    s = SeriesForecaster()
    assert deltas(observed, observed) == (0.0, 0.0)
    bad_sigma = np.full(20, observed.mean())  # right mean, no spread: fails on σ
    assert deltas(observed, bad_sigma)[1] == pytest.approx(1.0)
    forecasts = {s.orders[0]: bad_sigma, s.orders[1]: bad_sigma + 50}  # l2 is worse on μ: keep l1
    s._forecast = lambda order, *a: forecasts[order]
    s.results_ = dict.fromkeys(s.orders)  # both orders fitted
    first = s.orders[0]
    assert np.array_equal(s.forecast(observed, observed, 20), bad_sigma)
    assert s.orders[1] == first and s.switches_ == 1  # the list was swapped


def test_failed_fits_fall_back_and_never_raise(monkeypatch):
    class Broken:
        def __init__(self, *args, **kwargs):
            raise np.linalg.LinAlgError("singular")

    monkeypatch.setattr(forecast_module, "ARIMA", Broken)
    s = SeriesForecaster()
    history = np.arange(40, dtype=float) * 2.0
    s.refit(history, history)
    assert s.failures_ == 1 and s.unfitted() == s.orders
    out = s.forecast(history, history, 5)
    np.testing.assert_allclose(out, 78.0 + 2.0 * np.arange(1, 6))  # constant velocity


def medium_100_run(seed: int):
    """A seeded 60 s medium run with 100 defenders: coverage of observed and predicted ellipses, and the
    model's count of failed fits."""
    scenario = load_scenario("medium")
    world = reset(scenario, 100, np.random.default_rng(seed), 0.0)
    model = EllipseForecaster()
    leads = (60, 300, 780)
    observed, predicted, forecasts = [], {lead: [] for lead in leads}, {}
    for _ in range(3600):
        world = step(world, np.zeros(2), scenario, 10**9)
        ellipse = model.observe(world.defender_pos, world.tick)
        observed.append(coverage(world.defender_pos, ellipse))
        for lead in leads:
            made = forecasts.get(world.tick - lead)
            if made is not None:
                predicted[lead].append(coverage(world.defender_pos, Ellipse(*made[lead - 1])))
        if world.tick % 10 == 0 and model.update():
            forecasts[world.tick] = model.predict()
            assert np.all(forecasts[world.tick][:, 2:4] > 0)
    return observed, predicted, model.failures_


@pytest.mark.slow
def test_coverage_on_medium_with_100_defenders():
    """Paper figure 8b: always above 90 % of the swarm in the observed ellipses, at least 60 % in the
    predicted ones. One seed's 13-s figure varies (0.58-0.69 on seeds 0-2), so the predictions are pooled
    over seeds 0-2. Measured: 1 s 0.92-0.94, 5 s 0.72-0.80, 13 s 0.62 pooled."""
    with ProcessPoolExecutor(3, initializer=threadpool_limits, initargs=(1,)) as pool:  # the seeds at once,
        runs = list(pool.map(medium_100_run, range(3)))  # one BLAS thread each (more only spin on small fits)
    assert min(min(observed) for observed, _, _ in runs) > 0.90
    means = {lead: float(np.mean([c for _, predicted, _ in runs for c in predicted[lead]])) for lead in runs[0][1]}
    assert means[60] >= 0.85 and means[300] >= 0.65 and means[780] >= 0.60
    assert all(failures == 0 for _, _, failures in runs)


def slowed_clock(monkeypatch, method: str, seconds: float) -> list[float]:
    """An injected clock (``now[0]``, seconds) that every call of ``SeriesForecaster.<method>`` advances by
    ``seconds``."""
    now = [0.0]
    original = getattr(SeriesForecaster, method)

    def slowed(self, *args):
        now[0] += seconds
        return original(self, *args)

    monkeypatch.setattr(SeriesForecaster, method, slowed)
    return now


def budgeted_updates(now: list[float], ticks: int, every: int = 0) -> tuple[EllipseForecaster, list[float]]:
    """HAS with a 0.1 s budget on the clock ``now`` over ``ticks`` of medium with 60 defenders, updated at every
    sample (but every ``every``-th, which waits for the next update); each update forecasts the newest sample.
    The model and the updates' spans on the clock."""
    scenario = load_scenario("medium")
    world = reset(scenario, 60, np.random.default_rng(0), 0.0)
    model = EllipseForecaster(budget_s=0.1)
    spans = []
    for _ in range(ticks):
        world = step(world, np.zeros(2), scenario, 10**9)
        model.observe(world.defender_pos, world.tick)
        if world.tick % 10 == 0 and not (every and world.tick % (10 * every) == 0):
            start = now[0]
            if model.update(lambda: now[0]):
                spans.append(now[0] - start)
                assert model.forecast_tick_ == model.sample_ticks_[-1]
                assert np.all(np.isfinite(model.predict(60)))
    return model, spans


def test_has_stays_current_under_a_slow_fit(monkeypatch):
    """Every fit is made to take 0.3 s (of an injected clock) against a 0.1 s budget: each update still ends
    within one fit past its budget, forecasts the newest sample (the fit having spent the budget, by holding the
    series' last forecasts), and a late update jumps to the newest sample instead of replaying the ones it
    missed."""
    model, spans = budgeted_updates(slowed_clock(monkeypatch, "_fit", 0.3), 900, every=5)
    assert len(spans) > 20 and max(spans) <= 0.1 + 0.3 + 1e-9
    assert model.samples_skipped_ > 0 and model.held_ > 0 and not any(s.unfitted() for s in model.series_)


def test_an_update_out_of_time_holds_the_stalest_forecasts_last(monkeypatch):
    """Every series forecast is made to take 30 ms (of an injected clock) against a 100 ms budget, so an update
    cannot forecast all five: it forecasts while the budget affords one more and holds the others (their last
    forecast moved on to the new sample); each update ends within the budget, and the oldest forecasts go first,
    so no series falls more than a few samples behind."""
    model, spans = budgeted_updates(slowed_clock(monkeypatch, "_forecast", 0.03), 1200)
    assert len(spans) > 50 and max(spans) <= 0.1 + 1e-9 and model.held_ > 0
    behind = [len(model.history_) - series.forecast_samples_ for series in model.series_]
    assert max(behind) <= 3, behind
    series = model.series_[0]
    last, samples = series.last_forecast_, series.forecast_samples_
    history = np.arange(samples + 1, dtype=np.float64)  # one sample more than it forecast from
    np.testing.assert_array_equal(series.held(history, len(last)), np.concatenate([last[1:], last[-1:]]))


@pytest.mark.slow
def test_cold_fits_happen_one_per_update_while_warming_up():
    """The warm-up fits each series' active order, then the other orders, one per update (meanwhile the switch
    rule keeps l1 where l2 has no model yet: deferred); after it no update fits cold, and every update forecasts
    every series."""
    scenario = load_scenario("medium")
    world = reset(scenario, 40, np.random.default_rng(1), 0.0)
    model = EllipseForecaster()
    unfitted = []
    while len(unfitted) < 16:
        world = step(world, np.zeros(2), scenario, 10**9)
        model.observe(world.defender_pos, world.tick)
        if world.tick % 10 == 0 and model.update():
            unfitted.append(sum(len(s.unfitted()) for s in model.series_))
            assert model.predict(30).shape == (30, 5) and np.all(np.isfinite(model.predict(30)))
    assert unfitted[:11] == list(range(9, -1, -1)) + [0] and set(unfitted[10:]) == {0}
    assert model.deferred_ > 0
