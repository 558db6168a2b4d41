"""An independent Python statement of the plant equations, for checking the FMU.

Same physics as ``fmu/DroopMicrogrid/model.c`` (eq. (7a)-(7b) with the
network), written separately so the FMU can be compared with a stiff reference
solver (scipy ``solve_ivp`` Radau) and timed against it. Not used by the
study: the study always runs the FMU. States: theta_F, theta_B, pm_F, pm_B,
p_PV, x, xi_F^up, xi_F^lo, xi_B^up, xi_B^lo (the energy integrals are left out).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .parameters import PlantDynamics

PIN_DEPTH = 0.01  # pu past an energy limit over which a held battery follows the FC


@dataclass(frozen=True)
class PlantParameters(PlantDynamics):
    """The FMU's dynamics parameters plus the limits it shares with the MPC."""

    x_min: float = 0.2
    x_max: float = 3.0
    p_F_min: float = 0.2
    p_F_max: float = 2.0
    p_B_min: float = -1.0
    p_B_max: float = 1.0


def network(theta_F: float, theta_B: float, P: float, prm: PlantParameters,
            fc_on: bool = True) -> tuple[float, float, float]:
    """PCC angle and unit powers for the balance sum_i p_i = P (closed form)."""
    a_F = prm.V_F * prm.V_0 / prm.X_F if fc_on else 0.0
    a_B = prm.V_B * prm.V_0 / prm.X_B
    Z = a_F * np.exp(1j * theta_F) + a_B * np.exp(1j * theta_B)
    R, psi = abs(Z), np.angle(Z)
    if abs(P) >= R:
        raise ArithmeticError(f"loss of synchronism: |P| = {abs(P):.4g} >= R = {R:.4g}")
    theta_0 = psi - np.arcsin(P / R)
    return theta_0, a_F * np.sin(theta_F - theta_0), a_B * np.sin(theta_B - theta_0)


def rhs(t: float, s: np.ndarray, u: dict, prm: PlantParameters) -> np.ndarray:
    """Right-hand side for inputs u (u_F, u_B, u_PV, chi_F, chi_B, w_PV, w_L, delta_F)."""
    th_F, th_B, pm_F, pm_B, p_pv, x, xfu, xfl, xbu, xbl = s
    on = bool(u["delta_F"])
    pmax_B = prm.p_B_max * np.clip((x - prm.x_min) / prm.x_band, 0, 1)
    pmin_B = prm.p_B_min * np.clip((prm.x_max - x) / prm.x_band, 0, 1)
    pmax_F, pmin_F = (prm.p_F_max, prm.p_F_min) if on else (0.0, 0.0)
    demand = u["w_L"] - p_pv
    P = min(max(demand, pmin_F + pmin_B), pmax_F + pmax_B)
    if demand < pmin_F + pmin_B and (pmin_F + pmin_B - demand) >= p_pv:
        P = demand + max(p_pv, 0.0)
    _, p_F, p_B = network(th_F, th_B, P, prm, on)
    # hard energy limits inside the SoC band: the battery is held on them and the
    # FC carries the rest (see fmu/DroopMicrogrid/model.c)
    in_hi, in_lo = (prm.x_max - x) / prm.x_band < 1, (x - prm.x_min) / prm.x_band < 1
    pinned, p_net = 0, p_B
    if on and ((in_hi and p_B < pmin_B) or (in_lo and p_B > pmax_B)):
        pinned = -1 if p_B < pmin_B else 1
        p_B = pmin_B if pinned < 0 else pmax_B
        p_F = P - p_B
        if abs(p_F) >= prm.V_F * prm.V_0 / prm.X_F:
            raise ArithmeticError("loss of synchronism with the battery on its energy limit")
    d = np.zeros(10)
    if on:
        d[0] = -u["chi_F"] * (pm_F - u["u_F"] + xfu + xfl)
        d[2] = (p_F - pm_F) / prm.tau_F
        d[6] = prm.k_lim * max(pm_F - pmax_F, -xfu)
        d[7] = prm.k_lim * min(pm_F - pmin_F, -xfl)
    d[1] = -u["chi_B"] * (pm_B - u["u_B"] + xbu + xbl)
    d[3] = (p_B - pm_B) / prm.tau_B
    d[4] = (min(u["u_PV"], u["w_PV"]) - p_pv) / prm.tau_PV
    d[5] = -p_B / 3600.0
    d[8] = prm.k_lim * max(pm_B - pmax_B, -xbu)
    d[9] = prm.k_lim * min(pm_B - pmin_B, -xbl)
    dphi = d[0] - d[1]
    if (pinned < 0 and dphi > 0) or (pinned > 0 and dphi < 0):  # held: follow the FC
        d[1] += np.clip(abs(p_net - p_B) / PIN_DEPTH, 0.0, 1.0) * dphi
    return d


def steady_start(u: dict, x0: float, prm: PlantParameters) -> np.ndarray:
    """State vector of the synchronized steady state (eq. (8)-(9)) for inputs u."""
    from .steady_state import steady_state

    ss = steady_state(**u)
    th_B = np.arcsin(ss.p_B * prm.X_B / (prm.V_B * prm.V_0))
    th_F = np.arcsin(ss.p_F * prm.X_F / (prm.V_F * prm.V_0)) if u["delta_F"] else 0.0
    return np.array([th_F, th_B, ss.p_F, ss.p_B, ss.p_PV, x0, 0, 0, 0, 0], dtype=float)


def powers(s: np.ndarray, u: dict, prm: PlantParameters) -> tuple[float, float]:
    """(p_F, p_B) for a state without limiters or shedding active."""
    _, p_F, p_B = network(s[0], s[1], u["w_L"] - s[4], prm, bool(u["delta_F"]))
    return p_F, p_B
