"""Experiment configuration: one TOML file holds everything a run depends on.

Sections: ``[run]`` (horizon of the study, communication steps, seed),
``[microgrid]`` (:class:`controller.MicrogridParameters`: the microgrid-wide
values of Table II) with its ``[[microgrid.unit]]`` tables (the grid-forming
units, :class:`microgrid.Topology`; without them the paper's two units, whose
values the paper's names set: ``p_F_max``, ``x_0``, ... in ``[microgrid]``,
``tau_F``, ``X_B``, ... in ``[plant]``), ``[plant]`` (the plant's parameters
that hold for the whole microgrid), ``[data]`` (the shipped series, or a
user's files in ``[data.pv]`` and ``[data.load]``, with ``[data.pv_system]``
for PV power from weather),
``[forecast]``, ``[solver]``, ``[rule]`` (the thresholds of the rule-based
controller), ``[scenario]`` (the scenario MPC's K and robust horizon) and
``[campaign]`` (the windows and configurations
of ``droopmpc campaign``; a single run does not read it). Unknown keys, wrong types and out-of-range
values are rejected with a message naming the key. Defaults reproduce the
paper's case study: 48 h, delta_F(0) = 1, x(0) = 0.3 pu h, from 2012-05-15 00:00
local standard time (a clear day followed by a cloudy one in the NSRDB data).
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from dataclasses import MISSING, asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import pandas as pd

from controller import MicrogridParameters, ParameterError, SolverSettings
from controller.registry import Configuration, RegistryError, registry
from microgrid import PAPER_KEYS, Topology, check_number, paper
from plant.generate import check_buildable, check_names
from plant.parameters import INPUTS, PlantDynamics, check_microgrid
from sitedata.data import MicrogridData
from sitedata.forecast import ForecastSettings
from sitedata.sources import OFFSET, DataError, PVSystem, Source, check_time_zone, file_digest

from .errors import ConfigError


def configurations() -> dict[str, Configuration]:
    """The configurations a run can have (run.json "gains", droopmpc run --configuration),
    each declared by its controller's module (:mod:`controller.registry`): the
    paper's two, the baselines of Problem 1, rule-based control and the
    multi-scenario MPC, and whatever a user's package registers. Every one sees the
    same plant, data and forecast draws (the same seeds)."""
    return registry().configurations


@dataclass(frozen=True)
class RunSettings:
    hours: float = 48.0
    comm_step: float = 10.0      # s, plant communication step (inputs held over it)
    fine_step: float = 0.1       # s, communication step right after each MPC update
    fine_window: float = 20.0    # s, how long the fine step is used after an update

    # the longest run or campaign window: ten years (the data must cover it, which
    # the data check says with the span needed; the shipped irradiance spans three)
    MAX_HOURS = 10 * 8760.0

    def __post_init__(self) -> None:
        # checks against the MPC interval [microgrid] dT are in ExperimentConfig
        checks = (("hours", 0.0, self.MAX_HOURS), ("comm_step", 0.01, 86400.0),
                  ("fine_step", 1e-3, 86400.0), ("fine_window", 0.0, 86400.0))
        try:
            for name, lo, hi in checks:
                check_number(name, getattr(self, name), lo, hi, lo_open=name == "hours")
        except ParameterError as exc:
            raise ConfigError(f"[run] {exc}") from None
        if self.fine_step > self.comm_step:
            raise ConfigError(f"[run] fine_step = {self.fine_step!r} must not exceed "
                              f"comm_step = {self.comm_step!r}")


@dataclass(frozen=True)
class PlantSettings(PlantDynamics):
    """The plant's microgrid-wide parameters (:class:`plant.parameters.PlantDynamics`).

    Their defaults are the FMU's start values but one: the experiments ramp every
    update over ``T_ramp`` = 5 s, the shortest ramp that keeps the frequency in its
    band and the FC's power from reversing on the worst update (``droopmpc
    ramps``; docs/results/ramps.md). The FMU on its own, and ``T_ramp = 0``,
    is the paper's model with stepped references."""

    T_ramp: float = 5.0

    def __post_init__(self) -> None:
        try:
            super().__post_init__()
        except ValueError as exc:
            raise ConfigError(str(exc)) from None


@dataclass(frozen=True)
class DataSettings:
    """``[data]``: where PV and load come from. Without ``[data.pv]`` and
    ``[data.load]`` the shipped extracts (``load_scale`` and ``p_PV_peak`` apply to
    them); a user's file replaces either (:class:`sitedata.sources.Source`), and
    ``[data.pv_system]`` describes the PV plant behind an irradiance file with
    ``model = "pvwatts"``."""

    start: str = "2012-05-15 00:00"
    load_scale: float = 0.9
    p_PV_peak: float = 4.0
    base_kW: float = 10.0
    utc_offset: str = ""
    pv: Source | None = None
    load: Source | None = None
    pv_system: PVSystem | None = None

    TABLES = {"pv": Source, "load": Source, "pv_system": PVSystem}

    def __post_init__(self) -> None:
        try:
            if not self.start.strip():
                raise ValueError
            pd.Timestamp(self.start)
        except (ValueError, TypeError, AttributeError):
            raise ConfigError(f"[data] start = {self.start!r} is not a date and time, e.g. "
                              "\"2012-05-15 00:00\" (local standard time at the PV site)") from None
        try:
            check_number("load_scale", self.load_scale, 0.0, 100.0, lo_open=True)
            check_number("p_PV_peak", self.p_PV_peak, 0.0, 100.0, lo_open=True)
            check_number("base_kW", self.base_kW, 0.0, 1e6, lo_open=True)
        except ParameterError as exc:
            raise ConfigError(f"[data] {exc}") from None
        try:
            if self.utc_offset:
                check_time_zone("data", "utc_offset", self.utc_offset)
                if not OFFSET.match(self.utc_offset):
                    raise DataError(f"[data] utc_offset = {self.utc_offset!r} must be a fixed "
                                    "offset \"+HH:MM\" (the run's clock has no daylight "
                                    "saving)")
            for name, cls in self.TABLES.items():
                object.__setattr__(self, name, _table(f"data.{name}", cls,
                                                      getattr(self, name)))
            if self.pv_system is not None and self.pv is not None and not (
                    self.pv.quantity == "irradiance" and self.pv.model == "pvwatts"):
                # a PV power file: only where the plant is (the forecasts' night mask)
                unused = [f.name for f in fields(PVSystem) if f.default is not MISSING
                          and f.name != "altitude"
                          and getattr(self.pv_system, f.name) != f.default]
                if unused:
                    raise DataError(f"[data.pv_system] {', '.join(unused)}: read only for "
                                    "irradiance with model = \"pvwatts\"; for [data.pv] "
                                    "power only latitude, longitude and altitude are read")
        except DataError as exc:
            raise ConfigError(str(exc)) from None
        # the shipped series' own factors would be ignored beside a user's series
        for key, table in (("p_PV_peak", "pv"), ("load_scale", "load")):
            if getattr(self, table) is not None and getattr(self, key) != getattr(
                    DataSettings, key):
                raise ConfigError(f"[data] {key} scales the shipped data; with [data.{table}]"
                                  " set its scale (and p_peak) there")
        if self.pv_system is not None and self.pv is None:
            raise ConfigError("[data.pv_system] describes the PV plant of a [data.pv] file; "
                              "the shipped irradiance uses p_PV_peak")

    def files(self) -> dict[str, Path]:
        """The user's files: ``[data.pv]`` / ``[data.load]`` -> path."""
        return {f"[data.{n}]": Path(getattr(self, n).file) for n in ("pv", "load")
                if getattr(self, n) is not None}

    def digests(self) -> dict[str, str]:
        """SHA-256 of each user file ("missing" where it cannot be read): what a
        run's results depend on beside its configuration."""
        out = {}
        for name, path in self.files().items():
            try:
                out[name] = file_digest(path)
            except OSError:
                out[name] = "missing"
        return out


def open_data(d: DataSettings) -> MicrogridData:
    """The series of ``[data]``, read and checked (files are opened here): also that
    every value is one the plant's inputs take, so that no run starts to fail in
    the FMU hours later."""
    data = MicrogridData(start=d.start, load_scale=d.load_scale, p_PV_peak=d.p_PV_peak,
                         pv_source=d.pv, load_source=d.load, pv_system=d.pv_system,
                         base_kW=d.base_kW, utc_offset=d.utc_offset)
    data.check_peak(data.pv_signal, INPUTS["w_PV"].hi, "the available PV power w_PV")
    data.check_peak(data.load_signal, INPUTS["w_L"].hi, "the load w_L")
    return data


def _table(where: str, cls: type, value: Any) -> Any:
    """A ``[data.pv]``-like table as its frozen record, checked; None stays None."""
    if value is None or isinstance(value, cls):
        if value is not None:
            value.validate(where)
        return value
    if not isinstance(value, dict):
        raise DataError(f"[{where}] must be a table")
    known = {f.name: f for f in fields(cls)}
    bad = sorted(set(value) - set(known))
    if bad:
        raise DataError(f"unknown key(s) in [{where}]: {', '.join(bad)}; allowed: "
                        f"{', '.join(sorted(known))}")
    need = [n for n, f in known.items() if f.default is MISSING and n not in value]
    if need:
        raise DataError(f"[{where}] needs {', '.join(need)}")
    for key, v in value.items():
        text = known[key].type in ("str", str)
        if text and not isinstance(v, str) or not text and (
                isinstance(v, bool) or not isinstance(v, int | float)):
            raise DataError(f"[{where}] {key} must be {'a string' if text else 'a number'}, "
                            f"got {v!r}")
    cls(**value).validate(where)  # as written, so a refusal quotes the user's value
    return cls(**{k: (float(v) if known[k].type not in ("str", str) else v)
                  for k, v in value.items()})


@dataclass(frozen=True)
class CampaignSettings:
    """``droopmpc campaign``: ``windows`` runs of ``window_hours`` each, starting at
    ``start`` and every ``stride_hours`` after it, for each configuration; or one
    window at each of ``starts`` (calendar months, chosen events) in their place.
    The defaults are a year: 52 weekly windows of 2012, the paper's two
    configurations and the two baselines of Problem 1 (examples/controllers.toml
    runs the other controllers beside them)."""

    start: str = "2012-01-01 00:00"
    windows: int = 52
    window_hours: float = 168.0
    stride_hours: float = 168.0
    configurations: tuple[str, ...] = ("adaptive", "fixed", "adaptive_ce",
                                       "adaptive_prescient")
    bootstrap_seed: int = 1  # the resampling of the summary's confidence intervals
    starts: tuple[str, ...] = ()  # the windows' starts, in place of start/windows/stride

    MAX_WINDOWS = 10_000

    def __post_init__(self) -> None:
        for name in ("configurations", "starts"):
            if isinstance(getattr(self, name), list):
                object.__setattr__(self, name, tuple(getattr(self, name)))
        self._check_starts()
        try:
            if not self.start.strip():
                raise ValueError
            t0 = pd.Timestamp(self.start)
        except (ValueError, TypeError, AttributeError):
            raise ConfigError(f"[campaign] start = {self.start!r} is not a date and time, "
                              "e.g. \"2012-01-01 00:00\" (as [data] start)") from None
        if t0.second or t0.microsecond or t0.nanosecond:
            raise ConfigError(f"[campaign] start = {self.start!r} must be a whole minute "
                              "(window folders are named YYYYmmddTHHMM)")
        try:
            check_number("windows", self.windows, 1, self.MAX_WINDOWS, integer=True)
            check_number("window_hours", self.window_hours, 0.0, RunSettings.MAX_HOURS,
                         lo_open=True)
            check_number("stride_hours", self.stride_hours, 0.0, RunSettings.MAX_HOURS,
                         lo_open=True)
            check_number("bootstrap_seed", self.bootstrap_seed, 0, 2**63 - 1, integer=True)
        except ParameterError as exc:
            raise ConfigError(f"[campaign] {exc}") from None
        minutes = self.stride_hours * 60
        if abs(minutes - round(minutes)) > 1e-9:
            raise ConfigError(f"[campaign] stride_hours = {self.stride_hours!r} must be a "
                              "whole number of minutes (window folders are named "
                              "YYYYmmddTHHMM)")
        names = self.configurations
        known = _registered()
        bad = [c for c in names if not isinstance(c, str) or c not in known]
        if not names or bad or len(set(names)) != len(names):
            what = (f"has unknown {', '.join(map(repr, bad))}" if bad else
                    "is empty" if not names else "names one twice")
            raise ConfigError(f"[campaign] configurations {what}; allowed: a list of "
                              f"distinct names from {', '.join(known)}")

    def _check_starts(self) -> None:
        """``starts``: whole minutes, each once, and not beside start/windows/stride
        (which it replaces: a value of theirs would be ignored)."""
        if not self.starts:
            return
        given = [k for k in ("start", "windows", "stride_hours")
                 if getattr(self, k) != getattr(CampaignSettings, k)]
        if given:
            raise ConfigError(f"[campaign] starts replaces start, windows and stride_hours; "
                              f"{', '.join(given)} set beside it would be ignored: set one "
                              "or the other")
        if len(self.starts) > self.MAX_WINDOWS:
            raise ConfigError(f"[campaign] starts lists {len(self.starts)} windows; at most "
                              f"{self.MAX_WINDOWS}")
        seen = {}
        for i, text in enumerate(self.starts):
            try:
                if not text.strip():
                    raise ValueError
                t = pd.Timestamp(text)
            except (ValueError, TypeError, AttributeError):
                raise ConfigError(f"[campaign] starts[{i}] = {text!r} is not a date and "
                                  "time, e.g. \"2012-03-01 00:00\"") from None
            if t.tzinfo is not None or t.second or t.microsecond or t.nanosecond:
                raise ConfigError(f"[campaign] starts[{i}] = {text!r} must be a whole minute"
                                  " without an offset (local standard time at the PV site)")
            if t in seen:
                raise ConfigError(f"[campaign] starts[{i}] = {text!r} is starts[{seen[t]}] "
                                  "again; each window once")
            seen[t] = i

    def window_starts(self) -> list:
        """The windows' start times (pandas Timestamps), in time order."""
        if self.starts:
            return sorted(pd.Timestamp(t) for t in self.starts)
        t0 = pd.Timestamp(self.start)
        step = pd.Timedelta(minutes=round(self.stride_hours * 60))
        return [t0 + i * step for i in range(self.windows)]

    def describe(self) -> str:
        """The windows in words, for a summary's or a figure's title."""
        starts = self.window_starts()
        if self.starts:
            return (f"{len(starts)} windows of {self.window_hours:g} h at chosen starts, "
                    f"{starts[0]:%Y-%m-%d %H:%M} to {starts[-1]:%Y-%m-%d %H:%M}")
        return (f"{self.windows} windows of {self.window_hours:g} h, every "
                f"{self.stride_hours:g} h from {self.start}")


def _registered() -> dict[str, Configuration]:
    """configurations(), or a ConfigError naming the declaration that is refused."""
    try:
        return configurations()
    except RegistryError as exc:
        raise ConfigError(str(exc)) from None


# the sections every configuration has; the controllers' own come between solver
# and campaign (sections())
CORE = {"run": RunSettings, "microgrid": MicrogridParameters, "plant": PlantSettings,
        "data": DataSettings, "forecast": ForecastSettings, "solver": SolverSettings}


def controller_sections() -> dict[str, type]:
    """The controllers' sections (``[rule]``, ``[scenario]``, a user's): name ->
    settings dataclass, in the registry's order."""
    try:
        return {n: s.settings for n, s in registry().sections.items()}
    except RegistryError as exc:
        raise ConfigError(str(exc)) from None


def sections() -> dict[str, type]:
    """Every section of an experiment TOML, in the order it is written."""
    return {**CORE, **controller_sections(), "campaign": CampaignSettings}


def _load_toml(path: str | Path) -> dict[str, Any]:
    """The tables of a TOML file, or a one-line ConfigError naming the file."""
    try:
        with open(Path(path), "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"config file {path} does not exist") from None
    except IsADirectoryError:
        raise ConfigError(f"config file {path} is a folder, not a TOML file") from None
    except PermissionError:
        raise ConfigError(f"config file {path} cannot be read (permission denied)") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"config file {path} is not valid TOML: {exc}") from None
    except OSError as exc:
        raise ConfigError(f"config file {path} cannot be read: {exc.strerror}") from None


@dataclass(frozen=True)
class ExperimentConfig:
    run: RunSettings = field(default_factory=RunSettings)
    microgrid: MicrogridParameters = field(default_factory=MicrogridParameters)
    plant: PlantSettings = field(default_factory=PlantSettings)
    data: DataSettings = field(default_factory=DataSettings)
    forecast: ForecastSettings = field(default_factory=ForecastSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)
    campaign: CampaignSettings = field(default_factory=CampaignSettings)
    # the controllers' own sections, by name (controller_sections()); one not
    # given takes its defaults
    controllers: dict[str, Any] = field(default_factory=dict, hash=False)
    # the grid-forming units: [[microgrid.unit]] tables, or the paper's two units
    topology: Topology = field(default_factory=paper)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ExperimentConfig:
        every = sections()
        unknown = sorted(set(data) - set(every))
        if unknown:
            raise ConfigError(f"unknown section(s) {', '.join(f'[{u}]' for u in unknown)}; "
                              f"allowed: {', '.join(f'[{s}]' for s in every)}")
        parts: dict[str, Any] = {}
        tables, shorthand = None, {}
        for name, klass in every.items():
            table = data.get(name, {})
            if not isinstance(table, dict):
                raise ConfigError(f"[{name}] must be a table")
            known = {f.name: f for f in fields(klass)}
            table = dict(table)
            if name == "microgrid" and "unit" in table:
                tables = table.pop("unit")
            # the paper's names of its units' values, translated here once
            if name in PAPER_KEYS:
                shorthand[name] = {k: table.pop(k) for k in PAPER_KEYS[name] if k in table}
            bad = sorted(set(table) - set(known))
            if bad:
                also = sorted(PAPER_KEYS.get(name, {}))
                raise ConfigError(f"unknown key(s) in [{name}]: {', '.join(bad)}; allowed: "
                                  f"{', '.join(sorted(known))}" + (
                                      f" and the paper's unit keys {', '.join(also)}"
                                      if also else ""))
            for key, value in table.items():
                default = getattr(klass(), key)
                if isinstance(default, bool) != isinstance(value, bool) or (
                        isinstance(default, str) and not isinstance(value, str)) or (
                        isinstance(default, int) and not isinstance(value, int)) or (
                        isinstance(default, float) and not isinstance(value, int | float)) or (
                        isinstance(default, dict) and not isinstance(value, dict)) or (
                        isinstance(default, tuple) and not (isinstance(value, list | tuple) and all(
                            isinstance(v, str) for v in value))):
                    kind = {"int": "integer", "float": "number", "str": "string",
                            "bool": "boolean (true/false)", "dict": "table",
                            "tuple": "list of strings"}
                    tname = type(default).__name__
                    what = (f"a {kind[tname]}" if tname == "tuple" else
                            f"of type {tname} ({'an' if tname == 'int' else 'a'} "
                            f"{kind.get(tname, '?')})")
                    raise ConfigError(f"[{name}] {key} must be {what}, got {value!r}")
            try:
                parts[name] = klass(**table)
            except ValueError as exc:  # each section's own checks (ParameterError, ...)
                msg = str(exc)
                raise ConfigError(msg if msg.startswith("[") else f"[{name}] {msg}") from None
        own = {n: parts.pop(n) for n in controller_sections()}
        return cls(**parts, controllers=own, topology=_topology(tables, shorthand))

    def __post_init__(self) -> None:
        """Checks across sections: everything that depends on the MPC interval dT,
        and the plant values the FMU itself would refuse."""
        own = controller_sections()
        given = dict(self.controllers)
        bad = sorted(set(given) - set(own))
        if bad:
            raise ConfigError(f"unknown controller section(s) {', '.join(bad)}; registered: "
                              f"{', '.join(own) or 'none'}")
        for name, klass in own.items():
            given.setdefault(name, klass())
            if not isinstance(given[name], klass):
                raise ConfigError(f"[{name}] must be a {klass.__name__}, got "
                                  f"{type(given[name]).__name__}")
        object.__setattr__(self, "controllers", {n: given[n] for n in own})
        mg, rs = self.microgrid, self.run
        n = rs.hours / mg.dT
        if abs(n - round(n)) > 1e-9:
            raise ConfigError(f"[run] hours = {rs.hours!r} must be a whole number of MPC "
                              f"intervals ([microgrid] dT = {mg.dT:g} h)")
        for name in ("comm_step", "fine_step"):
            v = getattr(rs, name)
            q = mg.interval_s / v
            if abs(q - round(q)) > 1e-9:
                raise ConfigError(f"[run] {name} = {v!r} must divide the {mg.interval_s:g} s "
                                  "MPC interval ([microgrid] dT)")
        n = self.campaign.window_hours / mg.dT
        if abs(n - round(n)) > 1e-9:
            raise ConfigError(f"[campaign] window_hours = {self.campaign.window_hours!r} "
                              "must be a whole number of MPC intervals ([microgrid] dT = "
                              f"{mg.dT:g} h)")
        for name in self.campaign.configurations:   # each plans for every unit's role
            why = registry().type_of(name).refuses(self.topology)
            if why:
                raise ConfigError(f"[campaign] configurations names {name!r}: {why}")
        every = {name: self.section(name) for name in sections()}
        for t in registry().types:  # each controller's settings against the rest
            if t.check is not None and t.section is not None:
                try:
                    t.check(self.controllers[t.section.name], every)
                except ValueError as exc:
                    raise ConfigError(str(exc)) from None
        if rs.fine_window > mg.interval_s:
            raise ConfigError(f"[run] fine_window = {rs.fine_window!r} must not exceed the "
                              f"{mg.interval_s:g} s MPC interval")
        # a ramp ends before the next update: validation and the start-up rule read
        # each interval's references as one ramp from its update
        if self.plant.T_ramp > mg.interval_s:
            raise ConfigError(f"[plant] T_ramp = {self.plant.T_ramp!r} must not exceed the "
                              f"{mg.interval_s:g} s MPC interval ([microgrid] dT = "
                              f"{mg.dT:g} h)")
        try:
            check_microgrid(self.topology, self.plant)
            check_buildable(self.topology, self.plant)
            check_names(self.topology)
            # the MPC's gains and setpoints must be inputs the FMU accepts
            # (key, value, declared input range, input, the end of the range it reaches)
            limits = [("[microgrid] chi_max", mg.chi_max, INPUTS["chi_storage"], "chi_<unit>",
                       "hi"), ("[microgrid] p_PV_max", mg.p_PV_max, INPUTS["u_PV"], "u_PV", "hi")]
            # a unit's setpoint reaches both its limits (a battery charges at -p_min)
            limits += [(f"unit {u.name} {lim}", getattr(u, lim), INPUTS["u"], f"u_{u.name}", end)
                       for u in self.topology.units for lim, end in (("p_max", "hi"),
                                                                     ("p_min", "lo"))]
            for key, value, declared, var, end in limits:
                if end == "hi" and value > declared.hi:
                    raise ValueError(f"{key} = {value!r} exceeds the FMU's input range of "
                                     f"{var} (at most {declared.hi:g})")
                if end == "lo" and value < declared.lo:
                    raise ValueError(f"{key} = {value!r} is below the FMU's input range of "
                                     f"{var} (at least {declared.lo:g})")
        except ValueError as exc:
            raise ConfigError(str(exc)) from None

    def section(self, name: str) -> Any:
        """The settings of the section ``name``: ``run``, ..., ``campaign``, or a
        controller's own (``rule``, ``scenario``, a user's)."""
        if name in CORE or name == "campaign":
            return getattr(self, name)
        try:
            return self.controllers[name]
        except KeyError:
            raise ConfigError(f"no section [{name}]; sections: "
                              f"{', '.join(sections())}") from None

    @property
    def steps(self) -> int:
        """Number of MPC steps: hours / dT."""
        return int(round(self.run.hours / self.microgrid.dT))

    def plant_parameters(self) -> dict[str, float]:
        """The FMU parameters a run sets: [plant], the microgrid-wide ones. The FMU is
        generated from the topology, each unit's values its start values
        (plant.build.build_fmu), so it is not rebuilt when a [plant] value changes."""
        return asdict(self.plant)

    @classmethod
    def from_toml(cls, path: str | Path) -> ExperimentConfig:
        """A user's configuration file: what it does not set takes today's default.
        A data file named relative to it is found beside it (and stored absolute)."""
        data = _load_toml(path)
        for name in ("pv", "load"):
            table = data.get("data", {}).get(name) if isinstance(data.get("data"),
                                                                  dict) else None
            if isinstance(table, dict) and isinstance(table.get("file"), str) and table[
                    "file"].strip() and not Path(table["file"]).expanduser().is_absolute():
                table["file"] = str((Path(path).parent / table["file"]).resolve())
            elif isinstance(table, dict) and isinstance(table.get("file"), str):
                table["file"] = str(Path(table["file"]).expanduser())
        return cls.from_dict(data)

    @classmethod
    def from_stored(cls, text: str) -> ExperimentConfig:
        """The configuration a saved run or campaign was made with, from the TOML it
        stored (every setting written out, so no default of today's code enters;
        a folder of another format is refused before this is read)."""
        return cls.from_dict(tomllib.loads(text))

    @classmethod
    def from_run_folder(cls, path: str | Path) -> ExperimentConfig:
        """:meth:`from_stored` of the ``config.toml`` in the run folder ``path``,
        refused if it is not the configuration the run was made with (the SHA-256
        its ``run.json`` records): every reader of a run reads what made it."""
        path = Path(path)
        recorded = _recorded_config_digest(path)
        if recorded is not None:
            try:
                text = (path / "config.toml").read_text(errors="replace")
            except OSError as exc:
                raise ConfigError(f"cannot read {path / 'config.toml'}: "
                                  f"{exc.strerror or exc}") from None
            if hashlib.sha256(text.encode()).hexdigest() != recorded:
                raise ConfigError(f"{path / 'config.toml'} was changed after the run was "
                                  "made (its SHA-256 differs from the one run.json records):"
                                  " restore it")
        return cls.from_dict(_load_toml(path / "config.toml"))

    def with_hours(self, hours: float | None) -> ExperimentConfig:
        if hours is None:
            return self
        return ExperimentConfig.from_dict({**self.to_dict(), "run": {**asdict(self.run),
                                                                     "hours": hours}})

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Every setting written out, the units as ``[[microgrid.unit]]`` tables."""
        out = {name: asdict(self.section(name)) for name in sections()}
        out["data"] = {k: v for k, v in out["data"].items() if v is not None}
        out["microgrid"]["unit"] = self.topology.to_tables()
        return out

    def to_toml(self) -> str:
        lines = ["# droopmpc experiment configuration (defaults reproduce the paper's study)"]
        for name, table in self.to_dict().items():
            lines.append(f"\n[{name}]")
            subtables = {k: v for k, v in table.items() if name == "data" and
                         isinstance(v, dict)}
            for key, value in table.items():
                if key != "unit" and key not in subtables:
                    lines.append(f"{key} = {_toml_value(value)}")
            for key, sub in subtables.items():
                lines.append(f"\n[{name}.{key}]")
                lines += [f"{k} = {_toml_value(v)}" for k, v in sub.items()]
            for unit in table.get("unit", []) if name == "microgrid" else []:
                lines.append("\n[[microgrid.unit]]")
                lines += [f"{k} = {_toml_value(v)}" for k, v in unit.items()]
        return "\n".join(lines) + "\n"


def _recorded_config_digest(folder: Path) -> str | None:
    """The SHA-256 of the configuration a run folder's ``run.json`` records for its
    run, or None where it records none (a run killed before it wrote one)."""
    try:
        st = json.loads((folder / "run.json").read_text())
    except (OSError, ValueError):
        return None
    req = st.get("request") if isinstance(st, dict) else None
    digest = req.get("config_sha256") if isinstance(req, dict) else None
    return digest if isinstance(digest, str) else None


def _topology(tables: Any, shorthand: dict[str, dict[str, Any]]) -> Topology:
    """The microgrid's units: the ``[[microgrid.unit]]`` tables, or the paper's two
    units with the values its names set (microgrid.paper). Those names are refused
    beside unit tables, where they would be ignored."""
    given = [f"[{section}] {key}" for section, keys in shorthand.items() for key in keys]
    try:
        if tables is None:
            return paper(shorthand)
        if given:
            raise ConfigError(f"{', '.join(given)} describe the paper's FC and battery; with "
                              "[[microgrid.unit]] tables each unit has its own: set them in "
                              "the unit tables")
        if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
            raise ConfigError("[[microgrid.unit]] must be a list of tables, one per unit")
        return Topology.from_tables(tables)
    except ParameterError as exc:
        raise ConfigError(str(exc)) from None


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, tuple | list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")
