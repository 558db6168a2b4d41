"""Robust forecast intervals from ARIMA scenarios (Sec. III, eq. (21)).

Irradiance: ARIMA(1,0,0)(0,1,0)_48; load: ARIMA(0,0,0)(0,1,0)_48, both on the
30 min interval means of :mod:`sitedata.data` (for another MPC interval dT the
season is the day, 24 h / dT intervals, and the means are over dT). Each model is fitted once with
statsmodels SARIMAX on a training window before the simulated period and never
refitted. At step k it is conditioned on every observation up to k (the
intervals ..., k-1 have been observed when the MPC runs at the start of
interval k).

With the seasonal difference z_t = y_t - y_{t-48} both models are pure
autoregressions of z, z_t = phi z_{t-1} + e_t (phi = 0 for the load), so the
conditional law of the next J <= 48 values given the past is exactly the
recursion y_{t+h} = y_{t+h-48} + z_{t+h}, started from the last observed z,
with Gaussian e of the fitted variance. Scenarios are drawn from it vectorised
over the N scenarios and J steps (no Python loop over scenarios), and the tests
check its point forecast against statsmodels' Kalman filter. The random stream of
step k is seeded by the run seed, the window start (``[data] start``) and k, so
any step can be recomputed alone, and windows with other starts (the campaign's)
draw independent scenarios even at the same k.

Bounds (21a,b) are the scenario max and min per horizon step, clipped to the
physical ranges: PV in [0, p_PV_max] and zero when the clear-sky irradiance is
zero (sun below the horizon), load >= 0.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pandas as pd

from .data import MicrogridData
from .sources import DataError


class Horizon(Protocol):
    """What the forecaster needs of the MPC it forecasts for:
    :class:`controller.MicrogridParameters` is one."""

    J: int             # horizon, MPC intervals
    dT: float          # MPC interval, h
    p_PV_max: float    # PV rating, pu: the PV bounds' upper clip

    @property
    def steps_per_day(self) -> int:
        """MPC intervals per day: the models' season."""


@dataclass(frozen=True)
class ForecastSettings:
    n_scenarios: int = 100
    train_days: float = 28.0
    seed: int = 1

    def __post_init__(self) -> None:
        if isinstance(self.n_scenarios, bool) or not (
                isinstance(self.n_scenarios, int) and 1 <= self.n_scenarios <= 100000):
            raise DataError(f"n_scenarios = {self.n_scenarios!r} must be an integer in "
                            "[1, 100000]")
        # two seasons and two values are needed to fit; checked per dT in Forecaster
        if isinstance(self.train_days, bool) or not (
                isinstance(self.train_days, int | float) and 2.1 <= self.train_days <= 365):
            raise DataError(f"train_days = {self.train_days!r} must lie in [2.1, 365]: the "
                            "seasonal difference needs two days and a little more to fit")
        if isinstance(self.seed, bool) or not (isinstance(self.seed, int)
                                               and 0 <= self.seed < 2**63):
            raise DataError(f"seed = {self.seed!r} must be an integer in [0, 2^63)")


@dataclass(frozen=True)
class SeasonalAR:
    """Fitted z_t = phi z_{t-1} + e_t, e ~ N(0, sigma2), z_t = y_t - y_{t-48}."""

    phi: float
    sigma2: float
    ar_order: int
    season: int            # the daily season in MPC intervals, 24 h / dT

    @classmethod
    def fit(cls, y: np.ndarray, ar_order: int, name: str, season: int) -> SeasonalAR:
        from statsmodels.tsa.statespace.sarimax import SARIMAX

        y = np.asarray(y, dtype=float)
        if len(y) < 2 * season + 2:
            raise DataError(f"training window for {name} has {len(y)} intervals; the "
                            f"seasonal difference needs at least {2 * season + 2}")
        if not np.all(np.isfinite(y)):
            raise DataError(f"training data for {name} contains NaN or infinite values")
        # simple_differencing: fit on z = y_t - y_{t-48} directly, i.e. conditional on
        # the first season (48 fewer states than the diffuse seasonal form; 30x faster)
        model = SARIMAX(y, order=(ar_order, 0, 0), seasonal_order=(0, 1, 0, season),
                        trend="n", simple_differencing=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = model.fit(disp=False)
        params = dict(zip(model.param_names, res.params, strict=True))
        return cls(phi=float(params.get("ar.L1", 0.0)), sigma2=float(params["sigma2"]),
                   ar_order=ar_order, season=season)

    def point(self, history: np.ndarray, J: int) -> np.ndarray:
        """Conditional mean of the next J values given the observed history."""
        S = self.season
        z_last = history[-1] - history[-1 - S]
        h = np.arange(1, J + 1)
        return history[len(history) - S + h - 1] + self.phi**h * z_last

    def scenarios(self, history: np.ndarray, J: int, n: int,
                  rng: np.random.Generator) -> np.ndarray:
        """n scenarios (rows) of the next J values, drawn from the exact recursion."""
        S = self.season
        if J > S:
            raise DataError(f"horizon J = {J} exceeds the season length {S}")
        e = rng.standard_normal((n, J)) * np.sqrt(self.sigma2)
        z_last = history[-1] - history[-1 - S]
        # z_{t+h} = phi^h z_t + sum_{i<=h} phi^(h-i) e_i, as one matrix product
        h = np.arange(1, J + 1)
        expo = h[:, None] - h[None, :]
        L = np.where(expo >= 0, self.phi ** np.maximum(expo, 0), 0.0)
        z = self.phi**h * z_last + e @ L.T
        return history[len(history) - S + h - 1] + z


def window(params: Horizon, hours: float, settings: ForecastSettings
           ) -> tuple[int, int]:
    """(k0, n): the MPC intervals the forecasts of a run of ``hours`` read, from the
    first of the ``train_days`` before the start to the last the horizon reaches."""
    n_train = int(round(settings.train_days * params.steps_per_day))
    n_sim = int(np.ceil(hours / params.dT - 1e-9)) + params.J
    return -n_train, n_train + n_sim


class Forecaster:
    """Forecast intervals for the MPC from the study's data.

    ``bounds(k)`` returns exactly the keyword arguments of
    :meth:`controller.MinmaxMPC.solve` for the J steps from interval k:
    ``w_PV_low, w_PV_high, w_L_low, w_L_high``.
    """

    def __init__(self, data: MicrogridData, params: Horizon, hours: float,
                 settings: ForecastSettings | None = None):
        """Fit the models for ``hours`` of the MPC of ``params`` (its horizon J,
        interval dT and PV limit p_PV_max) from ``data``'s start."""
        J, dT = params.J, params.dT
        self.data, self.J, self.p_PV_max = data, J, params.p_PV_max
        self.settings = settings or ForecastSettings()
        season = params.steps_per_day  # the daily season in MPC intervals
        k0, n = window(params, hours, self.settings)
        n_train = self.n_train = -k0
        series = data.interval_means(k0, n, dT)
        self.pv_raw, self.clear = series["pv_raw"], series["clear"]
        self.w_PV, self.w_L = series["w_PV"], series["w_L"]
        self.pv_model = SeasonalAR.fit(self.pv_raw[:n_train], 1, "PV", season)
        self.load_model = SeasonalAR.fit(self.w_L[:n_train], 0, "load", season)

    def _rng(self, k: int, which: int) -> np.random.Generator:
        return np.random.default_rng([self.settings.seed, self.start_key, k, which])

    @property
    def start_key(self) -> int:
        """The window start as whole minutes since 1900-01-01 (a seed entry: >= 0)."""
        return int((self.data.t0 - pd.Timestamp("1900-01-01")) // pd.Timedelta(minutes=1))

    def scenarios(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(PV availability, load) scenarios, each (N, J) in pu, for intervals k..k+J-1."""
        if k < 0 or self.n_train + k + self.J > len(self.w_L):
            raise DataError(f"step k = {k} is outside the prepared window (0 .. "
                            f"{len(self.w_L) - self.n_train - self.J})")
        i = self.n_train + k
        n = self.settings.n_scenarios
        raw = self.pv_model.scenarios(self.pv_raw[:i], self.J, n, self._rng(k, 0))
        load = self.load_model.scenarios(self.w_L[:i], self.J, n, self._rng(k, 1))
        w_pv = self.data.pv_to_pu(raw)
        if self.clear is not None:  # no sun, no PV: zero where the night mask is
            w_pv = np.where(self.clear[i:i + self.J] > 0, w_pv, 0.0)
        return np.clip(w_pv, 0.0, self.p_PV_max), np.maximum(load, 0.0)

    def bounds(self, k: int, mode: str = "interval") -> dict[str, np.ndarray]:
        """The forecast bounds of intervals k..k+J-1 the MPC plans with.

        ``"interval"``: eq. (21), max and min over the scenarios per horizon step.
        The baselines are the same Problem 1 with degenerate bounds:
        ``"median"`` (certainty equivalence) collapses both bounds to the
        scenarios' median, so the MPC plans for one forecast; ``"prescient"``
        (perfect foresight) sets both to the realised interval means
        (:meth:`realised`), a lower bound on what any forecast achieves."""
        if mode not in FORECAST_MODES:
            raise ValueError(f"forecast mode = {mode!r} must be one of "
                             f"{', '.join(FORECAST_MODES)}")
        if mode == "prescient":
            real = self.realised(k)
            return {"w_PV_low": real["w_PV"].copy(), "w_PV_high": real["w_PV"].copy(),
                    "w_L_low": real["w_L"].copy(), "w_L_high": real["w_L"].copy()}
        pv, load = self.scenarios(k)
        if mode == "median":
            m_pv, m_l = np.median(pv, axis=0), np.median(load, axis=0)
            return {"w_PV_low": m_pv, "w_PV_high": m_pv.copy(), "w_L_low": m_l,
                    "w_L_high": m_l.copy()}
        return {"w_PV_low": pv.min(axis=0), "w_PV_high": pv.max(axis=0),
                "w_L_low": load.min(axis=0), "w_L_high": load.max(axis=0)}

    def realised(self, k: int) -> dict[str, np.ndarray]:
        """The interval means that actually happened for intervals k..k+J-1."""
        i = self.n_train + k
        return {"w_PV": np.minimum(self.w_PV[i:i + self.J], self.p_PV_max),
                "w_L": self.w_L[i:i + self.J]}


FORECAST_MODES = ("interval", "median", "prescient")


def coverage(low: np.ndarray, high: np.ndarray, realised: np.ndarray) -> np.ndarray:
    """Share of realisations inside [low, high], per horizon step (columns)."""
    low, high, realised = (np.atleast_2d(np.asarray(a, dtype=float)) for a in
                           (low, high, realised))
    inside = (realised >= low - 1e-12) & (realised <= high + 1e-12)
    return inside.mean(axis=0)
