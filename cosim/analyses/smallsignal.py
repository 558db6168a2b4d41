"""Small-signal model of the droop-controlled plant, and transient measures.

Derivation (the plant equations (7a)-(7b) with the network, as in
fmu/DroopMicrogrid/model.c; limiters inactive, inputs constant). Any number of
connected grid-forming units i (the FCs that are on and every battery), each
with a_i = V_i V_0 / X_i, are linearised at an equilibrium where
p_i = a_i sin(theta_i - theta_0), with synchronising coefficients
k_i = a_i cos(theta_i - theta_0) = sqrt(a_i^2 - p_i^2). The PCC has no inertia
and carries the fixed balance sum_i p_i = P, so sum_i dp_i = 0 gives
d theta_0 = sum_i k_i d theta_i / sum_i k_i and dp = L d theta with

    L = diag(k) - k k^T / sum(k)     (symmetric, L 1 = 0: a common rotation
                                      changes no power).

With (7a,b) the state (d theta, dpm) obeys

    d theta/dt = -diag(chi) dpm + diag(chi) du
    dpm/dt = diag(1/tau) (L d theta - dpm)

whose 2N eigenvalues are the N-unit modes and one 0 (the common rotation, no
power flows). For two units with tau_F = tau_B = tau the sum pm_F + pm_B
decays at -1/tau and the rest is a second-order system with
omega_n^2 = (chi_F + chi_B) k_e / tau, k_e = k_F k_B / (k_F + k_B), and
zeta = 1 / (2 sqrt(tau (chi_F + chi_B) k_e)); with one unit against a stiff bus
(k_e -> k) this is the familiar zeta = 1 / (2 sqrt(chi tau V^2 / X)). With every
FC off and one battery, it carries P algebraically: no oscillatory mode, only
its filter lag -1/tau_B. Damping falls as the gains grow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Modes:
    eigenvalues: np.ndarray
    zeta: float         # damping ratio of the least damped oscillatory pair (1 if none)
    omega_n: float      # its natural frequency, rad/s (nan if none)
    sigma_min: float    # slowest decay rate -max Re(lambda), 1/s


def modes(A: np.ndarray) -> Modes:
    lam = np.linalg.eigvals(A)
    osc = lam[np.abs(lam.imag) > 1e-9]
    if len(osc):
        wn = np.abs(osc)
        z = -osc.real / wn
        i = int(np.argmin(z))
        zeta, omega_n = float(z[i]), float(wn[i])
    else:
        zeta, omega_n = 1.0, float("nan")
    return Modes(lam, zeta, omega_n, float(-lam.real.max()))


def coefficients(p, a) -> np.ndarray:
    """k_i = a_i cos(theta_i - theta_0) = sqrt(a_i^2 - p_i^2) at the powers p."""
    return np.sqrt(np.maximum(np.asarray(a, float) ** 2 - np.asarray(p, float) ** 2, 0.0))


def state_matrix(chi, tau, k) -> np.ndarray:
    """The 2N x 2N matrix of the module docstring for the connected units' gains,
    filters and synchronising coefficients."""
    chi, tau, k = (np.asarray(v, dtype=float) for v in (chi, tau, k))
    n = len(k)
    L = np.diag(k) - np.outer(k, k) / k.sum()
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = -np.diag(chi)
    A[n:, :n] = L / tau[:, None]
    A[n:, n:] = -np.diag(1.0 / tau)
    return A


def plant_modes(chi, tau, k) -> Modes:
    """The modes of the connected units, the common rotation's zero eigenvalue left
    out (one unit alone: its filter lag -1/tau only)."""
    A = state_matrix(chi, tau, k)
    lam = np.linalg.eigvals(A)
    keep = np.ones(len(lam), dtype=bool)
    keep[int(np.argmin(np.abs(lam)))] = False
    m = modes(np.diag(lam[keep]))
    return Modes(lam[keep], m.zeta, m.omega_n, m.sigma_min)


def step_response(chi, tau, k, du, t: np.ndarray) -> np.ndarray:
    """Deviation of every unit's power from its old equilibrium after a step du in
    the setpoints at t = 0, by the linear model (rows: times, columns: units)."""
    chi, du = np.asarray(chi, float), np.asarray(du, float)
    n = len(chi)
    A = state_matrix(chi, tau, k)
    b = np.concatenate([chi * du, np.zeros(n)])
    # x' = A x + b, x(0) = 0; A is singular (common rotation): integrate on its
    # eigenbasis, where the zero mode grows linearly with t
    lam, V = np.linalg.eig(A)
    c = np.linalg.solve(V, b.astype(complex))
    small = np.abs(lam) < 1e-9
    lam_safe = np.where(small, 1.0, lam)
    coef = np.where(small[None, :], t[:, None] + 0j,
                    (np.exp(np.outer(t, lam)) - 1.0) / lam_safe[None, :])
    x = (V[None, :, :] * (c * coef)[:, None, :]).sum(axis=2).real
    L = np.diag(np.asarray(k, float)) - np.outer(k, k) / np.sum(k)
    return x[:, :n] @ L.T


def settling_time(t: np.ndarray, err: np.ndarray, band: float) -> float:
    """First time after which |err| stays within ``band`` (t[0] if always inside,
    nan if it never settles)."""
    out = np.flatnonzero(np.abs(err) > band)
    if len(out) == 0:
        return float(t[0])
    if out[-1] == len(t) - 1:
        return float("nan")
    return float(t[out[-1] + 1])


def damping_from_peaks(t: np.ndarray, err: np.ndarray) -> tuple[float, float]:
    """(zeta, omega_d) from the logarithmic decrement of successive extrema of err."""
    e = np.asarray(err)
    i = np.flatnonzero((np.abs(e[1:-1]) >= np.abs(e[:-2])) &
                       (np.abs(e[1:-1]) > np.abs(e[2:]))) + 1
    i = i[np.abs(e[i]) > 1e-6 * np.abs(e).max()]
    if len(i) < 3:
        return 1.0, float("nan")
    amp, tp = np.abs(e[i]), t[i]
    # extrema alternate sign every half period: decrement per half period
    delta = np.log(amp[:-1] / amp[1:])
    d = float(np.median(delta))
    half = float(np.median(np.diff(tp)))
    zeta = d / np.sqrt(np.pi**2 + d**2)
    return zeta, np.pi / half


def overshoot(err: np.ndarray, step: float) -> float:
    """Largest excursion beyond the final value, relative to the step size."""
    if abs(step) < 1e-12:
        return 0.0
    return float(max(0.0, np.max(np.sign(step) * np.asarray(err))) / abs(step))
