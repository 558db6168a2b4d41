"""A user's PV and load series: read from CSV or Parquet, checked, put on one clock.

A :class:`Source` names a file and how to read it; :func:`read` turns it into
:class:`Samples`: strictly increasing instants, a regular step and a value per
instant in the study's quantity (pu of power, or W/m^2 of irradiance). Every
way a file can be unfit is refused by a :class:`~sitedata.data.DataError`
naming the file, the key or row, and what is allowed; nothing is guessed:

- time: ISO 8601 text (or a Parquet timestamp column); with a UTC offset in the
  text, or local clock time in ``time_zone`` (an IANA name such as
  ``"Europe/Berlin"``, or a fixed offset ``"+01:00"``). In local time with
  daylight saving the missing spring hour is simply absent and the repeated
  autumn hour is told apart by its order (its first pass is summer time); a
  local time that cannot be placed (a repeated hour that appears once, a time
  inside the missing hour) is refused;
- step: any regular step from 1 min to 1 h; a missing sample or a NaN cell is a
  gap, refused unless ``max_gap_minutes`` admits it, then filled by linear
  interpolation and counted (:attr:`Samples.filled`);
- values: numbers; a load below zero is refused, PV below zero (an inverter's
  standby draw) is clipped to zero and counted;
- a value that is a mean over its step (``stamp = "start"`` or ``"end"``: the
  label opens or closes the interval) is placed at the interval's middle.
"""

from __future__ import annotations

import hashlib
import io
import re
import zoneinfo
from dataclasses import dataclass, fields
from datetime import timedelta, timezone
from pathlib import Path

import numpy as np
import pandas as pd


class DataError(ValueError):
    """The data cannot serve the request; the message says what is wrong."""


QUANTITIES = {"power": ("pu", "W", "kW", "MW"), "irradiance": ("W/m2",)}
STAMPS = ("instant", "start", "end")
ALIGNS = ("instant", "day_of_year")
PV_MODELS = ("linear", "pvwatts")
MIN_STEP, MAX_STEP = 60.0, 3600.0  # s: the sampling steps a file may have
OFFSET = re.compile(r"^[+-](\d\d):(\d\d)$")
_HAS_OFFSET = re.compile(r"(?:Z|[+-]\d\d:?\d\d)$")
_OFFSET_PART = re.compile(r"(Z|[+-]\d\d:?\d\d)$")


def _check(cond: bool, where: str, key: str, value: object, allowed: str) -> None:
    if not cond:
        raise DataError(f"[{where}] {key} = {value!r} {allowed}")


def _number(where: str, key: str, value: object, lo: float, hi: float,
            lo_open: bool = False) -> None:
    ok = (isinstance(value, int | float) and not isinstance(value, bool)
          and np.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi)
    _check(ok, where, key, value, f"must be a number in {'(' if lo_open else '['}{lo:g}, "
           f"{hi:g}]")


def standard_offset(time_zone: str) -> pd.Timedelta:
    """The UTC offset of standard (winter) time in ``time_zone``: a fixed offset is
    its own; an IANA zone's is its offset without daylight saving in January."""
    m = OFFSET.match(time_zone)
    if m or time_zone in ("UTC", "Z"):
        return pd.Timedelta(0) if not m else (1 if time_zone[0] == "+" else -1) * pd.Timedelta(
            hours=int(m.group(1)), minutes=int(m.group(2)))
    ts = pd.Timestamp("2001-01-15", tz=time_zone)
    return pd.Timedelta(ts.utcoffset() - ts.dst())


def check_time_zone(where: str, key: str, value: str) -> None:
    m = OFFSET.match(value)
    if m:
        ok = int(m.group(1)) <= 14 and int(m.group(2)) < 60
    elif value in ("UTC", "Z"):
        ok = True
    else:
        try:
            zoneinfo.ZoneInfo(value)
            ok = bool(value)
        except (zoneinfo.ZoneInfoNotFoundError, ValueError, TypeError):
            ok = False
    _check(ok, where, key, value, "must be an IANA time zone (e.g. \"Europe/Berlin\"), "
           "\"UTC\" or a fixed offset \"+HH:MM\"")


@dataclass(frozen=True)
class Source:
    """Where one series (``[data.pv]`` or ``[data.load]``) comes from and how to read it."""

    file: str
    value_column: str
    time_column: str = "time"
    time_zone: str = ""          # "" when every timestamp carries its UTC offset
    quantity: str = "power"      # power | irradiance (PV only)
    unit: str = "pu"             # pu | W | kW | MW for power, W/m2 for irradiance
    scale: float = 1.0           # factor on the values (after the unit)
    max_gap_minutes: float = 0.0
    stamp: str = "instant"       # instant | start | end: what instant a value belongs to
    align: str = "instant"       # instant | day_of_year
    model: str = "linear"        # irradiance to PV power: linear | pvwatts
    p_peak: float = 4.0          # linear model: pu at 1000 W/m^2
    clear_sky_column: str = ""   # irradiance: clear-sky GHI (night when it is 0)
    temperature_column: str = ""  # pvwatts: air temperature, deg C
    wind_column: str = ""        # pvwatts: wind speed at 10 m, m/s
    dni_column: str = ""         # pvwatts: beam irradiance; without it, Erbs from GHI
    dhi_column: str = ""

    def validate(self, where: str) -> None:
        """Refuse a value no file could make right (one line naming ``[where] key``)."""
        for key in ("file", "value_column", "time_column"):
            v = getattr(self, key)
            _check(isinstance(v, str) and v.strip() != "", where, key, v,
                   "must be a non-empty string")
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(f.default, str) or f.name in ("file", "value_column"):
                _check(isinstance(v, str), where, f.name, v, "must be a string")
        if self.time_zone:
            check_time_zone(where, "time_zone", self.time_zone)
        allowed = QUANTITIES if where.endswith("pv") else {"power": QUANTITIES["power"]}
        _check(self.quantity in allowed, where, "quantity", self.quantity,
               f"must be one of {', '.join(allowed)}")
        units = QUANTITIES[self.quantity]
        _check(self.unit in units, where, "unit", self.unit,
               f"is not a unit of {self.quantity}: allowed {', '.join(units)}")
        _number(where, "scale", self.scale, 0.0, 1e6, lo_open=True)
        _number(where, "max_gap_minutes", self.max_gap_minutes, 0.0, 10080.0)
        _number(where, "p_peak", self.p_peak, 0.0, 100.0, lo_open=True)
        _check(self.stamp in STAMPS, where, "stamp", self.stamp,
               f"must be one of {', '.join(STAMPS)}")
        _check(self.align in ALIGNS, where, "align", self.align,
               f"must be one of {', '.join(ALIGNS)}")
        _check(self.model in PV_MODELS, where, "model", self.model,
               f"must be one of {', '.join(PV_MODELS)}")
        irr_only = ("model", "p_peak", "clear_sky_column", "temperature_column",
                    "wind_column", "dni_column", "dhi_column")
        default = {f.name: f.default for f in fields(self)}
        if self.quantity != "irradiance":
            for key in irr_only:
                _check(getattr(self, key) == default[key], where, key, getattr(self, key),
                       "applies to irradiance only (quantity = \"irradiance\")")
        if (self.quantity == "irradiance" and self.model != "linear"
                and self.p_peak != default["p_peak"]):
            raise DataError(f"[{where}] p_peak = {self.p_peak!r} is read by model = "
                            "\"linear\" only (the PV rating at 1000 W/m^2); model = "
                            f"{self.model!r} takes the plant's [data.pv_system]: remove it")
        if self.model != "pvwatts":
            for key in ("temperature_column", "wind_column", "dni_column", "dhi_column"):
                _check(getattr(self, key) == "", where, key, getattr(self, key),
                       "is read by model = \"pvwatts\" only")
        if bool(self.dni_column) != bool(self.dhi_column):
            raise DataError(f"[{where}] dni_column and dhi_column come together (or neither:"
                            " both are then found from GHI by the Erbs model)")

    @property
    def extra_columns(self) -> dict[str, str]:
        """The further columns read: role -> column name."""
        roles = {"clear_sky": self.clear_sky_column, "temperature": self.temperature_column,
                 "wind": self.wind_column, "dni": self.dni_column, "dhi": self.dhi_column}
        return {r: c for r, c in roles.items() if c}


@dataclass(frozen=True)
class Samples:
    """A series as read: instants (tz-aware, strictly increasing, regular ``step``),
    values in the study's quantity and the further columns by role."""

    times: pd.DatetimeIndex
    values: np.ndarray
    extra: dict[str, np.ndarray]
    step: pd.Timedelta
    time_zone: str          # the zone the file's local times are in, or the offset found
    filled: int             # samples filled across gaps (NaN cells and missing rows)
    clipped: int            # PV values below zero set to zero
    sha256: str
    rows: np.ndarray | None = None  # the file's data row (0: the first) of each sample, -1: filled


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# what pandas infers from a file name, for the bytes read from it
COMPRESSION = {".gz": "gzip", ".bz2": "bz2", ".zip": "zip", ".xz": "xz", ".zst": "zstd"}


def _table(path: Path, name: str) -> tuple[pd.DataFrame, str]:
    """The table of ``path`` and the SHA-256 of exactly the bytes it was parsed
    from (read once: a file rewritten meanwhile cannot give a digest of one
    version and values of another)."""
    if not path.is_file():
        raise DataError(f"{name} file {path} does not exist" if not path.exists()
                        else f"{name} file {path} is not a file")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise DataError(f"{name} file {path} cannot be read ({exc.strerror or exc})") from None
    if not raw:
        raise DataError(f"{name} file {path} is empty")
    digest = hashlib.sha256(raw).hexdigest()
    parquet = path.suffix.lower() in (".parquet", ".pq")
    try:
        if parquet:
            df = pd.read_parquet(io.BytesIO(raw))
        else:
            df = pd.read_csv(io.BytesIO(raw), dtype=str, keep_default_na=False,
                             compression=COMPRESSION.get(path.suffix.lower()))
    except (UnicodeDecodeError, pd.errors.ParserError, EOFError, OSError) as exc:
        kind = "Parquet" if parquet else "CSV (or gzip-compressed CSV)"
        raise DataError(f"{name} file {path} is not a readable {kind} file "
                        f"({type(exc).__name__})") from None
    except pd.errors.EmptyDataError:
        raise DataError(f"{name} file {path} is empty") from None
    except Exception as exc:  # pyarrow's errors are its own classes: one line each
        if parquet and type(exc).__module__.startswith("pyarrow"):
            raise DataError(f"{name} file {path} is not a readable Parquet file "
                            f"({str(exc).splitlines()[0][:100]})") from None
        raise
    if len(df) == 0:
        raise DataError(f"{name} file {path} has a header but no rows")
    if len(df) < 2:
        raise DataError(f"{name} file {path} has one row; a series needs two or more")
    return df, digest


def _times(col: pd.Series, src: Source, name: str, path: Path) -> tuple[pd.DatetimeIndex, str]:
    """Tz-aware instants of the time column, and the zone they are read in ("" where
    the file mixes offsets and names no zone: the instants are then in UTC)."""
    where = f"{name}: {path.name} column {src.time_column!r}"
    found = ""
    if pd.api.types.is_datetime64_any_dtype(col):
        idx = pd.DatetimeIndex(col)
        if idx.tz is not None:
            found = _zone_name(idx)
    else:
        text = col.astype(str).str.strip()
        has = text.str.contains(_HAS_OFFSET)
        if has.any() and not has.all():
            i = int((~has).to_numpy().argmax())
            if pd.isna(pd.to_datetime(text.iloc[i], format="ISO8601", errors="coerce")):
                raise DataError(f"{where}: row {i + 1} holds {text.iloc[i]!r}, not an ISO "
                                "8601 date and time (e.g. 2012-05-15T13:30 or 2012-05-15 "
                                "13:30+01:00)")
            raise DataError(f"{where}: some timestamps carry a UTC offset and some do not "
                            f"(row {i + 1}: {text.iloc[i]!r}); write them all one way")
        aware = bool(has.all())
        try:
            idx = pd.DatetimeIndex(pd.to_datetime(text, format="ISO8601", utc=aware))
        except (ValueError, TypeError):
            bad = pd.to_datetime(text, format="ISO8601", errors="coerce", utc=aware)
            i = int(np.asarray(pd.isna(bad)).argmax())
            raise DataError(f"{where}: row {i + 1} holds {text.iloc[i]!r}, not an ISO 8601 "
                            "date and time (e.g. 2012-05-15T13:30 or 2012-05-15 13:30+01:00)"
                            ) from None
        if aware:
            offsets = set(text.str.extract(_OFFSET_PART)[0].map(_colon))
            found = offsets.pop() if len(offsets) == 1 else ""
            found = "UTC" if found == "Z" else found
    if idx.isna().any():
        i = int(np.asarray(idx.isna()).argmax())
        raise DataError(f"{where}: row {i + 1} has no time")
    idx = idx.as_unit("ns")
    if idx.tz is None:
        if not src.time_zone:
            raise DataError(f"{where}: the timestamps carry no UTC offset; set time_zone "
                            "(an IANA name such as \"Europe/Berlin\", or \"+01:00\")")
        # local clock time: the repeated autumn hour is told apart by its order, so
        # the rows must be in order up to that hour's one step back
        back = np.flatnonzero(np.diff(idx.asi8) < -3600 * 10**9)
        if len(back):
            i = back[0]
            raise DataError(f"{name}: {path.name} timestamps are not in order: row {i + 2} "
                            f"({idx[i + 1]}) comes after row {i + 1} ({idx[i]})")
        try:
            idx = idx.tz_localize(zone(src.time_zone), ambiguous="infer",
                                  nonexistent="raise")
        except ValueError as exc:
            msg = str(exc).split(". Try")[0]
            raise DataError(f"{where}: a local time in {src.time_zone} cannot be placed: "
                            f"{msg}") from None
        return idx, src.time_zone
    tz = src.time_zone or found
    return (idx.tz_convert(zone(tz)) if tz else idx.tz_convert("UTC")), tz


def offset_text(off: pd.Timedelta) -> str:
    """A UTC offset as "+HH:MM" (the form ``time_zone`` and ``utc_offset`` take)."""
    minutes = int(round(off.total_seconds() / 60))
    sign = "-" if minutes < 0 else "+"
    return f"{sign}{abs(minutes) // 60:02d}:{abs(minutes) % 60:02d}"


def _zone_name(idx: pd.DatetimeIndex) -> str:
    """The zone of a tz-aware Parquet column: an IANA name or "+HH:MM"."""
    if isinstance(idx.tz, timezone):
        return offset_text(pd.Timedelta(idx[0].utcoffset()))
    return str(getattr(idx.tz, "key", None) or getattr(idx.tz, "zone", None) or idx.tz)


def _colon(z: str) -> str:
    return f"{z[:3]}:{z[3:]}" if isinstance(z, str) and re.match(r"^[+-]\d{4}$", z) else z


def zone(tz: str):
    """A pandas time zone for ``tz``: a fixed offset ("+HH:MM", "UTC") or an IANA zone."""
    if OFFSET.match(tz) or tz in ("UTC", "Z"):
        return timezone(timedelta(seconds=standard_offset(tz).total_seconds()))
    return tz


def _numbers(col: pd.Series, name: str, path: Path, column: str) -> np.ndarray:
    if pd.api.types.is_numeric_dtype(col) and not pd.api.types.is_bool_dtype(col):
        return col.to_numpy(dtype=float)
    text = col.astype(str).str.strip()
    empty = text.isin(["", "nan", "NaN", "NA", "null"])
    vals = pd.to_numeric(text.where(~empty, "nan"), errors="coerce")
    bad = vals.isna() & ~empty
    if bad.any():
        i = int(bad.to_numpy().argmax())
        raise DataError(f"{name}: {path.name} column {column!r} row {i + 1} holds "
                        f"{text.iloc[i]!r}, not a number")
    return vals.to_numpy(dtype=float)


# what weather can be, with some room (records: 1.4 kW/m^2 of GHI under cloud
# enhancement, -89 and +57 deg C, 113 m/s gusts): a value beyond is a unit or a
# column mistake, not weather
PHYSICAL = {
    "ghi": (-50.0, 1600.0, "W/m2", "a global horizontal irradiance"),
    "clear_sky": (0.0, 1600.0, "W/m2", "a clear-sky irradiance"),
    "dni": (-50.0, 1600.0, "W/m2", "a beam irradiance"),
    "dhi": (-50.0, 1000.0, "W/m2", "a diffuse irradiance"),
    "temperature": (-90.0, 70.0, "deg C", "an air temperature"),
    "wind": (0.0, 100.0, "m/s", "a wind speed"),
}


def _physical(values: np.ndarray, role: str, name: str, path: Path, column: str) -> None:
    lo, hi, unit, what = PHYSICAL[role]
    bad = np.flatnonzero(np.isfinite(values) & ((values < lo) | (values > hi)))
    if len(bad):
        i = int(bad[0])
        hint = {"temperature": " (in tenths of a degree, as TMY2 stores it, or in kelvin?)",
                "ghi": " (in another unit than W/m2?)", "wind": " (in km/h?)"}.get(role, "")
        raise DataError(f"{name}: {path.name} column {column!r} row {i + 1} holds "
                        f"{values[i]:g} {unit}, outside [{lo:g}, {hi:g}] {unit}, the range of "
                        f"{what}{hint}; {len(bad)} value(s) are outside it")


def read(src: Source, name: str, base_kW: float, base_dir: Path | None = None) -> Samples:
    """The checked samples of ``src`` (``name``: ``[data.pv]`` or ``[data.load]``)."""
    path = Path(src.file)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    df, digest = _table(path, name)
    cols = [src.time_column, src.value_column, *src.extra_columns.values()]
    missing = [c for c in cols if c not in df.columns]
    if missing:
        shown = ", ".join(map(repr, list(df.columns)[:12]))
        raise DataError(f"{name}: {path.name} has no column {missing[0]!r} (its columns: "
                        f"{shown}{' ...' if len(df.columns) > 12 else ''})")
    times, zone = _times(df[src.time_column], src, name, path)
    y = _numbers(df[src.value_column], name, path, src.value_column)
    extra = {r: _numbers(df[c], name, path, c) for r, c in src.extra_columns.items()}
    if src.quantity == "irradiance":
        _physical(y, "ghi", name, path, src.value_column)
    for role, col in src.extra_columns.items():
        _physical(extra[role], role, name, path, col)
    for arr, col in ((y, src.value_column), *((extra[r], c) for r, c in
                                               src.extra_columns.items())):
        if np.isinf(arr).any():
            i = int(np.isinf(arr).argmax())
            raise DataError(f"{name}: {path.name} column {col!r} row {i + 1} is infinite")
    ns = times.asi8  # ns since 1970 UTC
    d = np.diff(ns)
    dup = np.flatnonzero(d == 0)
    if len(dup):
        i = dup[0]
        raise DataError(f"{name}: {path.name} has the instant {times[i + 1]} twice (rows "
                        f"{i + 1} and {i + 2})")
    back = np.flatnonzero(d < 0)
    if len(back):
        i = back[0]
        raise DataError(f"{name}: {path.name} timestamps are not in order: row {i + 2} "
                        f"({times[i + 1]}) comes after row {i + 1} ({times[i]})")
    step_ns = int(np.median(d))
    if not MIN_STEP * 1e9 <= step_ns <= MAX_STEP * 1e9 or step_ns % 10**9:
        raise DataError(f"{name}: {path.name} has a sampling step of {step_ns / 6e10:g} min; "
                        "allowed: whole seconds from 1 min to 1 h")
    odd = np.flatnonzero(d % step_ns)
    if len(odd):
        i = odd[0]
        raise DataError(f"{name}: {path.name} is not sampled on a regular "
                        f"{step_ns / 6e10:g} min grid: {times[i]} to {times[i + 1]}")
    # the regular grid, missing rows and NaN cells as NaN; leading/trailing NaN dropped
    k = (ns - ns[0]) // step_ns
    n = int(k[-1]) + 1
    full = np.full(n, np.nan)
    full[k] = y
    rows = np.full(n, -1)
    rows[k] = np.arange(len(k))
    extra_full = {}
    for r, arr in extra.items():
        extra_full[r] = np.full(n, np.nan)
        extra_full[r][k] = arr
    ok = np.isfinite(full)
    for arr in extra_full.values():
        ok &= np.isfinite(arr)
    if not ok.any():
        raise DataError(f"{name}: {path.name} column {src.value_column!r} has no values")
    first, last = int(ok.argmax()), n - 1 - int(ok[::-1].argmax())
    sl = slice(first, last + 1)
    full, ok, rows = full[sl], ok[sl], rows[sl]
    extra_full = {r: a[sl] for r, a in extra_full.items()}
    grid = pd.DatetimeIndex(pd.to_datetime(ns[0] + (first + np.arange(len(full))) * step_ns,
                                           unit="ns", utc=True)).tz_convert(times.tz)
    filled = 0
    if not ok.all():
        big = [g for g in _runs(~ok) if g[1] * step_ns / 6e10 > src.max_gap_minutes]
        if big:
            start, size = big[0]
            raise DataError(f"{name}: {path.name} has a gap of {size * step_ns / 6e10:g} min "
                            f"({size} missing sample{'s' if size > 1 else ''}) from "
                            f"{grid[start]}; max_gap_minutes = {src.max_gap_minutes:g} fills "
                            "gaps up to that length by linear interpolation")
        i = np.arange(len(full))
        full = np.interp(i, i[ok], full[ok])
        extra_full = {r: np.interp(i, i[ok], a[ok]) for r, a in extra_full.items()}
        filled = int((~ok).sum())
    factor = {"pu": 1.0, "W": 1e-3 / base_kW, "kW": 1.0 / base_kW, "MW": 1e3 / base_kW,
              "W/m2": 1.0}[src.unit]
    values = full * factor if factor != 1.0 else full  # scale: applied by the reader
    clipped = 0
    if name.endswith("load]"):
        if (values < 0).any():
            i = int((values < 0).argmax())
            raise DataError(f"{name}: {path.name} column {src.value_column!r} has a negative"
                            f" load ({full[i]:g} at {grid[i]}); a load is >= 0")
    else:
        clipped = int((values < 0).sum())
        values = np.maximum(values, 0.0) if clipped else values
    step = pd.Timedelta(step_ns, unit="ns")
    shift = {"instant": 0, "start": 1, "end": -1}[src.stamp]
    if shift:
        grid = grid + shift * step / 2
    return Samples(grid, values, extra_full, step, zone, filled, clipped, digest, rows)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of each run of True in ``mask``."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), (ends - starts).tolist(), strict=True))


@dataclass(frozen=True)
class PVSystem:
    """``[data.pv_system]``: the PV plant behind an irradiance source with
    ``model = "pvwatts"`` (:mod:`sitedata.pvmodel`)."""

    latitude: float
    longitude: float
    altitude: float = 0.0          # m
    tilt: float = 20.0             # deg from horizontal
    azimuth: float = 180.0         # deg east of north (180: facing south)
    dc_kW: float = 40.0            # DC rating at 1000 W/m^2 and 25 deg C
    ac_kW: float = 36.0            # inverter's AC rating
    gamma_pdc: float = -0.004      # 1/K, power temperature coefficient
    losses_percent: float = 14.0   # PVWatts' system losses (soiling, wiring, ...)
    eta_inverter: float = 0.96     # inverter's nominal efficiency
    albedo: float = 0.25

    def validate(self, where: str = "data.pv_system") -> None:
        _number(where, "latitude", self.latitude, -90.0, 90.0)
        _number(where, "longitude", self.longitude, -180.0, 180.0)
        _number(where, "altitude", self.altitude, -500.0, 9000.0)
        _number(where, "tilt", self.tilt, 0.0, 90.0)
        _number(where, "azimuth", self.azimuth, 0.0, 360.0)
        _number(where, "dc_kW", self.dc_kW, 0.0, 1e6, lo_open=True)
        _number(where, "ac_kW", self.ac_kW, 0.0, 1e6, lo_open=True)
        _number(where, "gamma_pdc", self.gamma_pdc, -0.02, 0.0)
        _number(where, "losses_percent", self.losses_percent, 0.0, 99.0)
        _number(where, "eta_inverter", self.eta_inverter, 0.5, 1.0)
        _number(where, "albedo", self.albedo, 0.0, 1.0)
