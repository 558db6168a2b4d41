"""The real data behind the study: PV availability and load, as the plant sees them.

A run reads two series, PV and load. By default they are the shipped extracts
(``data/NOTICE.md``): NREL NSRDB PSM3 GHI for Golden CO, 30 min,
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

A user's own series replace either (``[data.pv]``, ``[data.load]``:
:class:`sitedata.sources.Source`), from CSV or Parquet files in any time zone
and at any step from 1 min to 1 h; irradiance becomes PV power by the same
linear law or by pvlib's PVWatts model of a ``[data.pv_system]``
(:mod:`sitedata.pvmodel`). Simulated time is then local standard time of the
PV file's zone (or ``utc_offset``); a series is read at the same instant
(``align = "instant"``) or, like the shipped load, at the same day of year and
time of day in its own year and local standard time (``"day_of_year"``).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from . import pvmodel
from .sources import DataError, PVSystem, Samples, Source, offset_text, read, standard_offset, zone


def find_data_dir() -> Path:
    """The real data extracts and their NOTICE: the repository's ``data/`` in a
    checkout (and an editable install), else the package data
    ``sitedata._data`` of an installed wheel (``pyproject.toml`` maps ``data/``
    there; a namespace package, so its folder comes from its import spec)."""
    repo = Path(__file__).resolve().parent.parent
    if (repo / "pyproject.toml").is_file() and (repo / "data").is_dir():
        return repo / "data"
    spec = importlib.util.find_spec("sitedata._data")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("the package data sitedata._data is missing: reinstall "
                                "droopmpc")
    return Path(next(iter(spec.submodule_search_locations)))


DATA_DIR = find_data_dir()
GHI_FILE = "nsrdb_golden_ghi_30min.csv.gz"
LOAD_FILE = "simbench_h0_load_15min.csv.gz"
HOUSEHOLDS = ("H0-A", "H0-B", "H0-C", "H0-G", "H0-H", "H0-L")
STEP = pd.Timedelta("30min")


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


DAY = 86400.0


@dataclass(frozen=True)
class Signal:
    """One series as the study reads it: knots (seconds on the signal's own axis,
    values in its raw unit), linear between them, and the law from raw to pu.

    ``year0`` is None for a series read at the simulated instant: its axis is then
    the run's clock, naive seconds since 1970. Otherwise the series is a profile
    read at the same day of year and time of day: its axis is its own local
    standard time and ``year0`` the first day of its year there."""

    name: str                        # "[data.pv]", "the irradiance data", ...
    t: np.ndarray
    y: np.ndarray
    to_pu: Callable[[np.ndarray], np.ndarray]
    year0: pd.Timestamp | None = None
    ndays: int = 366
    step: float = 0.0                # s between knots
    where: str = ""                  # its span, for messages

    def axis(self, ts: pd.DatetimeIndex) -> np.ndarray:
        """Run-clock timestamps -> seconds on this signal's axis."""
        if self.year0 is None:
            return seconds(ts)
        tod = (ts - ts.normalize()).to_numpy()
        # a profile of a 365-day year reads its 31 December again on the 366th day
        doy = np.minimum(np.asarray(ts.day_of_year), self.ndays)
        base = self.year0 + pd.to_timedelta(doy - 1, unit="D")
        return seconds(pd.DatetimeIndex(base + tod))

    def at(self, ts: pd.DatetimeIndex) -> np.ndarray:
        return np.interp(self.axis(ts), self.t, self.y)

    def integral(self, a: np.ndarray, ts: Callable[[np.ndarray], pd.DatetimeIndex],
                 L: float) -> np.ndarray:
        """Integral of the interpolant over [a, a + L] (simulated seconds; ``ts`` maps
        them to run-clock timestamps), exact. A profile's axis jumps at midnights,
        so an interval is split at the first midnight inside it (L <= 24 h)."""
        y = self.y
        if self.year0 is None:
            sa, sb = self.axis(ts(a)), self.axis(ts(a + L))
            return interpolant_integral(self.t, y, sb) - interpolant_integral(self.t, y, sa)
        t_a = ts(a)
        sa = seconds(t_a)
        sb = sa + L
        mid = (np.floor(sa / DAY) + 1) * DAY
        split = mid < sb
        la = self.axis(t_a)
        lm = self.axis(ts(a + (mid - sa)))
        first_end = np.where(split, la + (mid - sa), la + L)
        w = interpolant_integral(self.t, y, first_end) - interpolant_integral(self.t, y, la)
        return w + np.where(split, interpolant_integral(self.t, y, lm + (sb - mid))
                            - interpolant_integral(self.t, y, lm), 0.0)

    def check(self, ts: pd.DatetimeIndex, need: str) -> None:
        """Refuse a window (from the first to the last of ``ts``) outside the knots (a
        profile may hold its last value one step), naming the span needed and the
        span present."""
        ts = pd.DatetimeIndex([ts.min(), ts.max()])
        x = self.axis(ts)
        hold = self.step if self.year0 is not None else 0.0
        if x.min() < self.t[0] or x.max() > self.t[-1] + hold:
            raise DataError(f"{need} {ts.min():%Y-%m-%d %H:%M} .. {ts.max():%Y-%m-%d %H:%M}"
                            f", outside {self.name}, which covers {self.where}")


@dataclass
class MicrogridData:
    """PV availability and load for the simulation: the shipped extracts, or the
    user's series of ``pv`` and ``load``.

    Parameters
    ----------
    start:
        Simulated start in the run's clock: local standard time at the PV site
        (UTC-7 for the shipped data), e.g. ``"2012-05-15 00:00"``.
    load_scale:
        pu per unit of the summed normalised household profiles (shipped load).
    p_PV_peak:
        PV rating in pu at 1000 W/m^2 (shipped irradiance).
    pv_source, load_source:
        A user's series (:class:`sitedata.sources.Source`) in place of the shipped one.
    pv_system:
        The PV plant of an irradiance source with ``model = "pvwatts"``; for a PV
        power source only its location is read (the night mask of the forecasts).
    base_kW:
        The study's base power: kW, W and MW values are divided by it.
    utc_offset:
        The run's clock, ``"+HH:MM"``; empty: the PV site's standard time (UTC-7
        for the shipped irradiance, the PV file's zone otherwise).
    base_dir:
        Where relative file names are found (the configuration file's folder).
    """

    start: str = "2012-05-15 00:00"
    load_scale: float = 0.9
    p_PV_peak: float = 4.0
    data_dir: Path = DATA_DIR
    pv_source: Source | None = None
    load_source: Source | None = None
    pv_system: PVSystem | None = None
    base_kW: float = 10.0
    utc_offset: str = ""
    base_dir: Path | None = None
    sources: dict = field(default_factory=dict, init=False)

    def __post_init__(self) -> None:
        try:
            t0 = pd.Timestamp(self.start)
        except (ValueError, TypeError):
            raise DataError(f"start = {self.start!r} is not a date and time "
                            "(e.g. '2012-05-15 00:00')") from None
        if not (self.load_scale > 0):
            raise DataError(f"load_scale = {self.load_scale} must be > 0")
        if not (self.p_PV_peak > 0):
            raise DataError(f"p_PV_peak = {self.p_PV_peak} must be > 0")
        pv_samples = (read(self.pv_source, "[data.pv]", self.base_kW, self.base_dir)
                      if self.pv_source else None)
        load_samples = (read(self.load_source, "[data.load]", self.base_kW, self.base_dir)
                        if self.load_source else None)
        if self.utc_offset:
            clock = self.utc_offset
        elif pv_samples is not None:
            if not pv_samples.time_zone:
                raise DataError("[data.pv]: its timestamps mix UTC offsets and it names no "
                                "time_zone; set time_zone, or [data] utc_offset for the "
                                "run's clock")
            clock = offset_text(standard_offset(pv_samples.time_zone))
        else:
            clock = "-07:00"
        self.clock = clock
        self.t0 = t0.tz_convert(clock).tz_localize(None) if t0.tzinfo is not None else t0
        if pv_samples is None:
            self._shipped_pv()
        else:
            self._user_pv(pv_samples)
        if load_samples is None:
            self._shipped_load()
        else:
            self.load_signal = self._signal(load_samples, self.load_source, "[data.load]")

    def check_peak(self, signal: Signal, limit: float, what: str) -> None:
        """Refuse a series whose largest value in pu exceeds ``limit`` (what the plant
        accepts as ``what``), naming the file, its row and the likely causes."""
        pu = signal.to_pu(signal.y)
        i = int(np.argmax(pu))
        if not pu[i] > limit:
            return
        when = pd.Timestamp(signal.t[i], unit="s")
        s = self.sources.get(signal.name)
        src = self.pv_source if signal.name == "[data.pv]" else self.load_source
        if s is not None and s.rows is not None and s.rows[i] >= 0 and src is not None:
            where = f"{Path(src.file).name} row {int(s.rows[i]) + 1} ({when:%Y-%m-%d %H:%M})"
        else:
            where = f"{when:%Y-%m-%d %H:%M}"
        raise DataError(f"{signal.name}: {where} is {pu[i]:.6g} pu after its unit, scale "
                        f"and [data] base_kW = {self.base_kW:g}; the plant takes {what} in "
                        f"[0, {limit:g}] pu. Is the file's unit right (a file in W declared "
                        "kW is 1000 times too large), and base_kW the study's base power?")

    # -- the series ---------------------------------------------------------------------
    def _shipped_pv(self) -> None:
        g = _read(Path(self.data_dir) / GHI_FILE, ("ghi_W_m2", "ghi_clear_W_m2"))
        g.index = g.index.tz_convert(self.clock).tz_localize(None)
        check_series(g["ghi_W_m2"], "GHI", pd.Timedelta("30min"))
        self.ghi = g["ghi_W_m2"]
        self.ghi_clear = g["ghi_clear_W_m2"]
        t = seconds(self.ghi.index)
        where = (f"{self.ghi.index[0]:%Y-%m-%d %H:%M} .. {self.ghi.index[-1]:%Y-%m-%d %H:%M}"
                 f", local standard time UTC{self.clock}")
        peak = self.p_PV_peak
        self.pv_signal = Signal("the irradiance data", t, np.maximum(self.ghi.to_numpy(), 0.0),
                                lambda x: peak * x / 1000.0, step=1800.0, where=where)
        self.clear_signal = replace(self.pv_signal, y=self.ghi_clear.to_numpy(),
                                    to_pu=lambda x: x)

    def _shipped_load(self) -> None:
        load = _read(Path(self.data_dir) / LOAD_FILE, HOUSEHOLDS)
        load.index = load.index.tz_convert("+01:00").tz_localize(None)
        for c in HOUSEHOLDS:
            check_series(load[c], f"load {c}", pd.Timedelta("15min"))
        self.load_raw = load.sum(axis=1)
        scale = self.load_scale
        self.load_signal = Signal(
            "the load data", seconds(self.load_raw.index), self.load_raw.to_numpy(),
            lambda x: scale * x, year0=pd.Timestamp("2016-01-01"), ndays=366, step=900.0,
            where="2016, read at the same day of year and time of day")

    def _signal(self, s: Samples, src: Source, name: str) -> Signal:
        """The knots of a user's series on the run's clock (or its own year)."""
        scale = src.scale
        to_pu = ((lambda x: src.p_peak * x / 1000.0 * scale) if src.quantity == "irradiance"
                 and src.model == "linear" else (lambda x: scale * x))
        self.sources[name] = s
        if src.align == "instant":
            local = s.times.tz_convert(zone(self.clock)).tz_localize(None)
            where = (f"{local[0]:%Y-%m-%d %H:%M} .. {local[-1]:%Y-%m-%d %H:%M} (UTC"
                     f"{self.clock}, the run's clock)")
            return Signal(name, seconds(local), s.values, to_pu, step=s.step.total_seconds(),
                          where=where)
        if not s.time_zone:
            raise DataError(f"{name}: align = \"day_of_year\" reads the profile in its local "
                            "standard time: set its time_zone")
        std = standard_offset(s.time_zone)
        local = (s.times.tz_convert("UTC").tz_localize(None) + std)
        year = local[0].year
        year0 = pd.Timestamp(f"{year}-01-01")
        ndays = pd.Timestamp(f"{year}-12-31").day_of_year
        where = (f"{local[0]:%Y-%m-%d %H:%M} .. {local[-1]:%Y-%m-%d %H:%M} (its local "
                 "standard time)")
        sig = Signal(name, seconds(local), s.values, to_pu, year0=year0, ndays=ndays,
                     step=s.step.total_seconds(), where=where)
        end = year0 + pd.Timedelta(days=ndays) - s.step
        if local[0] > year0 or local[-1] < end - pd.Timedelta(seconds=1):
            raise DataError(f"{name}: align = \"day_of_year\" needs one whole year of the "
                            f"profile, {year0:%Y-%m-%d %H:%M} .. {end:%Y-%m-%d %H:%M} in its "
                            f"local standard time; the file covers {where}")
        return sig

    def _user_pv(self, s: Samples) -> None:
        src, name = self.pv_source, "[data.pv]"
        # the sun's position at the samples, for the check, PVWatts and the night mask
        sun = (pvmodel.solar_zenith(s.times, self.pv_system) if self.pv_system is not None
               else None)
        if sun is not None:  # the file's own values against the sun there
            why = pvmodel.sun_mismatch(s.times, s.values, self.pv_system, sun)
            if why:
                raise DataError(f"{name}: {Path(src.file).name}: {why}")
        if src.quantity == "irradiance" and src.model == "pvwatts":
            if self.pv_system is None:
                raise DataError("[data.pv] model = \"pvwatts\" needs a [data.pv_system] "
                                "table (latitude, longitude, tilt, azimuth, dc_kW, ac_kW)")
            ex = s.extra
            power = pvmodel.ac_power(s.times, s.values, self.pv_system, self.base_kW,
                                     ex.get("temperature"), ex.get("wind"), ex.get("dni"),
                                     ex.get("dhi"), sun)
            s = Samples(s.times, power, ex, s.step, s.time_zone, s.filled, s.clipped,
                        s.sha256, s.rows)
        self.pv_signal = self._signal(s, src, name)
        mask = None
        if "clear_sky" in s.extra:
            mask = s.extra["clear_sky"]
        elif self.pv_system is not None:
            mask = pvmodel.sun_up(s.times, self.pv_system, sun)
        self.clear_signal = (None if mask is None else
                             replace(self.pv_signal, y=mask, to_pu=lambda x: x))

    def summary(self) -> dict[str, dict]:
        """What was read from each user file: its digest, span, step, zone, the samples
        filled across gaps and the PV values clipped at zero (a run's provenance)."""
        srcs = {"[data.pv]": self.pv_source, "[data.load]": self.load_source}
        return {name: {"file": str(srcs[name].file), "sha256": s.sha256,
                       "first": str(s.times[0]), "last": str(s.times[-1]),
                       "step_s": s.step.total_seconds(), "time_zone": s.time_zone,
                       "samples": len(s.values), "filled": s.filled, "clipped": s.clipped}
                for name, s in self.sources.items()}

    # -- time mapping ------------------------------------------------------------------
    def timestamp(self, t: float | np.ndarray) -> pd.DatetimeIndex:
        """Simulated seconds since start -> the run's clock (local standard time)."""
        return pd.DatetimeIndex(self.t0 + pd.to_timedelta(np.atleast_1d(t), unit="s"))

    # -- signals for the plant -------------------------------------------------------------
    def pv_available(self, t: float | np.ndarray) -> np.ndarray:
        """w_PV(t) in pu, linear between the samples."""
        ts = self.timestamp(t)
        self.pv_signal.check(ts, "simulated time")
        return self.pv_signal.to_pu(np.maximum(self.pv_signal.at(ts), 0.0))

    def load(self, t: float | np.ndarray) -> np.ndarray:
        """w_L(t) in pu, linear between the samples."""
        ts = self.timestamp(t)
        self.load_signal.check(ts, "simulated time")
        return self.load_signal.to_pu(self.load_signal.at(ts))

    def pv_to_pu(self, raw: np.ndarray) -> np.ndarray:
        """The PV series' own unit (W/m^2 of irradiance, or pu) -> PV availability in pu."""
        return self.pv_signal.to_pu(raw)

    # -- interval means for forecasting and judging --------------------------------------
    def interval_means(self, k0: int, n: int, dT: float) -> dict[str, np.ndarray]:
        """Means over MPC intervals k0 .. k0+n-1 of length dT hours (k = 0 starts at
        ``start``; k0 may be negative for training) of w_PV and w_L in pu, of the PV
        series in its own unit (``pv_raw``: irradiance or pu) and of its night mask
        (``clear``: clear-sky irradiance or the sun's elevation; None without one).

        The signals are piecewise linear between their samples, so the means are
        exact: the integral of the interpolant between any two instants is
        evaluated in closed form, whatever dT and the start's offset to the samples."""
        L = dT * 3600.0
        a = (k0 + np.arange(n)) * L
        ts = self.timestamp(np.concatenate([a, a + L]))
        need = ("the run needs, with the forecasts' training window before it and the "
                "horizon after it,")
        for sig in (self.pv_signal, self.load_signal):
            sig.check(ts, need)
        raw = self.pv_signal.integral(a, self.timestamp, L) / L
        clear = (None if self.clear_signal is None else
                 self.clear_signal.integral(a, self.timestamp, L) / L)
        w_l = self.load_signal.integral(a, self.timestamp, L)
        # a load's law is a factor, applied before the division as the shipped
        # path always has (load_scale * w / L), so its means stay bit for bit
        return {"pv_raw": raw, "clear": clear, "w_PV": self.pv_to_pu(raw),
                "w_L": self.load_signal.to_pu(w_l) / L}


def interpolant_integral(tk: np.ndarray, yk: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Integral from tk[0] to t of the linear interpolant of (tk, yk), exact."""
    cum = np.concatenate([[0.0], np.cumsum(np.diff(tk) * (yk[1:] + yk[:-1]) / 2.0)])
    i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
    return cum[i] + (t - tk[i]) * (yk[i] + np.interp(t, tk, yk)) / 2.0
