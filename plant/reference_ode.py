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

:func:`algebra`, the network and the balance at one instant, is also what
:class:`plant.reference_plant.ReferencePlant` steps: one Python statement of
them, under a stiff solver here and a protocol plant there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from microgrid import Topology

from .parameters import PIN_DEPTH, PlantDynamics
from .steady_state import droop_sharing


class LossOfSynchronismError(ArithmeticError):
    """The network cannot carry the power asked of it: ``args`` are (P, R)."""

    def __init__(self, P: float, R: float):
        super().__init__(P, R)

    def __str__(self) -> str:
        P, R = self.args
        return f"loss of synchronism: |P| = {abs(P):.4g} >= R = {R:.4g}"


def network(theta: np.ndarray, a: np.ndarray, P: float) -> tuple[float, np.ndarray]:
    """PCC angle and unit powers for sum_i a_i sin(theta_i - theta_0) = P: with
    Z = sum_i a_i e^{j theta_i} = R e^{j psi} the sum is R sin(psi - theta_0)."""
    Z = np.sum(a * np.exp(1j * theta))
    R, psi = abs(Z), np.angle(Z)
    if abs(P) >= R:
        raise LossOfSynchronismError(P, R)
    theta_0 = psi - np.arcsin(P / R)
    return theta_0, a * np.sin(theta - theta_0)


@dataclass
class Algebra:
    """What follows from the states at one instant."""

    p: np.ndarray        # the units' powers
    p_net: np.ndarray    # what the network alone would give a held battery
    held: np.ndarray     # -1 / +1: held on its charge / discharge limit, 0: free
    leader: int          # the first unit not held (-1: none is held)
    theta_0: float       # PCC angle
    P: float             # what the grid-forming units carry
    p_shed: float
    p_curt: float
    pmax: np.ndarray     # the effective power limits
    pmin: np.ndarray


def algebra(theta: np.ndarray, p_pv: float, x: np.ndarray, w_L: float, on: np.ndarray,
            a: np.ndarray, pmax_on: np.ndarray, pmin_on: np.ndarray, bats: np.ndarray,
            x_min: np.ndarray, x_max: np.ndarray, x_band: float) -> Algebra:
    """The network and the balance at one instant, for absolute angles ``theta``
    and the batteries' (indices ``bats``) states of charge ``x``: ``a`` is
    V_i V_0 / X_i, ``pmax_on``, ``pmin_on`` the units' power limits (all three 0
    for a unit not connected, ``on`` False). Shedding or extra curtailment takes
    what no unit can, and a battery inside its SoC band that the sharing would
    take past its limit is held on it, the other connected units carrying the
    rest, again until none is past (at least one connected unit stays free)."""
    n = len(theta)
    lo_band, hi_band = (x - x_min) / x_band, (x_max - x) / x_band
    pmax, pmin = pmax_on.copy(), pmin_on.copy()
    pmax[bats] *= np.minimum(np.maximum(lo_band, 0.0), 1.0)
    pmin[bats] *= np.minimum(np.maximum(hi_band, 0.0), 1.0)
    cap_max, cap_min = pmax.sum(), pmin.sum()
    demand = w_L - p_pv
    p_shed = p_curt = 0.0
    if demand > cap_max:
        p_shed, P = demand - cap_max, cap_max
    elif demand < cap_min:
        p_curt = cap_min - demand
        if p_curt < p_pv:
            P = cap_min
        else:  # no PV left to curtail: the units are pushed below their minimum
            p_curt = max(p_pv, 0.0)
            P = demand + p_curt
    else:
        P = demand
    theta_0, p = network(theta, a, P)
    p_net = p
    held = np.zeros(n, dtype=int)
    leader = -1
    while min(lo_band.min(), hi_band.min()) < 1:
        changed = False
        for b, i in enumerate(bats):
            if held[i]:
                continue
            if (hi_band[b] < 1 and p[i] < pmin[i]) or (lo_band[b] < 1 and p[i] > pmax[i]):
                if np.sum(on & (held == 0)) - 1 == 0:  # no other free unit is connected
                    continue
                held[i] = -1 if p[i] < pmin[i] else 1
                changed = True
        if not changed:
            break
        free = on & (held == 0)
        p = np.where(held < 0, pmin, np.where(held > 0, pmax, p))
        leader = int(np.flatnonzero(free)[0])
        theta_0, p[free] = network(theta[free], a[free], P - p[held != 0].sum())
        p_net = np.where(held != 0, p_net, p)
    if np.sum(held != 0) > 1:  # each held battery alone free, the others held
        p_net = p_net.copy()
        for i in np.flatnonzero(held):
            free = on & ((held == 0) | (np.arange(n) == i))
            try:
                _, pf = network(theta[free], a[free],
                                P - p[(held != 0) & (np.arange(n) != i)].sum())
                p_net[i] = pf[np.flatnonzero(free).tolist().index(i)]
            except LossOfSynchronismError:
                p_net[i] = p[i]
    return Algebra(p, p_net, held, leader, float(theta_0), P, p_shed, p_curt, pmax, pmin)


def rhs(t: float, s: np.ndarray, u: dict, topology: Topology,
        dynamics: PlantDynamics) -> np.ndarray:
    """Right-hand side of the plant of ``topology``; ``u`` holds the plant inputs by
    name (u_<n>, chi_<n>, delta_<n> for an FC, u_PV, w_PV, w_L)."""
    units = topology.units
    n = len(units)
    bats = np.array([i for i, U in enumerate(units) if U.stores])
    th, pm = s[:n], s[n:2 * n]
    p_pv = s[2 * n]
    x = s[2 * n + 1:2 * n + 1 + len(bats)]
    xi = s[2 * n + 1 + len(bats):].reshape(n, 2)
    on = np.array([bool(u.get(f"delta_{U.name}", True)) for U in units])
    a = np.array([U.V * dynamics.V_0 / U.X for U in units]) * on
    alg = algebra(th, p_pv, x, u["w_L"], on, a,
                  np.array([U.p_max for U in units]) * on,
                  np.array([U.p_min for U in units]) * on, bats,
                  np.array([units[i].x_min for i in bats]),
                  np.array([units[i].x_max for i in bats]), dynamics.x_band)
    p, held = alg.p, alg.held
    d = np.zeros_like(s)
    dth = np.where(on, -np.array([u[f"chi_{U.name}"] for U in units]) * (
        pm - np.array([u[f"u_{U.name}"] for U in units]) + xi[:, 0] + xi[:, 1]), 0.0)
    for i in np.flatnonzero(held):  # drawn in to follow the leader while held
        drho = dth[alg.leader] - dth[i]
        if (held[i] < 0 and drho > 0) or (held[i] > 0 and drho < 0):
            dth[i] += min(abs(alg.p_net[i] - p[i]) / PIN_DEPTH, 1.0) * drho
    d[:n] = dth
    d[n:2 * n] = np.where(on, (p - pm) / np.array([U.tau for U in units]), 0.0)
    d[2 * n] = (min(u["u_PV"], u["w_PV"]) - p_pv) / dynamics.tau_PV
    d[2 * n + 1:2 * n + 1 + len(bats)] = -p[bats] / 3600.0
    dxi = np.zeros((n, 2))
    dxi[:, 0] = np.where(on, dynamics.k_lim * np.maximum(pm - alg.pmax, -xi[:, 0]), 0.0)
    dxi[:, 1] = np.where(on, dynamics.k_lim * np.minimum(pm - alg.pmin, -xi[:, 1]), 0.0)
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
