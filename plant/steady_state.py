"""Synchronized-motion (steady-state) power sharing, eq. (8)-(9) of the paper.

In synchronized motion all grid-forming units run at one frequency and the
filters have settled (p_i^m = p_i), so the droop law (7a) gives
chi_i (p_i - u_i) = mu for every connected unit i, and the balance (6a),
sum_i p_i = w_L - p_PV, fixes the common frequency deviation

    mu = (w_L - p_PV - sum_on u_i) / sum_on (1 / chi_i),   p_i = u_i + mu / chi_i,

with p_PV = min(u_PV, w_PV) (eq. (2)). This is the model the MPC plans with and
the reference the FMU is checked against; it ignores the plant's limiters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SteadyState:
    p_F: float | np.ndarray
    p_B: float | np.ndarray
    p_PV: float | np.ndarray
    mu: float | np.ndarray  # omega_d - omega, rad/s


def steady_state(u_F, u_B, u_PV, chi_F, chi_B, w_PV, w_L, delta_F=True) -> SteadyState:
    """Steady-state powers and frequency deviation for constant inputs, eq. (8)-(9).

    Scalars give floats; arrays (one entry per sample) give arrays. chi_F is
    ignored where the FC is off (the MPC reports it as 0 there).
    """
    on = np.asarray(delta_F, dtype=bool)
    chi_F, chi_B = np.asarray(chi_F, dtype=float), np.asarray(chi_B, dtype=float)
    if not np.all(chi_B > 0):
        raise ValueError(f"chi_B = {chi_B} must be > 0 rad/(s pu)")
    if not np.all(chi_F[...] > 0, where=on):
        raise ValueError(f"chi_F = {chi_F} must be > 0 rad/(s pu) while the FC is on")
    chi_F_on = np.where(on, chi_F, 1.0)  # no division by an unused zero gain
    p_pv = np.minimum(u_PV, w_PV)
    inv = 1.0 / chi_B + np.where(on, 1.0 / chi_F_on, 0.0)
    mu = (np.asarray(w_L) - p_pv - u_B - np.where(on, u_F, 0.0)) / inv
    p_f = np.where(on, u_F + mu / chi_F_on, 0.0)
    values = (p_f, u_B + mu / chi_B, p_pv, mu)
    return SteadyState(*(float(v) if np.ndim(v) == 0 else v for v in values))
