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

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class SteadyState:
    p_F: float | np.ndarray
    p_B: float | np.ndarray
    p_PV: float | np.ndarray
    mu: float | np.ndarray  # omega_d - omega, rad/s


def droop_sharing(inputs: Mapping[str, Any], w_PV, w_L) -> tuple[dict, Any, Any]:
    """Synchronized-motion sharing, eq. (8)-(9), among any number of grid-forming
    units: the powers ``{unit: p_i}``, p_PV and mu.

    ``inputs`` holds the plant inputs by name: ``u_PV`` and, for every unit n,
    ``u_<n>`` and ``chi_<n>``; a fuel cell also has its on/off bit ``delta_<n>``
    (a battery has none and is always connected). Connected units share
    chi_i (p_i - u_i) = mu; an FC that is off delivers 0 and its gain is ignored.
    Scalars or arrays (one entry per sample)."""
    names = [k[2:] for k in inputs if k.startswith("u_") and k != "u_PV"]
    # batteries first, then the FCs: the order of the sums of the paper's formula
    names = ([n for n in names if f"delta_{n}" not in inputs]
             + [n for n in names if f"delta_{n}" in inputs])
    if not any(f"delta_{n}" not in inputs for n in names):
        raise ValueError("droop_sharing needs at least one battery (a unit without delta_)")
    on, chi = {}, {}
    for n in names:
        on[n] = np.asarray(inputs.get(f"delta_{n}", True), dtype=bool)
        g = np.asarray(inputs[f"chi_{n}"], dtype=float)
        if not np.all(g[...] > 0, where=on[n]):
            raise ValueError(f"chi_{n} = {g} must be > 0 rad/(s pu) while unit {n} is "
                             "connected")
        chi[n] = np.where(on[n], g, 1.0)  # no division by an unused zero gain
    p_pv = np.minimum(inputs["u_PV"], w_PV)
    inv = 1.0 / chi[names[0]]                   # a battery: always connected
    for n in names[1:]:
        inv = inv + np.where(on[n], 1.0 / chi[n], 0.0)
    net = np.asarray(w_L) - p_pv
    for n in names:
        net = net - np.where(on[n], inputs[f"u_{n}"], 0.0)
    mu = net / inv
    p = {n: np.where(on[n], inputs[f"u_{n}"] + mu / chi[n], 0.0) for n in names}
    return p, p_pv, mu


def steady_state(u_F, u_B, u_PV, chi_F, chi_B, w_PV, w_L, delta_F=True) -> SteadyState:
    """:func:`droop_sharing` of the paper's two units F and B, as one record: a thin
    convenience for the two-unit sweeps and tests.

    Scalars give floats; arrays (one entry per sample) give arrays. chi_F is
    ignored where the FC is off (the MPC reports it as 0 there).
    """
    p, p_pv, mu = droop_sharing(dict(u_F=u_F, u_B=u_B, u_PV=u_PV, delta_F=delta_F,
                                     chi_F=chi_F, chi_B=chi_B), w_PV, w_L)
    values = (p["F"], p["B"], p_pv, mu)
    return SteadyState(*(float(v) if np.ndim(v) == 0 else v for v in values))
