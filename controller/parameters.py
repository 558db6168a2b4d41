"""The microgrid-wide parameters of Problem 1 (Table II of the paper), validated.

The grid-forming units' own limits and costs are in their records
(:mod:`microgrid`); what is here holds for the whole microgrid: the PV unit's
limits and cost, the frequency band, the gain range and the fixed gain, gamma,
the horizon J and the interval dT. Every field is checked when the dataclass
is constructed; a bad value raises :class:`ParameterError` naming the field,
the value and the allowed range. Defaults reproduce Table II. Everything is per
unit (10 kW base), energies in pu h, mu in rad/s, chi in rad/(s pu).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

from microgrid import ParameterError, check_interval, check_number

# the two statements of the sharing (10)-(13) that Problem1 can build (problem.py):
# "shares", the exact convex projection, and "paper", the literal bilinear form
FORMULATIONS = ("shares", "paper")


@dataclass(frozen=True)
class MicrogridParameters:
    """Microgrid-wide limits, costs and MPC settings of Problem 1 (Table II)."""

    # PV limits, eq. (1)
    p_PV_min: float = 0.0
    p_PV_max: float = 4.0
    # frequency band, eq. (13) (Table II; the paper's text says +-0.5 Hz = +-3.14 rad/s)
    mu_min: float = -0.314
    mu_max: float = 0.314
    # droop gain limits, eq. (12), and the gains of the fixed configuration
    chi_min: float = 0.314
    chi_max: float = 3.141
    chi_fixed: float = 0.5
    # costs, eq. (14)-(17)
    c_PV: float = 1.0      # c''_PV, eq. (17)
    gamma: float = 0.2
    # MPC
    J: int = 6
    dT: float = 0.5        # h

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "J":
                continue
            check_number(f.name, v)
        check_number("p_PV_min", self.p_PV_min, 0.0, None)
        check_interval("p_PV", self.p_PV_min, self.p_PV_max, allow_equal=False)
        check_number("mu_min", self.mu_min, None, 0.0)
        check_number("mu_max", self.mu_max, 0.0, None)
        check_number("chi_min", self.chi_min, 0.0, None, lo_open=True)
        check_interval("chi", self.chi_min, self.chi_max)
        # the deviation bounds of problem.py (chi_min d in [mu_min, mu_max]) hold only
        # for gains of at least chi_min, so the fixed gain must lie in the range too
        check_number("chi_fixed", self.chi_fixed, self.chi_min, self.chi_max)
        check_number("c_PV", self.c_PV, 0.0, None)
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
