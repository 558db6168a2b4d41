"""Experiment configuration: one TOML file holds everything a run depends on.

Sections: ``[run]`` (horizon of the study, communication steps, seed),
``[microgrid]`` (:class:`controller.MicrogridParameters`, Table II), ``[plant]``
(FMU parameters beyond those shared with the microgrid), ``[data]``,
``[forecast]`` and ``[solver]``. Unknown keys, wrong types and out-of-range
values are rejected with a message naming the key. Defaults reproduce the
paper's case study: 48 h, delta_F(0) = 1, x(0) = 0.3 pu h, from 2012-05-15 00:00
local standard time (a clear day followed by a cloudy one in the NSRDB data).
"""

from __future__ import annotations

import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from controller import MicrogridParameters, ParameterError, SolverSettings
from controller.data import DataError
from controller.forecast import ForecastSettings
from controller.parameters import check_number
from plant.parameters import PlantDynamics


class ConfigError(ValueError):
    """The experiment configuration is invalid; the message names the key."""


@dataclass(frozen=True)
class RunSettings:
    hours: float = 48.0
    comm_step: float = 10.0      # s, plant communication step (inputs held over it)
    fine_step: float = 0.1       # s, communication step right after each MPC update
    fine_window: float = 20.0    # s, how long the fine step is used after an update

    def __post_init__(self) -> None:
        checks = (("hours", 0.5, 24 * 365), ("comm_step", 0.01, 1800.0),
                  ("fine_step", 1e-3, 1800.0), ("fine_window", 0.0, 1800.0))
        try:
            for name, lo, hi in checks:
                check_number(name, getattr(self, name), lo, hi)
        except ParameterError as exc:
            raise ConfigError(f"[run] {exc}") from None
        if abs(self.hours * 2 - round(self.hours * 2)) > 1e-9:
            raise ConfigError(f"[run] hours = {self.hours!r} must be a multiple of 0.5 "
                              "(the MPC interval)")
        for name in ("comm_step", "fine_step"):
            n = 1800.0 / getattr(self, name)
            if abs(n - round(n)) > 1e-9:
                raise ConfigError(f"[run] {name} = {getattr(self, name)!r} must divide the "
                                  "1800 s MPC interval")
        if self.fine_step > self.comm_step:
            raise ConfigError("[run] fine_step must not exceed comm_step")

    @property
    def steps(self) -> int:
        return int(round(self.hours * 2))


class PlantSettings(PlantDynamics):
    """FMU parameters not already set by [microgrid] (see the README's table)."""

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


SECTIONS = {"run": RunSettings, "microgrid": MicrogridParameters, "plant": PlantSettings,
            "data": DataSettings, "forecast": ForecastSettings, "solver": SolverSettings}


@dataclass(frozen=True)
class ExperimentConfig:
    run: RunSettings = field(default_factory=RunSettings)
    microgrid: MicrogridParameters = field(default_factory=MicrogridParameters)
    plant: PlantSettings = field(default_factory=PlantSettings)
    data: DataSettings = field(default_factory=DataSettings)
    forecast: ForecastSettings = field(default_factory=ForecastSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ExperimentConfig:
        unknown = sorted(set(data) - set(SECTIONS))
        if unknown:
            raise ConfigError(f"unknown section(s) {', '.join(f'[{u}]' for u in unknown)}; "
                              f"allowed: {', '.join(f'[{s}]' for s in SECTIONS)}")
        parts = {}
        for name, klass in SECTIONS.items():
            table = data.get(name, {})
            if not isinstance(table, dict):
                raise ConfigError(f"[{name}] must be a table")
            known = {f.name: f for f in fields(klass)}
            bad = sorted(set(table) - set(known))
            if bad:
                raise ConfigError(f"unknown key(s) in [{name}]: {', '.join(bad)}; allowed: "
                                  f"{', '.join(sorted(known))}")
            for key, value in table.items():
                default = getattr(klass(), key)
                if isinstance(default, bool) != isinstance(value, bool) or (
                        isinstance(default, str) and not isinstance(value, str)) or (
                        isinstance(default, int | float) and not isinstance(value, int | float)):
                    raise ConfigError(f"[{name}] {key} must be of type "
                                      f"{type(default).__name__}, got {value!r}")
            try:
                parts[name] = klass(**table)
            except (ParameterError, DataError, ConfigError) as exc:
                msg = str(exc)
                raise ConfigError(msg if msg.startswith("[") else f"[{name}] {msg}") from None
        cfg = cls(**parts)
        if cfg.run.hours > 24 * 7 * 52:
            raise ConfigError("[run] hours is too long for the data")
        return cfg

    @classmethod
    def from_toml(cls, path: str | Path) -> ExperimentConfig:
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise ConfigError(f"config file {path} does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"config file {path} is not valid TOML: {exc}") from None
        return cls.from_dict(data)

    def with_hours(self, hours: float | None) -> ExperimentConfig:
        if hours is None:
            return self
        return ExperimentConfig.from_dict({**self.to_dict(), "run": {**asdict(self.run),
                                                                     "hours": hours}})

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return {name: asdict(getattr(self, name)) for name in SECTIONS}

    def to_toml(self) -> str:
        lines = ["# droopmpc experiment configuration (defaults reproduce the paper's study)"]
        for name, table in self.to_dict().items():
            lines.append(f"\n[{name}]")
            for key, value in table.items():
                lines.append(f"{key} = {_toml_value(value)}")
        return "\n".join(lines) + "\n"


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")
