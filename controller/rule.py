"""A rule-based energy management, as most microgrids run today: no optimiser.

The baseline a user compares the MPC against (python-microgrid/pymgrid ship one
beside their MPC; HOMER calls this dispatch "cycle charging"). Every interval,
from the point forecast of the next one (net load = load - PV):

1. **Droop gains fixed** at ``chi_fixed`` for every connected unit.
2. **FC commitment with hysteresis** on the batteries' state of charge as a
   share of their usable range, sum (x - x_min) / sum (x_max - x_min): an FC that
   is off is switched on when that share is below ``soc_on`` or the forecast net
   load exceeds what the batteries can deliver over the interval (their power
   limit, and their charge above x_min spread over dT); one that is on stays on
   until the share is back at ``soc_off`` or above and the batteries can carry
   the net load. All FCs switch together.
3. **Battery first.** With the FCs off the batteries take the whole net load.
   With them on, the FCs cover the net load and charge the batteries towards
   ``soc_off`` within the interval (cycle charging to a set point), within their
   limits [sum p_min, sum p_max], shared in proportion to p_max; the batteries
   take the rest.
4. **PV curtailed only when the batteries are full**: the PV limit u_PV is the
   unit's rating unless the forecast surplus exceeds what the batteries can
   absorb over the interval (their charging limit, and their room below x_max
   spread over dT); then it is the load plus that room less the FCs' output.

The thresholds are ``[rule]`` (:class:`RuleSettings`); their defaults come from
a sweep on another year than the one the controllers are compared on
(docs/controller.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from microgrid import Topology, check_number, paper

from .decision import Decision
from .mpc import checked_state
from .parameters import MicrogridParameters, ParameterError
from .registry import Configuration, ControllerType, Section


@dataclass(frozen=True)
class RuleSettings:
    """The thresholds of the rule-based controller (``[rule]``), as shares of the
    batteries' usable range [x_min, x_max]."""

    soc_on: float = 0.2   # an FC that is off goes on below this share
    soc_off: float = 0.8  # an FC that is on goes off at or above it (and aims at it)

    def __post_init__(self) -> None:
        check_number("soc_on", self.soc_on, 0.0, 1.0)
        check_number("soc_off", self.soc_off, 0.0, 1.0)
        if not self.soc_on < self.soc_off:
            raise ParameterError(f"soc_on = {self.soc_on!r} must be below soc_off = "
                                 f"{self.soc_off!r} (the hysteresis)")


class RuleController:
    """The rule-based controller (module docstring), with the interface of
    :class:`controller.MinmaxMPC` so the closed loop runs either: ``solve`` takes the
    measured state and the forecast (the loop gives the scenarios' median as both
    bounds; their mean is the point forecast) and returns a :class:`Decision`
    whose ``path`` is ``"rule"``."""

    def __init__(self, params: MicrogridParameters | None = None,
                 topology: Topology | None = None, rule: RuleSettings | None = None):
        self.params = params or MicrogridParameters()
        self.topology = topology if topology is not None else paper()
        self.rule = rule or RuleSettings()

    def reset(self) -> None:
        """Nothing to forget: the rules read only the state and the forecast."""

    def plan_state(self) -> dict[str, np.ndarray]:
        return {"shift": np.asarray(0)}

    def restore_plan(self, state) -> None:
        """Nothing to restore (see :meth:`reset`)."""

    def solve(self, x0, delta_prev, w_PV_low, w_PV_high, w_L_low, w_L_high) -> Decision:
        t0 = time.perf_counter()
        P, T, R = self.params, self.topology, self.rule
        state = checked_state(T, x0, delta_prev)
        x0, delta_prev = state["x0"], state["delta_prev"]
        forecast = {}
        for name, lo, hi in (("PV", w_PV_low, w_PV_high), ("L", w_L_low, w_L_high)):
            a, b = float(np.ravel(lo)[0]), float(np.ravel(hi)[0])
            if not (math.isfinite(a) and math.isfinite(b)) or a > b + 1e-12:
                raise ParameterError(f"w_{name} forecast [{a!r}, {b!r}] must be finite, "
                                     "low <= high")
            forecast[name] = 0.5 * (a + b)
        dT, bats, fcs = P.dT, T.storage, T.switched
        x = {U.name: x0[U.name] for U in bats}
        share = (sum(x[U.name] - U.x_min for U in bats)
                 / sum(U.x_max - U.x_min for U in bats))
        deliver = sum(min(U.p_max, max(0.0, x[U.name] - U.x_min) / dT) for U in bats)
        absorb = sum(min(-U.p_min, max(0.0, U.x_max - x[U.name]) / dT) for U in bats)
        target = sum(min(-U.p_min, max(0.0, U.x_min + R.soc_off * (U.x_max - U.x_min)
                                       - x[U.name]) / dT) for U in bats)
        net = forecast["L"] - min(forecast["PV"], P.p_PV_max)
        was_on = any(delta_prev[U.name] for U in fcs)
        if was_on:
            on = not (share >= R.soc_off and net <= deliver)
        else:
            on = share < R.soc_on or net > deliver
        on = on and bool(fcs)
        fc_total = 0.0
        if on:
            lo, hi = sum(U.p_min for U in fcs), sum(U.p_max for U in fcs)
            fc_total = min(max(net + target, lo), hi)
        cap = sum(U.p_max for U in fcs) or 1.0
        u = {U.name: (fc_total * U.p_max / cap if on else 0.0) for U in fcs}
        battery = min(max(net - fc_total, -absorb), deliver)
        # shared in proportion to each battery's limit on the side it runs
        side = {U.name: U.p_max if battery >= 0 else -U.p_min for U in bats}
        total = sum(side.values())
        for U in bats:
            u[U.name] = battery * side[U.name] / total
        u_PV = P.p_PV_max
        if net - fc_total < -absorb:  # the batteries cannot take the surplus: curtail
            u_PV = min(max(forecast["L"] - fc_total + absorb, P.p_PV_min), P.p_PV_max)
        delta = {U.name: int(on) for U in fcs}
        chi = {U.name: (P.chi_fixed if (not U.switched or on) else 0.0) for U in T.units}
        J = P.J
        traj = {"u_PV": np.full(J, u_PV)}
        for U in T.units:
            traj[f"u_{U.name}"] = np.full(J, u[U.name])
            traj[f"chi_{U.name}"] = np.full(J, chi[U.name])
            for s in ("high", "low"):
                traj[f"p_{U.name}_{s}"] = np.full(J, u[U.name])
        for U in fcs:
            traj[f"delta_{U.name}"] = np.full(J, float(on))
        for U in bats:
            for s in ("high", "low"):
                traj[f"x_{U.name}_{s}"] = np.concatenate(
                    [[np.nan], x[U.name] - dT * u[U.name] * np.arange(1, J + 1)])
        for s in ("high", "low"):
            traj[f"mu_{s}"] = np.zeros(J)
            traj[f"p_PV_{s}"] = np.full(J, min(u_PV, forecast["PV"]))
        return Decision(u={U.name: u[U.name] for U in T.units}, u_PV=u_PV, delta=delta,
                        chi=chi, objective=math.nan, status="rule", gap=math.nan,
                        solve_time=time.perf_counter() - t0, path="rule",
                        message=f"battery share {share:.3f}, net load {net:.3f} pu",
                        trajectories=traj)


CONTROLLER = ControllerType(
    name="rule",
    build=lambda c: RuleController(c.microgrid, c.topology, c.settings),
    configurations=(Configuration("rule", "fixed", "median", "#d62728",
                                  "rule-based control on the median forecast"),),
    paths=("rule",), decided=("rule",),
    section=Section("rule", RuleSettings, {
        "soc_on": ("1", "[0, soc_off)", "Rule-based control: an FC that is off goes on when "
                   "the batteries' charge falls below this share of their range "
                   "[x_min, x_max] (or the forecast net load exceeds what they can deliver)"),
        "soc_off": ("1", "(soc_on, 1]", "Rule-based control: an FC that is on goes off when "
                    "the batteries' charge is back at this share; the FCs charge towards it"),
    }))
