"""An independent Python statement of the plant equations, for checking the FMU.

Same physics as ``fmu/DroopMicrogrid/model.c`` (eq. (7a)-(7b) with the
network), written separately so the FMU can be compared with a stiff reference
solver (scipy ``solve_ivp`` Radau) and timed against it; not used by the
studies, which always run the FMU. Written with absolute angles and complex
phasors rather than model.c's angles relative to the first battery. States, for
the units of a :class:`microgrid.Topology` in order: theta_i, pm_i (per unit),
p_PV, x_b (per battery), xi_i^up, xi_i^lo (per unit; the energy integrals are
left out). For the paper's two units: theta_F, theta_B, pm_F, pm_B, p_PV, x_B,
xi_F^up, xi_F^lo, xi_B^up, xi_B^lo.
"""

from __future__ import annotations

import numpy as np

from microgrid import Topology

from .parameters import PIN_DEPTH, PlantDynamics
from .steady_state import droop_sharing


def network(theta: np.ndarray, a: np.ndarray, P: float) -> tuple[float, np.ndarray]:
    """PCC angle and unit powers for sum_i a_i sin(theta_i - theta_0) = P: with
    Z = sum_i a_i e^{j theta_i} = R e^{j psi} the sum is R sin(psi - theta_0)."""
    Z = np.sum(a * np.exp(1j * theta))
    R, psi = abs(Z), np.angle(Z)
    if abs(P) >= R:
        raise ArithmeticError(f"loss of synchronism: |P| = {abs(P):.4g} >= R = {R:.4g}")
    theta_0 = psi - np.arcsin(P / R)
    return theta_0, a * np.sin(theta - theta_0)


def rhs(t: float, s: np.ndarray, u: dict, topology: Topology,
        dynamics: PlantDynamics) -> np.ndarray:
    """Right-hand side of the plant of ``topology``; ``u`` holds the plant inputs by
    name (u_<n>, chi_<n>, delta_<n> for an FC, u_PV, w_PV, w_L)."""
    units = topology.units
    k_lim, x_band = dynamics.k_lim, dynamics.x_band
    n = len(units)
    bats = [i for i, U in enumerate(units) if U.stores]
    th, pm = s[:n], s[n:2 * n]
    p_pv = s[2 * n]
    x = s[2 * n + 1:2 * n + 1 + len(bats)]
    xi = s[2 * n + 1 + len(bats):].reshape(n, 2)
    on = np.array([bool(u.get(f"delta_{U.name}", True)) for U in units])
    a = np.array([U.V * dynamics.V_0 / U.X for U in units]) * on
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
    _, p = network(th, a, P)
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
        _, pf = network(th[free], a[free], P - fixed[held != 0].sum())
        p = np.where(held != 0, fixed, 0.0)
        p[free] = pf
        p_net = np.where(held != 0, p_net, p)
    if np.sum(held != 0) > 1:  # each held battery's network power with it alone free
        for i in np.flatnonzero(held):
            free = on & ((held == 0) | (np.arange(n) == i))
            others = (held != 0) & (np.arange(n) != i)
            _, pf = network(th[free], a[free], P - p[others].sum())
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
    d[2 * n] = (min(u["u_PV"], u["w_PV"]) - p_pv) / dynamics.tau_PV
    d[2 * n + 1:2 * n + 1 + len(bats)] = -p[bats] / 3600.0
    dxi = np.zeros((n, 2))
    dxi[:, 0] = np.where(on, k_lim * np.maximum(pm - pmax, -xi[:, 0]), 0.0)
    dxi[:, 1] = np.where(on, k_lim * np.minimum(pm - pmin, -xi[:, 1]), 0.0)
    d[2 * n + 1 + len(bats):] = dxi.ravel()
    return d


def steady_start(u: dict, topology: Topology, dynamics: PlantDynamics) -> np.ndarray:
    """State of the synchronized steady state (eq. (8)-(9)) for inputs u, the
    batteries at their x_0."""
    units = topology.units
    p, p_pv, _ = droop_sharing(u, u["w_PV"], u["w_L"])
    n = len(units)
    th = np.array([np.arcsin(float(p[U.name]) * U.X / (U.V * dynamics.V_0)) for U in units])
    pm = np.array([float(p[U.name]) for U in units])
    x0 = [U.x_0 for U in units if U.stores]
    return np.concatenate([th, pm, [float(p_pv)], x0, np.zeros(2 * n)])


def powers(s: np.ndarray, u: dict, topology: Topology, dynamics: PlantDynamics) -> np.ndarray:
    """The unit powers of a state without limiters, holding or shedding active."""
    units = topology.units
    n = len(units)
    on = np.array([bool(u.get(f"delta_{U.name}", True)) for U in units])
    a = np.array([U.V * dynamics.V_0 / U.X for U in units]) * on
    return network(s[:n], a, u["w_L"] - s[2 * n])[1]
