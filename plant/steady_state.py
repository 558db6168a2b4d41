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


@dataclass(frozen=True)
class SteadyState:
    p_F: float
    p_B: float
    p_PV: float
    mu: float  # omega_d - omega, rad/s


def steady_state(u_F: float, u_B: float, u_PV: float, chi_F: float, chi_B: float,
                 w_PV: float, w_L: float, delta_F: bool = True) -> SteadyState:
    """Steady-state powers and frequency deviation for constant inputs, eq. (8)-(9)."""
    if not chi_B > 0:
        raise ValueError(f"chi_B = {chi_B} must be > 0 rad/(s pu)")
    if delta_F and not chi_F > 0:
        raise ValueError(f"chi_F = {chi_F} must be > 0 rad/(s pu) while the FC is on")
    p_pv = min(u_PV, w_PV)
    inv = 1.0 / chi_B + (1.0 / chi_F if delta_F else 0.0)
    mu = (w_L - p_pv - u_B - (u_F if delta_F else 0.0)) / inv
    p_f = u_F + mu / chi_F if delta_F else 0.0
    return SteadyState(p_F=p_f, p_B=u_B + mu / chi_B, p_PV=p_pv, mu=mu)
