"""Parameters of the microgrid and the MPC (Table II of the paper), validated.

Every field is checked when the dataclass is constructed; a bad value raises
:class:`ParameterError` naming the field, the value and the allowed range.
Defaults reproduce Table II. Everything is per unit (10 kW base), energies in
pu h, mu in rad/s, chi in rad/(s pu).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any


class ParameterError(ValueError):
    """A parameter is outside its allowed range; the message names both."""


def check_number(name: str, value: Any, lo: float | None = None, hi: float | None = None, *,
                 lo_open: bool = False, hi_open: bool = False, integer: bool = False) -> None:
    """Raise ParameterError naming ``name`` unless ``value`` is a finite number in the
    range (open or closed at either end, ``None`` for unbounded)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    if integer and not isinstance(value, int):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    if not math.isfinite(value):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    lo_ok = lo is None or (value > lo if lo_open else value >= lo)
    hi_ok = hi is None or (value < hi if hi_open else value <= hi)
    if not (lo_ok and hi_ok):
        left = "(" if lo_open or lo is None else "["
        right = ")" if hi_open or hi is None else "]"
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise ParameterError(f"{name} = {value!r} is outside the allowed range "
                             f"{left}{lo_s}, {hi_s}{right}")


def check_interval(name: str, lo: float, hi: float, *, allow_equal: bool = True) -> None:
    if lo > hi or (not allow_equal and lo == hi):
        raise ParameterError(f"{name}: the interval [{lo:g}, {hi:g}] is empty "
                             f"({name}_min must be {'<=' if allow_equal else '<'} {name}_max)")


# the two statements of the sharing (10)-(13) that Problem1 can build (problem.py):
# "shares", the exact convex projection, and "paper", the literal bilinear form
FORMULATIONS = ("shares", "paper")


@dataclass(frozen=True)
class MicrogridParameters:
    """Microgrid limits, costs and MPC settings of Problem 1 (Table II)."""

    # unit limits, eq. (1), (4), (5)
    p_B_min: float = -1.0
    p_B_max: float = 1.0
    p_F_min: float = 0.2
    p_F_max: float = 2.0
    p_PV_min: float = 0.0
    p_PV_max: float = 4.0
    # storage, eq. (3)
    x_min: float = 0.2
    x_max: float = 3.0
    x_0: float = 0.3
    # frequency band, eq. (13) (Table II; the paper's text says +-0.5 Hz = +-3.14 rad/s)
    mu_min: float = -0.314
    mu_max: float = 0.314
    # droop gain limits, eq. (12), and the gains of the fixed configuration
    chi_min: float = 0.314
    chi_max: float = 3.141
    chi_fixed: float = 0.5
    # costs, eq. (14)-(17)
    c_PV: float = 1.0      # c''_PV
    c_B: float = 0.1       # c''_B
    c_Fru: float = 0.13    # c_Fru
    c_Fru_lin: float = 1.56  # c'_Fru
    c_Fsw: float = 0.9
    gamma: float = 0.2
    # MPC
    J: int = 6
    dT: float = 0.5        # h
    delta_F_0: int = 1

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("J", "delta_F_0"):
                continue
            check_number(f.name, v)
        check_number("p_B_min", self.p_B_min, None, 0.0, hi_open=True)
        check_number("p_B_max", self.p_B_max, 0.0, None, lo_open=True)
        check_number("p_F_min", self.p_F_min, 0.0, None)
        check_interval("p_F", self.p_F_min, self.p_F_max, allow_equal=False)
        check_number("p_PV_min", self.p_PV_min, 0.0, None)
        check_interval("p_PV", self.p_PV_min, self.p_PV_max, allow_equal=False)
        check_number("x_min", self.x_min, 0.0, None, lo_open=True)
        check_interval("x", self.x_min, self.x_max, allow_equal=False)
        check_number("x_0", self.x_0, self.x_min, self.x_max)
        check_number("mu_min", self.mu_min, None, 0.0)
        check_number("mu_max", self.mu_max, 0.0, None)
        check_number("chi_min", self.chi_min, 0.0, None, lo_open=True)
        check_interval("chi", self.chi_min, self.chi_max)
        # the deviation bounds of problem.py (chi_min d in [mu_min, mu_max]) hold only
        # for gains of at least chi_min, so the fixed gain must lie in the range too
        check_number("chi_fixed", self.chi_fixed, self.chi_min, self.chi_max)
        for name in ("c_PV", "c_B", "c_Fru", "c_Fru_lin", "c_Fsw"):
            check_number(name, getattr(self, name), 0.0, None)
        check_number("gamma", self.gamma, 0.0, 1.0, lo_open=True)
        check_number("J", self.J, 1, 48, integer=True)
        check_number("dT", self.dT, 0.0, 24.0, lo_open=True)
        per_day = 24.0 / self.dT
        if abs(per_day - round(per_day)) > 1e-9:
            raise ParameterError(f"dT = {self.dT!r} h must divide 24 h (the forecasts' daily "
                                 "season), e.g. 0.25, 0.5 or 1")
        if round(per_day) < self.J:
            raise ParameterError(f"J = {self.J} steps of dT = {self.dT:g} h exceed one day "
                                 f"(the forecasts' season): J <= {round(per_day)}")
        check_number("delta_F_0", self.delta_F_0, 0, 1, integer=True)

    @property
    def interval_s(self) -> float:
        """The MPC interval dT in seconds: the one interval the MPC, the master, the
        forecasts, the metrics and the validation all read."""
        return self.dT * 3600.0

    @property
    def steps_per_day(self) -> int:
        """MPC intervals per day: the season of the forecast models."""
        return int(round(24.0 / self.dT))

    # -- big-M constants (tightest valid values, see problem.py) -------------------
    @property
    def M_F(self) -> float:
        """Upper big-M of (11a,d): when delta_F = 1, (p_F - u_F) chi_F = mu <= mu_max;
        when delta_F = 0 the left side is 0 and (11d) needs M_F >= mu_max."""
        return self.mu_max

    @property
    def m_F(self) -> float:
        """Lower big-M of (11b,c): symmetric to :attr:`M_F` with mu >= mu_min."""
        return self.mu_min

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "microgrid") -> MicrogridParameters:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ParameterError(f"unknown key(s) in [{where}]: {', '.join(unknown)}; "
                                 f"allowed: {', '.join(sorted(known))}")
        return cls(**data)

    @classmethod
    def from_toml(cls, path: str | Path) -> MicrogridParameters:
        """Load from a TOML file, from its ``[microgrid]`` table if it has one."""
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
        return cls.from_dict(data.get("microgrid", data))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class SolverSettings:
    """How Problem 1 is solved."""

    backend: str = "scip"
    formulation: str = "shares"  # sharing (10)-(13): "shares" (exact, convex) or "paper"
    # s, per solve: far inside the 1800-s MPC interval, and far above the slowest
    # solve of the studies on a machine kept busy by other work (2.2 s measured,
    # four units, 2 cores shared with 2 CPU-bound processes and two test suites),
    # so a run's plans do not depend on how busy its machine is
    time_limit: float = 60.0
    gap: float = 1e-6              # relative optimality gap that counts as optimal
    soft_penalty: float = 1e3      # exact L1 penalty on softened bounds (fallback)
    shed_penalty: float = 1e4      # penalty on unserved load in the softened problem
    threads: int = 1
    # the previous plan as a partial start: measured no effect (ratio 1.00; with the
    # heuristics off SCIP does not complete partial solutions), so off by default
    warm_start: bool = False
    tie_break: bool = True         # a Pareto robustly optimal plan among the optima
    options: dict[str, Any] = field(default_factory=dict)  # passed to the backend

    BACKENDS = ("scip", "bonmin", "gurobi")

    def __post_init__(self) -> None:
        if self.backend not in self.BACKENDS:
            raise ParameterError(f"backend = {self.backend!r} is not one of "
                                 f"{', '.join(self.BACKENDS)}")
        if self.formulation not in FORMULATIONS:
            raise ParameterError(f"formulation = {self.formulation!r} is not one of "
                                 f"{', '.join(FORMULATIONS)}")
        check_number("time_limit", self.time_limit, 0.0, None, lo_open=True)
        check_number("gap", self.gap, 0.0, 1.0)
        check_number("soft_penalty", self.soft_penalty, 0.0, None, lo_open=True)
        check_number("shed_penalty", self.shed_penalty, 0.0, None, lo_open=True)
        check_number("threads", self.threads, 1, 64, integer=True)
        for name in ("warm_start", "tie_break"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"{name} must be true or false, got "
                                     f"{getattr(self, name)!r}")
        if not isinstance(self.options, dict):
            raise ParameterError("options must be a table of backend options")
