"""A deadband controller: the FCs run while the forecast net load is above a band.

Each step, from the mean of the first forecast interval (net load = load - PV):
the FCs are on while the net load exceeds ``[deadband] fc_on_above`` or the
batteries' charge is below ``soc_floor`` of their usable range; an FC that is on
takes the net load within its limits, the batteries the rest within what they can
deliver or absorb over the interval; PV is never curtailed; every gain is
``chi_fixed``. No optimiser: a stand-in for a controller a user brings, built
only from droopmpc's public seams (controller.registry, controller.decision).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from controller.decision import Decision
from controller.registry import Configuration, ControllerType, Section


@dataclass(frozen=True)
class DeadbandSettings:
    fc_on_above: float = 0.6   # pu of net load
    soc_floor: float = 0.25    # share of the batteries' usable range

    def __post_init__(self) -> None:
        if not (isinstance(self.fc_on_above, int | float) and 0 <= self.fc_on_above <= 10):
            raise ValueError(f"fc_on_above = {self.fc_on_above!r} must be in [0, 10] pu")
        if not (isinstance(self.soc_floor, int | float) and 0 <= self.soc_floor <= 1):
            raise ValueError(f"soc_floor = {self.soc_floor!r} must be in [0, 1]")


class Deadband:
    def __init__(self, params, topology, settings: DeadbandSettings):
        self.params, self.topology, self.settings = params, topology, settings

    def plan_state(self) -> dict:
        return {}

    def restore_plan(self, state) -> None:
        """Nothing to restore: each step reads only the state and the forecast."""

    def solve(self, x0, delta_prev, w_PV_low, w_PV_high, w_L_low, w_L_high) -> Decision:
        t0 = time.perf_counter()
        P, T, S = self.params, self.topology, self.settings
        net = 0.5 * (w_L_low[0] + w_L_high[0]) - min(0.5 * (w_PV_low[0] + w_PV_high[0]),
                                                     P.p_PV_max)
        bats, fcs = T.storage, T.switched
        share = (sum(x0[U.name] - U.x_min for U in bats)
                 / sum(U.x_max - U.x_min for U in bats))
        on = bool(fcs) and (net > S.fc_on_above or share < S.soc_floor)
        u = {U.name: 0.0 for U in T.units}
        if on:
            for U in fcs:
                u[U.name] = min(max(net / len(fcs), U.p_min), U.p_max)
        rest = net - sum(u[U.name] for U in fcs)
        for U in bats:
            deliver = min(U.p_max, max(0.0, x0[U.name] - U.x_min) / P.dT)
            absorb = min(-U.p_min, max(0.0, U.x_max - x0[U.name]) / P.dT)
            u[U.name] = min(max(rest / len(bats), -absorb), deliver)
        return Decision(u=u, u_PV=P.p_PV_max, delta={U.name: int(on) for U in fcs},
                        chi={U.name: (P.chi_fixed if (not U.switched or on) else 0.0)
                             for U in T.units},
                        objective=math.nan, status="deadband", gap=math.nan,
                        solve_time=time.perf_counter() - t0, path="deadband",
                        message=f"net load {net:.3f} pu, battery share {share:.3f}",
                        trajectories={"mu_high": np.zeros(P.J), "mu_low": np.zeros(P.J)})


CONTROLLER = ControllerType(
    name="deadband",
    build=lambda c: Deadband(c.microgrid, c.topology, c.settings),
    configurations=(Configuration("deadband", "fixed", "median", "#17becf",
                                  "FCs on above a net-load deadband (an example plug-in)"),),
    paths=("deadband",), decided=("deadband",),
    section=Section("deadband", DeadbandSettings, {
        "fc_on_above": ("pu", "[0, 10]", "Deadband control: the FCs run above this "
                        "forecast net load"),
        "soc_floor": ("1", "[0, 1]", "Deadband control: and below this share of the "
                      "batteries' usable range"),
    }))
