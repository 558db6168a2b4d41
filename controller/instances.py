"""Seeded random instances of Problem 1 with realistic forecast intervals.

Used by the tests and by ``benchmarks/mpc_speed.py``. An instance is a time of
day, a clear-sky PV bell scaled by cloudiness, a household-like load, intervals
that widen with the horizon step (as ARIMA scenario bands do), a state of
charge and the previous FC state.
"""

from __future__ import annotations

import numpy as np

from .parameters import MicrogridParameters


def random_instance(rng: np.random.Generator, params: MicrogridParameters | None = None
                    ) -> dict:
    """Keyword arguments for :meth:`controller.MinmaxMPC.solve`."""
    P = params or MicrogridParameters()
    J, dT = P.J, P.dT
    hour = rng.uniform(0, 24)
    hours = hour + dT * np.arange(1, J + 1)
    day = np.clip(np.sin(np.pi * ((hours % 24) - 6) / 12), 0, None)
    cloud = rng.uniform(0.3, 1.0)
    pv = 3.2 * cloud * day
    load = 0.9 + 0.35 * np.sin(2 * np.pi * (hours - 14) / 24) + rng.normal(0, 0.08, J)
    widen = np.sqrt(np.arange(1, J + 1))
    pv_half = (0.08 + 0.25 * rng.uniform()) * pv * widen
    load_half = (0.04 + 0.04 * rng.uniform()) * widen
    w_PV_low = np.clip(pv - pv_half, 0, P.p_PV_max)
    w_PV_high = np.clip(pv + pv_half, 0, P.p_PV_max)
    w_L_low = np.clip(load - load_half, 0.05, None)
    w_L_high = load + load_half
    x0 = float(P.x_min + (P.x_max - P.x_min) * rng.beta(1.2, 3.0))
    return dict(x0=x0, delta_F_prev=int(rng.uniform() < 0.7), w_PV_low=w_PV_low,
                w_PV_high=w_PV_high, w_L_low=w_L_low, w_L_high=w_L_high)
