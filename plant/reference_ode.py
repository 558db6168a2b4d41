"""An independent Python statement of the plant equations, for checking the FMU.

Same physics as ``fmu/DroopMicrogrid/model.c`` (eq. (7a)-(7b) with the
network), written separately so the FMU can be compared with a stiff reference
solver (scipy ``solve_ivp`` Radau) and timed against it. Not used by the
study: the study always runs the FMU. States: theta_F, theta_B, pm_F, pm_B,
p_PV, x, xi_F^up, xi_F^lo, xi_B^up, xi_B^lo (the energy integrals are left out).
``rhs_units`` states the same for any number of units (absolute angles, complex
phasors), against the FMU generated for a larger microgrid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .parameters import PIN_DEPTH, PlantDynamics
from .steady_state import droop_sharing, steady_state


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
    ss = steady_state(**u)
    th_B = np.arcsin(ss.p_B * prm.X_B / (prm.V_B * prm.V_0))
    th_F = np.arcsin(ss.p_F * prm.X_F / (prm.V_F * prm.V_0)) if u["delta_F"] else 0.0
    return np.array([th_F, th_B, ss.p_F, ss.p_B, ss.p_PV, x0, 0, 0, 0, 0], dtype=float)


def powers(s: np.ndarray, u: dict, prm: PlantParameters) -> tuple[float, float]:
    """(p_F, p_B) for a state without limiters or shedding active."""
    _, p_F, p_B = network(s[0], s[1], u["w_L"] - s[4], prm, bool(u["delta_F"]))
    return p_F, p_B


# -- any number of units ---------------------------------------------------------------
# The same physics for N_FC fuel cells and N_BAT batteries (plant.generate.PlantUnit),
# written with absolute angles and complex phasors rather than model.c's relative
# angles: states theta_i, pm_i (per unit), p_PV, x_b (per battery), xi_i^up, xi_i^lo.


def network_units(theta: np.ndarray, a: np.ndarray, P: float) -> tuple[float, np.ndarray]:
    """PCC angle and unit powers for sum_i a_i sin(theta_i - theta_0) = P: with
    Z = sum_i a_i e^{j theta_i} = R e^{j psi} the sum is R sin(psi - theta_0)."""
    Z = np.sum(a * np.exp(1j * theta))
    R, psi = abs(Z), np.angle(Z)
    if abs(P) >= R:
        raise ArithmeticError(f"loss of synchronism: |P| = {abs(P):.4g} >= R = {R:.4g}")
    theta_0 = psi - np.arcsin(P / R)
    return theta_0, a * np.sin(theta - theta_0)


def rhs_units(t: float, s: np.ndarray, u: dict, units, shared, k_lim: float = 0.5,
              x_band: float = 0.01) -> np.ndarray:
    """Right-hand side for N units; ``u`` holds the plant inputs by name (u_<n>,
    chi_<n>, delta_<n> for an FC, u_PV, w_PV, w_L)."""
    n = len(units)
    bats = [i for i, U in enumerate(units) if U.kind == "battery"]
    th, pm = s[:n], s[n:2 * n]
    p_pv = s[2 * n]
    x = s[2 * n + 1:2 * n + 1 + len(bats)]
    xi = s[2 * n + 1 + len(bats):].reshape(n, 2)
    on = np.array([bool(u.get(f"delta_{U.name}", True)) for U in units])
    a = np.array([U.V * shared.V_0 / U.X for U in units]) * on
    pmax = np.array([U.p_max for U in units]) * on
    pmin = np.array([U.p_min for U in units]) * on
    lo_band, hi_band = np.full(n, 2.0), np.full(n, 2.0)
    for b, i in enumerate(bats):
        U = units[i]
        lo_band[i], hi_band[i] = (x[b] - U.x_min) / x_band, (U.x_max - x[b]) / x_band
        pmax[i] = U.p_max * np.clip(lo_band[i], 0, 1)
        pmin[i] = U.p_min * np.clip(hi_band[i], 0, 1)
    demand = u["w_L"] - p_pv
    P = min(max(demand, pmin.sum()), pmax.sum())
    if demand < pmin.sum() and (pmin.sum() - demand) >= p_pv:
        P = demand + max(p_pv, 0.0)
    _, p = network_units(th, a, P)
    p_net = p.copy()
    # batteries past an energy limit inside their band are held on it and the free
    # connected units carry the rest, again until none is past its limit
    held = np.zeros(n, dtype=int)
    while True:
        new = [i for i in bats if not held[i] and (
            (hi_band[i] < 1 and p[i] < pmin[i]) or (lo_band[i] < 1 and p[i] > pmax[i]))
            and np.sum(on & (held == 0)) > 1]
        if not new:
            break
        for i in new:
            held[i] = -1 if p[i] < pmin[i] else 1
        free = on & (held == 0)
        fixed = np.where(held < 0, pmin, pmax)
        _, pf = network_units(th[free], a[free], P - fixed[held != 0].sum())
        p = np.where(held != 0, fixed, 0.0)
        p[free] = pf
        p_net = np.where(held != 0, p_net, p)
    if np.sum(held != 0) > 1:  # each held battery's network power with it alone free
        for i in np.flatnonzero(held):
            free = on & ((held == 0) | (np.arange(n) == i))
            others = (held != 0) & (np.arange(n) != i)
            _, pf = network_units(th[free], a[free], P - p[others].sum())
            p_net[i] = pf[np.flatnonzero(free).tolist().index(i)]
    d = np.zeros_like(s)
    dth = np.where(on, -np.array([u[f"chi_{U.name}"] for U in units]) * (
        pm - np.array([u[f"u_{U.name}"] for U in units]) + xi[:, 0] + xi[:, 1]), 0.0)
    leader = int(np.flatnonzero(on & (held == 0))[0])
    for i in np.flatnonzero(held):
        drho = dth[leader] - dth[i]
        if (held[i] < 0 and drho > 0) or (held[i] > 0 and drho < 0):
            dth[i] += np.clip(abs(p_net[i] - p[i]) / PIN_DEPTH, 0.0, 1.0) * drho
    d[:n] = dth
    d[n:2 * n] = np.where(on, (p - pm) / np.array([U.tau for U in units]), 0.0)
    d[2 * n] = (min(u["u_PV"], u["w_PV"]) - p_pv) / shared.tau_PV
    d[2 * n + 1:2 * n + 1 + len(bats)] = -p[bats] / 3600.0
    dxi = np.zeros((n, 2))
    dxi[:, 0] = np.where(on, k_lim * np.maximum(pm - pmax, -xi[:, 0]), 0.0)
    dxi[:, 1] = np.where(on, k_lim * np.minimum(pm - pmin, -xi[:, 1]), 0.0)
    d[2 * n + 1 + len(bats):] = dxi.ravel()
    return d


def steady_start_units(u: dict, units, shared) -> np.ndarray:
    """State of the synchronized steady state (eq. (8)-(9), N units) for inputs u,
    the batteries at their x_0."""
    p, p_pv, _ = droop_sharing(u, u["w_PV"], u["w_L"])
    n = len(units)
    th = np.array([np.arcsin(float(p[U.name]) * U.X / (U.V * shared.V_0)) for U in units])
    pm = np.array([float(p[U.name]) for U in units])
    x0 = [U.x_0 for U in units if U.kind == "battery"]
    return np.concatenate([th, pm, [float(p_pv)], x0, np.zeros(2 * n)])


def powers_units(s: np.ndarray, u: dict, units, shared) -> np.ndarray:
    """The unit powers of a state without limiters, holding or shedding active."""
    n = len(units)
    on = np.array([bool(u.get(f"delta_{U.name}", True)) for U in units])
    a = np.array([U.V * shared.V_0 / U.X for U in units]) * on
    return network_units(s[:n], a, u["w_L"] - s[2 * n])[1]
