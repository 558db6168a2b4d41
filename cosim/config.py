"""Experiment configuration: one TOML file holds everything a run depends on.

Sections: ``[run]`` (horizon of the study, communication steps, seed),
``[microgrid]`` (:class:`controller.MicrogridParameters`, Table II), ``[plant]``
(FMU parameters beyond those shared with the microgrid), ``[data]``,
``[forecast]``, ``[solver]`` and ``[campaign]`` (the windows and configurations
of ``droopmpc campaign``; a single run does not read it). Unknown keys, wrong types and out-of-range
values are rejected with a message naming the key. Defaults reproduce the
paper's case study: 48 h, delta_F(0) = 1, x(0) = 0.3 pu h, from 2012-05-15 00:00
local standard time (a clear day followed by a cloudy one in the NSRDB data).
"""

from __future__ import annotations

import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import pandas as pd

from controller import MicrogridParameters, ParameterError, SolverSettings
from controller.data import DataError
from controller.forecast import ForecastSettings
from controller.parameters import check_number
from controller.topology import Topology
from plant.generate import Shared, plant_units
from plant.parameters import PlantDynamics, check_plant_parameters, fmu_ranges

from .errors import ConfigError

# the configurations a run can have (run.json "gains", droopmpc run --gains): the
# gains of Problem 1 and the forecast bounds it plans with (Forecaster.bounds). The
# paper's two, and two baselines that are the same Problem 1 with degenerate
# bounds: certainty equivalence (the scenarios' median) and perfect foresight
CONFIGURATIONS = {"adaptive": ("adaptive", "interval"), "fixed": ("fixed", "interval"),
                  "adaptive_ce": ("adaptive", "median"),
                  "adaptive_prescient": ("adaptive", "prescient")}


@dataclass(frozen=True)
class RunSettings:
    hours: float = 48.0
    comm_step: float = 10.0      # s, plant communication step (inputs held over it)
    fine_step: float = 0.1       # s, communication step right after each MPC update
    fine_window: float = 20.0    # s, how long the fine step is used after an update

    # what hours may be: the data span three years (2011-2013)
    MAX_HOURS = 3 * 8760.0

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
    """FMU parameters not already set by [microgrid] (see the README's table).

    Their defaults are the FMU's start values (:class:`PlantDynamics`) but one: the
    experiments ramp every update over ``T_ramp`` = 5 s, the shortest ramp that
    keeps the frequency in its band and the FC's power from reversing on the worst
    update (``droopmpc ramps``; README, "Ramped references"). The FMU on
    its own, and ``T_ramp = 0``, is the paper's model with stepped references."""

    T_ramp: float = 5.0

    def __post_init__(self) -> None:
        try:
            super().__post_init__()
        except ValueError as exc:
            raise ConfigError(str(exc)) from None


@dataclass(frozen=True)
class DataSettings:
    start: str = "2012-05-15 00:00"
    load_scale: float = 0.9
    p_PV_peak: float = 4.0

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
        except ParameterError as exc:
            raise ConfigError(f"[data] {exc}") from None


@dataclass(frozen=True)
class CampaignSettings:
    """``droopmpc campaign``: ``windows`` runs of ``window_hours`` each, starting at
    ``start`` and every ``stride_hours`` after it, for each configuration. The
    defaults are a year: 52 weekly windows of 2012, all four configurations."""

    start: str = "2012-01-01 00:00"
    windows: int = 52
    window_hours: float = 168.0
    stride_hours: float = 168.0
    configurations: tuple[str, ...] = ("adaptive", "fixed", "adaptive_ce",
                                       "adaptive_prescient")
    bootstrap_seed: int = 1  # the resampling of the summary's confidence intervals

    MAX_WINDOWS = 10_000

    def __post_init__(self) -> None:
        if isinstance(self.configurations, list):
            object.__setattr__(self, "configurations", tuple(self.configurations))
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
        bad = [c for c in names if not isinstance(c, str) or c not in CONFIGURATIONS]
        if not names or bad or len(set(names)) != len(names):
            what = (f"has unknown {', '.join(map(repr, bad))}" if bad else
                    "is empty" if not names else "names one twice")
            raise ConfigError(f"[campaign] configurations {what}; allowed: a list of "
                              f"distinct names from {', '.join(CONFIGURATIONS)}")

    def window_starts(self) -> list:
        """The windows' start times (pandas Timestamps), in order."""
        t0 = pd.Timestamp(self.start)
        step = pd.Timedelta(minutes=round(self.stride_hours * 60))
        return [t0 + i * step for i in range(self.windows)]


# limits and the initial SoC that the FMU takes from [microgrid]
SHARED_WITH_PLANT = {"x_0": "x_0_B", "x_min": "x_min_B", "x_max": "x_max_B",
                     "p_F_min": "p_min_F", "p_F_max": "p_max_F", "p_B_min": "p_min_B",
                     "p_B_max": "p_max_B"}

SECTIONS = {"run": RunSettings, "microgrid": MicrogridParameters, "plant": PlantSettings,
            "data": DataSettings, "forecast": ForecastSettings, "solver": SolverSettings,
            "campaign": CampaignSettings}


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
    # [[microgrid.unit]] tables (validated, in the file's order): a larger microgrid;
    # none is the paper's one FC and one battery of [microgrid]
    units: tuple[dict[str, Any], ...] = ()

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ExperimentConfig:
        unknown = sorted(set(data) - set(SECTIONS))
        if unknown:
            raise ConfigError(f"unknown section(s) {', '.join(f'[{u}]' for u in unknown)}; "
                              f"allowed: {', '.join(f'[{s}]' for s in SECTIONS)}")
        parts: dict[str, Any] = {}
        units: tuple = ()
        for name, klass in SECTIONS.items():
            table = data.get(name, {})
            if not isinstance(table, dict):
                raise ConfigError(f"[{name}] must be a table")
            known = {f.name: f for f in fields(klass)}
            if name == "microgrid" and "unit" in table:
                table = dict(table)
                units = _unit_tables(table.pop("unit"), table)
            bad = sorted(set(table) - set(known))
            if bad:
                raise ConfigError(f"unknown key(s) in [{name}]: {', '.join(bad)}; allowed: "
                                  f"{', '.join(sorted(known))}")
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
            except (ParameterError, DataError, ConfigError) as exc:
                msg = str(exc)
                raise ConfigError(msg if msg.startswith("[") else f"[{name}] {msg}") from None
        return cls(**parts, units=units)

    def __post_init__(self) -> None:
        """Checks across sections: everything that depends on the MPC interval dT,
        and the plant values the FMU itself would refuse."""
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
            if self.units:
                self._check_units()
            else:
                check_plant_parameters({v: getattr(mg, k) for k, v in SHARED_WITH_PLANT.items()},
                                       where="[microgrid]")
            # the MPC's gains and setpoints must be inputs the FMU accepts
            ranges = fmu_ranges()
            for key, var in (("chi_max", "chi_B"), ("p_F_max", "u_F"), ("p_PV_max", "u_PV")):
                hi = ranges[var][2]
                if getattr(mg, key) > hi:
                    raise ValueError(f"[microgrid] {key} = {getattr(mg, key)!r} exceeds the "
                                     f"FMU's input range of {var} (at most {hi:g})")
        except ValueError as exc:
            raise ConfigError(str(exc)) from None

    def _check_units(self) -> None:
        """Every unit's values within what the generated FMU accepts (its paper
        counterpart's declared range), and each limiter stable (k_lim tau < 1)."""
        ranges = fmu_ranges()
        units, _ = self.plant_topology()
        for u in units:
            k = "F" if u.kind == "fc" else "B"
            checks = [("p_min", f"p_min_{k}"), ("p_max", f"p_max_{k}")]
            if u.kind == "battery":
                checks += [("x_0", "x_0_B"), ("x_min", "x_min_B"), ("x_max", "x_max_B")]
            for key, var in checks:
                _, lo, hi = ranges[var]
                v = getattr(u, key)
                if not lo <= v <= hi:
                    raise ValueError(f"[[microgrid.unit]] unit {u.name} {key} = {v!r} is "
                                     f"outside the FMU's allowed range [{lo:g}, {hi:g}]")
            if not self.plant.k_lim * u.tau < 1.0:
                raise ValueError(f"[[microgrid.unit]] unit {u.name}: k_lim * tau = "
                                 f"{self.plant.k_lim * u.tau:g} must be < 1 (the power "
                                 f"limiter is unstable otherwise): tau < {1 / self.plant.k_lim:g}")

    @property
    def steps(self) -> int:
        """Number of MPC steps: hours / dT."""
        return int(round(self.run.hours / self.microgrid.dT))

    def plant_parameters(self) -> dict[str, float]:
        """Every FMU parameter: [plant] plus the limits shared with [microgrid]. With
        unit tables, the FMU is generated with each unit's values as its start
        values (:meth:`plant_topology`), so only the microgrid-wide ones are set."""
        mg = self.microgrid
        if self.units:
            shared = {f.name for f in fields(Shared)}
            return {k: v for k, v in asdict(self.plant).items() if k in shared}
        return {**asdict(self.plant), **{v: getattr(mg, k) for k, v in SHARED_WITH_PLANT.items()}}

    @property
    def topology(self):
        """The grid-forming units (controller.Topology): the unit tables, or the
        paper's FC and battery of [microgrid]."""
        if not self.units:
            return Topology.paper(self.microgrid)
        return Topology.from_tables([{k: v for k, v in t.items() if k not in UNIT_PLANT_KEYS}
                                     for t in self.units])

    def plant_topology(self):
        """``(units, shared)`` of plant.generate for the FMU of the unit tables (each
        unit's X, tau, V, or [plant]'s X_F, tau_F, V_F / _B for its kind; the
        microgrid-wide start values the FMU's own), or None for the paper's
        topology (the FMU of fmu/ as it is)."""
        if not self.units:
            return None
        per_unit = {t["name"]: {k: t[k] for k in UNIT_PLANT_KEYS if k in t} for t in self.units}
        units, _ = plant_units(self.topology, self.plant, per_unit)
        # microgrid-wide values are set as parameters (plant_parameters), so the FMU
        # keeps its own start values and is not rebuilt when one of them changes
        return units, Shared()

    @classmethod
    def from_toml(cls, path: str | Path) -> ExperimentConfig:
        """A user's configuration file: what it does not set takes today's default."""
        return cls.from_dict(_load_toml(path))

    @classmethod
    def from_stored(cls, text: str) -> ExperimentConfig:
        """The configuration a saved run or campaign was made with, from the TOML it
        stored (every setting written out, so no default of today's code enters;
        a folder of another format is refused before this is read)."""
        return cls.from_dict(tomllib.loads(text))

    @classmethod
    def from_run_folder(cls, path: str | Path) -> ExperimentConfig:
        """:meth:`from_stored` of the ``config.toml`` in the run folder ``path``."""
        return cls.from_dict(_load_toml(Path(path) / "config.toml"))

    def with_hours(self, hours: float | None) -> ExperimentConfig:
        if hours is None:
            return self
        return ExperimentConfig.from_dict({**self.to_dict(), "run": {**asdict(self.run),
                                                                     "hours": hours}})

    def to_dict(self) -> dict[str, dict[str, Any]]:
        out = {name: asdict(getattr(self, name)) for name in SECTIONS}
        if self.units:
            out["microgrid"]["unit"] = [dict(t) for t in self.units]
            for key in PAPER_UNIT_KEYS:   # the units' own values replace them
                del out["microgrid"][key]
        return out

    def to_toml(self) -> str:
        lines = ["# droopmpc experiment configuration (defaults reproduce the paper's study)"]
        for name, table in self.to_dict().items():
            lines.append(f"\n[{name}]")
            for key, value in table.items():
                if key != "unit":
                    lines.append(f"{key} = {_toml_value(value)}")
            for unit in table.get("unit", []) if name == "microgrid" else []:
                lines.append("\n[[microgrid.unit]]")
                lines += [f"{k} = {_toml_value(v)}" for k, v in unit.items()]
        return "\n".join(lines) + "\n"


# the plant's keys of a unit table (the rest is controller.topology's) and the
# [plant] defaults they fall back to, per kind
UNIT_PLANT_KEYS = {"X": ("X_F", "X_B"), "tau": ("tau_F", "tau_B"), "V": ("V_F", "V_B")}
# [microgrid] keys that describe the paper's two units: with unit tables they would
# be ignored, so they are refused
PAPER_UNIT_KEYS = ("p_F_min", "p_F_max", "p_B_min", "p_B_max", "x_min", "x_max", "x_0",
                   "c_B", "c_Fru", "c_Fru_lin", "c_Fsw")


def _unit_tables(tables: Any, microgrid: dict[str, Any]) -> tuple[dict[str, Any], ...]:
    """``[[microgrid.unit]]`` tables, checked: the MPC's keys by controller.topology,
    the plant's (X, tau, V; optional, [plant]'s X_F, tau_F, V_F or _B by default)
    against the FMU's ranges. [microgrid] keys of the paper's two units are
    refused beside them (they would be ignored)."""
    set_too = [k for k in PAPER_UNIT_KEYS if k in microgrid]
    if set_too:
        raise ConfigError(f"[microgrid] {', '.join(set_too)} describe the paper's FC and "
                          "battery; with [[microgrid.unit]] tables each unit has its own: "
                          "remove them from [microgrid]")
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise ConfigError("[[microgrid.unit]] must be a list of tables, one per unit")
    ranges = fmu_ranges()
    mpc = []
    for n, t in enumerate(tables):
        name = t.get("name", f"#{n + 1}")
        for key, (fc_var, _) in UNIT_PLANT_KEYS.items():
            if key in t:
                _, lo, hi = ranges[fc_var]
                v = t[key]
                if isinstance(v, bool) or not isinstance(v, int | float) or not (lo <= v <= hi):
                    raise ConfigError(f"[[microgrid.unit]] unit {name} {key} = {v!r} is "
                                      f"outside the FMU's allowed range [{lo:g}, {hi:g}]")
        mpc.append({k: v for k, v in t.items() if k not in UNIT_PLANT_KEYS})
    try:
        Topology.from_tables(mpc)
    except ParameterError as exc:
        raise ConfigError(str(exc)) from None
    return tuple(dict(t) for t in tables)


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
