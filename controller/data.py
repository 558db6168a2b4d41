"""The real data behind the study: PV availability and load, as the plant sees them.

Sources (``data/NOTICE.md``): NREL NSRDB PSM3 GHI for Golden CO, 30 min,
2011-2013, fixed UTC-7 (MST); SimBench household profiles H0-A, -B, -C, -G, -H,
-L, 15 min, 2016, re-stamped on a fixed UTC+1 grid (``scripts/extract_data.py``).

Simulated time is *local standard time at the PV site* (UTC-7), starting at
``start``. The two series come from different years and places, so a simulated
instant T maps to:

- irradiance: the NSRDB sample at T itself (T must lie in 2011-2013);
- load: the SimBench sample at the same day of year and time of day, in the
  load's own local standard time (UTC+1), in 2016.

Signals the plant sees are linear interpolations between samples (30 min GHI,
15 min load). What the MPC forecasts and is judged against are interval means
of those signals over each 30 min MPC interval.

PV availability: w_PV = p_PV_peak * GHI / 1000 W/m^2. Load in pu:
w_L = load_scale * (sum of the six normalised household profiles); the
default 0.9 gives an annual mean of 1.02 pu (the paper's 48 h totals imply
about 1 pu) and a 30 min peak of 2.6 pu, which FC (2 pu) and battery (1 pu)
can still carry at night.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd


def find_data_dir() -> Path:
    """The real data extracts and their NOTICE: the repository's ``data/`` in a
    checkout (and an editable install), else the package data
    ``controller._data`` of an installed wheel (``pyproject.toml`` maps ``data/``
    there; a namespace package, so its folder comes from its import spec)."""
    repo = Path(__file__).resolve().parent.parent
    if (repo / "pyproject.toml").is_file() and (repo / "data").is_dir():
        return repo / "data"
    spec = importlib.util.find_spec("controller._data")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("the package data controller._data is missing: reinstall "
                                "droopmpc")
    return Path(next(iter(spec.submodule_search_locations)))


DATA_DIR = find_data_dir()
GHI_FILE = "nsrdb_golden_ghi_30min.csv.gz"
LOAD_FILE = "simbench_h0_load_15min.csv.gz"
HOUSEHOLDS = ("H0-A", "H0-B", "H0-C", "H0-G", "H0-H", "H0-L")
STEP = pd.Timedelta("30min")


class DataError(ValueError):
    """The data cannot serve the request; the message says what is wrong."""


# how a damaged extract is put back: the checkout's copy, or the script that makes it
RESTORE = ("restore it from the repository (git checkout -- data/) or rebuild it with "
           "scripts/extract_data.py (data/NOTICE.md)")


def _read(path: Path, columns: tuple[str, ...]) -> pd.DataFrame:
    """A shipped extract, or one line naming the file, what is wrong with it and how
    to restore it (a truncated or foreign file, a cell that is not a number)."""
    if not path.is_file():
        raise DataError(f"data file {path} is missing: {RESTORE}")
    try:
        df = pd.read_csv(path)
    except (OSError, EOFError, UnicodeDecodeError, pd.errors.ParserError,
            pd.errors.EmptyDataError) as exc:
        what = ("is truncated" if isinstance(exc, EOFError) else
                "is not a gzip-compressed CSV" if isinstance(exc, OSError | UnicodeDecodeError)
                else f"cannot be parsed ({str(exc).splitlines()[0][:120]})")
        raise DataError(f"data file {path} {what}: {RESTORE}") from None
    missing = [c for c in ("time", *columns) if c not in df.columns]
    if missing:
        raise DataError(f"data file {path} lacks column(s) {', '.join(missing)}: {RESTORE}")
    try:
        idx = pd.to_datetime(df["time"], format="ISO8601")
    except (ValueError, TypeError):
        raise DataError(f"data file {path} has a time that is not ISO 8601: {RESTORE}") from None
    df = df.set_index(pd.DatetimeIndex(idx).tz_localize(None) if idx.dt.tz is None
                      else pd.DatetimeIndex(idx))
    bad = [c for c in columns if not pd.api.types.is_numeric_dtype(df[c])]
    if bad:
        col = bad[0]
        row = int(pd.to_numeric(df[col], errors="coerce").isna().to_numpy().argmax())
        raise DataError(f"data file {path}: column {col} has a cell that is not a number "
                        f"({df[col].iloc[row]!r} at {df.index[row]}): {RESTORE}")
    return df[list(columns)].astype(float)


def seconds(ts: pd.DatetimeIndex) -> np.ndarray:
    """Seconds since 1970 of naive timestamps (independent of pandas' time unit)."""
    return np.asarray((ts - pd.Timestamp("1970-01-01")) / pd.Timedelta(seconds=1), dtype=float)


def check_series(s: pd.Series, name: str, freq: pd.Timedelta) -> None:
    """No NaN, strictly increasing, no gaps at the expected frequency."""
    if s.isna().any():
        raise DataError(f"{name} has {int(s.isna().sum())} missing (NaN) values, first at "
                        f"{s.index[s.isna().argmax()]}")
    steps = np.diff(seconds(s.index))
    if len(steps) and (steps.min() <= 0):
        raise DataError(f"{name} timestamps are not strictly increasing")
    gaps = np.flatnonzero(steps != freq.total_seconds())
    if len(gaps):
        i = gaps[0]
        raise DataError(f"{name} has a gap or irregular step after {s.index[i]} "
                        f"(next sample {s.index[i + 1]}, expected every {freq})")


@dataclass
class MicrogridData:
    """PV availability and load for the simulation, from the shipped extracts.

    Parameters
    ----------
    start:
        Simulated start, local standard time at the PV site (UTC-7), e.g.
        ``"2012-05-15 00:00"``.
    load_scale:
        pu per unit of the summed normalised household profiles.
    p_PV_peak:
        PV rating in pu at 1000 W/m^2.
    """

    start: str = "2012-05-15 00:00"
    load_scale: float = 0.9
    p_PV_peak: float = 4.0
    data_dir: Path = DATA_DIR

    def __post_init__(self) -> None:
        try:
            self.t0 = pd.Timestamp(self.start)
        except (ValueError, TypeError):
            raise DataError(f"start = {self.start!r} is not a date and time "
                            "(e.g. '2012-05-15 00:00')") from None
        if self.t0.tzinfo is not None:
            self.t0 = self.t0.tz_convert("-07:00").tz_localize(None)
        if not (self.load_scale > 0):
            raise DataError(f"load_scale = {self.load_scale} must be > 0")
        if not (self.p_PV_peak > 0):
            raise DataError(f"p_PV_peak = {self.p_PV_peak} must be > 0")
        g = _read(Path(self.data_dir) / GHI_FILE, ("ghi_W_m2", "ghi_clear_W_m2"))
        g.index = g.index.tz_convert("-07:00").tz_localize(None)
        load = _read(Path(self.data_dir) / LOAD_FILE, HOUSEHOLDS)
        load.index = load.index.tz_convert("+01:00").tz_localize(None)
        check_series(g["ghi_W_m2"], "GHI", pd.Timedelta("30min"))
        for c in HOUSEHOLDS:
            check_series(load[c], f"load {c}", pd.Timedelta("15min"))
        self.ghi = g["ghi_W_m2"]
        self.ghi_clear = g["ghi_clear_W_m2"]
        self.load_raw = load.sum(axis=1)
        self._g_t = seconds(self.ghi.index)
        self._l_t = seconds(self.load_raw.index)

    # -- time mapping ------------------------------------------------------------------
    def timestamp(self, t: float | np.ndarray) -> pd.DatetimeIndex:
        """Simulated seconds since start -> local standard time at the PV site."""
        return pd.DatetimeIndex(self.t0 + pd.to_timedelta(np.atleast_1d(t), unit="s"))

    def _load_time(self, ts: pd.DatetimeIndex) -> np.ndarray:
        """Same day of year and time of day in 2016 (the load's own year)."""
        tod = (ts - ts.normalize()).to_numpy()
        base = pd.Timestamp("2016-01-01") + pd.to_timedelta(ts.day_of_year - 1, unit="D")
        return seconds(pd.DatetimeIndex(base + tod))

    def _check_range(self, ts: pd.DatetimeIndex, what: str) -> None:
        lo, hi = self.ghi.index[0], self.ghi.index[-1]
        if ts.min() < lo or ts.max() > hi:
            raise DataError(f"{what} {ts.min()} .. {ts.max()} lies outside the irradiance "
                            f"data ({lo} .. {hi}, local standard time UTC-7)")

    # -- signals for the plant -------------------------------------------------------------
    def pv_available(self, t: float | np.ndarray) -> np.ndarray:
        """w_PV(t) in pu, linear between the 30 min GHI samples."""
        ts = self.timestamp(t)
        self._check_range(ts, "simulated time")
        ghi = np.interp(seconds(ts), self._g_t, self.ghi.to_numpy())
        return self.p_PV_peak * np.maximum(ghi, 0.0) / 1000.0

    def load(self, t: float | np.ndarray) -> np.ndarray:
        """w_L(t) in pu, linear between the 15 min load samples."""
        lt = self._load_time(self.timestamp(t))
        return self.load_scale * np.interp(lt, self._l_t, self.load_raw.to_numpy())

    # -- interval means for forecasting and judging --------------------------------------
    def interval_means(self, k0: int, n: int, dT: float) -> dict[str, np.ndarray]:
        """Means over MPC intervals k0 .. k0+n-1 of length dT hours (k = 0 starts at
        ``start``; k0 may be negative for training) of w_PV, w_L, GHI and clear-sky GHI.

        The signals are piecewise linear between their samples, so the means are
        exact: the integral of the interpolant between any two instants is
        evaluated in closed form, whatever dT and the start's offset to the samples."""
        L = dT * 3600.0
        a = (k0 + np.arange(n)) * L
        b = a + L
        ts = self.timestamp(np.concatenate([a, b]))
        self._check_range(ts, "requested window")
        sa, sb = seconds(ts[:n]), seconds(ts[n:])
        ghi_k = np.maximum(self.ghi.to_numpy(), 0.0)

        def mean(knots_t, knots_y, lo, hi):
            return (_integral(knots_t, knots_y, hi) - _integral(knots_t, knots_y, lo)) / L

        ghi = mean(self._g_t, ghi_k, sa, sb)
        clear = mean(self._g_t, self.ghi_clear.to_numpy(), sa, sb)
        # load time jumps at some midnights (the day-of-year mapping to 2016): split each
        # interval at the first midnight inside it (dT <= 24 h, so there is at most one)
        day = 86400.0
        mid = (np.floor(sa / day) + 1) * day
        split = mid < sb
        la = self._load_time(ts[:n])
        lm = self._load_time(self.timestamp(a + (mid - sa)))
        y = self.load_raw.to_numpy()
        first_end = np.where(split, la + (mid - sa), la + L)
        w_l = _integral(self._l_t, y, first_end) - _integral(self._l_t, y, la)
        w_l += np.where(split, _integral(self._l_t, y, lm + (sb - mid))
                        - _integral(self._l_t, y, lm), 0.0)
        return {"ghi": ghi, "ghi_clear": clear, "w_PV": self.p_PV_peak * ghi / 1000.0,
                "w_L": self.load_scale * w_l / L}


def _integral(tk: np.ndarray, yk: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Integral from tk[0] to t of the linear interpolant of (tk, yk), exact."""
    cum = np.concatenate([[0.0], np.cumsum(np.diff(tk) * (yk[1:] + yk[:-1]) / 2.0)])
    i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
    return cum[i] + (t - tk[i]) * (yk[i] + np.interp(t, tk, yk)) / 2.0
