"""Forecast intervals (eq. (21)) from the seasonal ARIMA scenarios."""

from __future__ import annotations

import numpy as np
import pytest
from statsmodels.tsa.statespace.sarimax import SARIMAX

from controller import MicrogridParameters
from sitedata.data import DataError, MicrogridData
from sitedata.forecast import Forecaster, ForecastSettings, SeasonalAR, coverage

P = MicrogridParameters()    # Table II: J = 6, dT = 0.5 h, p_PV_max = 4 pu
SEASON = P.steps_per_day     # 48 intervals a day


@pytest.fixture(scope="module")
def fc():
    return Forecaster(MicrogridData(), P, hours=48 + 7 * 24)


def test_bounds_contain_every_scenario_and_respect_physics(fc):
    for k in (0, 14, 30, 60):
        pv, load = fc.scenarios(k)
        b = fc.bounds(k)
        assert pv.shape == load.shape == (100, 6)
        assert np.all(b["w_PV_low"] <= pv) and np.all(pv <= b["w_PV_high"])
        assert np.all(b["w_L_low"] <= load) and np.all(load <= b["w_L_high"])
        assert b["w_PV_low"].min() >= 0 and b["w_PV_high"].max() <= 4.0
        assert b["w_L_low"].min() >= 0
    night = fc.bounds(0)  # local midnight: no sun for the next three hours
    assert np.all(night["w_PV_high"] == 0)


def test_same_seed_same_bounds_other_seed_other_bounds():
    d = MicrogridData()
    a = Forecaster(d, P, 24, ForecastSettings(seed=3))
    b = Forecaster(d, P, 24, ForecastSettings(seed=3))
    c = Forecaster(d, P, 24, ForecastSettings(seed=4))
    for k in (5, 20):
        for key in ("w_PV_high", "w_L_low"):
            assert np.array_equal(a.bounds(k)[key], b.bounds(k)[key])
        assert not np.array_equal(a.bounds(20)["w_L_high"], c.bounds(20)["w_L_high"])
    # a step recomputed alone equals the same step in sequence (seed from run seed and k)
    seq = [a.bounds(k) for k in range(12)][11]
    fresh = Forecaster(d, P, 24, ForecastSettings(seed=3)).bounds(11)
    assert all(np.array_equal(seq[k], fresh[k]) for k in seq)


def _load_shocks(fc: Forecaster, k: int) -> np.ndarray:
    """The standard normal draws behind the load scenarios of step k (phi = 0: each
    scenario is the seasonal naive forecast plus sigma times one draw)."""
    _, load = fc.scenarios(k)
    point = fc.load_model.point(fc.w_L[:fc.n_train + k], fc.J)
    return (load - point) / np.sqrt(fc.load_model.sigma2)


def test_the_window_start_enters_the_seed():
    """Campaign windows with other starts draw other scenarios at the same k; the
    same start draws the same ones, whichever process asks."""
    a = Forecaster(MicrogridData(start="2012-03-01 00:00"), P, 12)
    b = Forecaster(MicrogridData(start="2012-03-01 00:00"), P, 12)
    c = Forecaster(MicrogridData(start="2012-03-08 00:00"), P, 12)
    for k in (0, 7):
        sa, sb, sc = _load_shocks(a, k), _load_shocks(b, k), _load_shocks(c, k)
        assert np.array_equal(sa, sb)
        assert abs(sa.mean()) < 0.5 and 0.7 < sa.std() < 1.3  # they are the draws
        assert np.max(np.abs(sa - sc)) > 0.5  # not one stream shared by both windows


def test_seasonal_random_walk_mean_converges_to_the_value_48_steps_earlier():
    """ARIMA(0,0,0)(0,1,0)_48: y_t = y_{t-48} + e, so E[y_{t+h}] = y_{t+h-48}."""
    rng = np.random.default_rng(0)
    history = rng.normal(1.0, 0.3, 3 * SEASON)
    model = SeasonalAR(phi=0.0, sigma2=0.04, ar_order=0, season=SEASON)
    sc = model.scenarios(history, 6, 200000, np.random.default_rng(1))
    expect = history[len(history) - SEASON:len(history) - SEASON + 6]
    assert sc.mean(axis=0) == pytest.approx(expect, abs=4 * 0.2 / np.sqrt(200000))
    assert sc.std(axis=0) == pytest.approx(np.full(6, 0.2), rel=0.01)


def test_ar_point_forecast_equals_an_independent_recursion_and_statsmodels(fc):
    """ARIMA(1,0,0)(0,1,0)_48 fitted on irradiance: numpy recursion of the fitted
    equation, statsmodels' own Kalman filter (full seasonal state) and the
    scenario mean agree."""
    m = fc.pv_model
    y = fc.pv_raw[: fc.n_train + 37]
    # independent recursion: z_{t+1} = phi z_t, y_{t+1} = y_{t-47} + z_{t+1}
    ext = list(y)
    z = y[-1] - y[-1 - SEASON]
    for _ in range(6):
        z = m.phi * z
        ext.append(ext[-SEASON] + z)
    recursion = np.array(ext[len(y):])
    assert m.point(y, 6) == pytest.approx(recursion, abs=1e-9)
    full = SARIMAX(fc.pv_raw[: fc.n_train], order=(1, 0, 0), seasonal_order=(0, 1, 0, SEASON),
                   trend="n").filter([m.phi, m.sigma2])
    kalman = full.apply(y, refit=False).forecast(6)
    assert kalman == pytest.approx(recursion, abs=1e-6)
    sc = m.scenarios(y, 6, 100000, np.random.default_rng(5))
    assert sc.mean(axis=0) == pytest.approx(recursion, abs=4 * 3 * np.sqrt(m.sigma2 / 1e5))


def test_coverage_on_a_held_out_week(fc):
    """A week after the 48 h study window, never seen in training: the 100-scenario
    band must hold most realisations. Sane range: 80-100 percent per horizon step."""
    lo, hi, real = {"w_PV": [], "w_L": []}, {"w_PV": [], "w_L": []}, {"w_PV": [], "w_L": []}
    for k in range(96, 96 + 7 * 48 - 6):
        b, r = fc.bounds(k), fc.realised(k)
        for s in ("w_PV", "w_L"):
            lo[s].append(b[f"{s}_low"])
            hi[s].append(b[f"{s}_high"])
            real[s].append(r[s])
    for s in ("w_PV", "w_L"):
        cov = coverage(np.array(lo[s]), np.array(hi[s]), np.array(real[s]))
        assert cov.shape == (6,)
        assert np.all((cov >= 0.80) & (cov <= 1.0)), (s, cov)


def test_coverage_function():
    low = np.array([[0, 0], [1, 1]])
    high = np.array([[1, 1], [2, 2]])
    real = np.array([[0.5, 2.0], [1.5, 1.0]])
    assert coverage(low, high, real) == pytest.approx([1.0, 0.5])


def test_bad_settings_and_windows():
    with pytest.raises(DataError, match=r"train_days = 1 must lie in \[2.1, 365\]"):
        ForecastSettings(train_days=1)
    with pytest.raises(DataError, match="n_scenarios"):
        ForecastSettings(n_scenarios=0)
    with pytest.raises(DataError, match="outside the irradiance data"):
        Forecaster(MicrogridData(start="2011-01-10 00:00"), P, 24)
    with pytest.raises(DataError, match="needs at least 98"):
        SeasonalAR.fit(np.ones(60), 1, "irradiance", SEASON)
    with pytest.raises(DataError, match="contains NaN"):
        SeasonalAR.fit(np.r_[np.ones(200), np.nan], 1, "irradiance", SEASON)


def test_baseline_bounds_are_degenerate_where_they_should_be(fc):
    """Certainty equivalence: both bounds the scenarios' median, inside eq. (21)'s
    interval; perfect foresight: both the realised interval means."""
    for k in (0, 14, 30):
        pv, load = fc.scenarios(k)
        iv, ce, pr = fc.bounds(k), fc.bounds(k, "median"), fc.bounds(k, "prescient")
        real = fc.realised(k)
        for kind, scen in (("PV", pv), ("L", load)):
            lo, hi = ce[f"w_{kind}_low"], ce[f"w_{kind}_high"]
            assert np.array_equal(lo, hi)
            assert np.array_equal(lo, np.median(scen, axis=0))
            assert np.all(iv[f"w_{kind}_low"] <= lo) and np.all(lo <= iv[f"w_{kind}_high"])
            assert np.array_equal(pr[f"w_{kind}_low"], pr[f"w_{kind}_high"])
        assert np.array_equal(pr["w_PV_low"], real["w_PV"])
        assert np.array_equal(pr["w_L_low"], real["w_L"])
    with pytest.raises(ValueError, match="forecast mode = 'mean' must be one of interval"):
        fc.bounds(0, "mean")


@pytest.mark.slow
def test_planning_for_the_median_never_costs_more_than_for_the_interval(fc):
    """The median lies inside the interval, and the stage cost is convex in the
    realisation: Problem 1's value for the median bounds is at most its value for
    eq. (21)'s interval, for the same state (adaptive and fixed gains)."""
    from exact import EXACT, assert_optimal

    from controller import MicrogridParameters, MinmaxMPC

    P = MicrogridParameters()
    for gains in ("adaptive", "fixed"):
        mpc = MinmaxMPC(P, gains=gains, settings=EXACT)
        for k, x0 in ((14, 1.2), (24, 2.5), (40, 0.6), (60, 1.8)):
            a = mpc.solve(x0=x0, delta_prev=1, **fc.bounds(k))
            b = mpc.solve(x0=x0, delta_prev=1, **fc.bounds(k, "median"))
            assert_optimal(a, b)
            assert b.objective <= a.objective * (1 + 2e-6) + 1e-9
