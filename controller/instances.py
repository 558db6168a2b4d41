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


def hard_instance(rng: np.random.Generator, params: MicrogridParameters | None = None
                  ) -> dict:
    """An instance of a family built to be hard for the adaptive MPC: a wide PV
    spread under broken clouds, net load near the FC's on/off boundary (p_F_min),
    and the SoC near one of its limits; half are night-time (PV zero, FC on, SoC
    inside its range), where the gains sit at a degenerate interior scale: the
    slowest instances of the random family are of that kind."""
    P = params or MicrogridParameters()
    J, dT = P.J, P.dT
    night = rng.uniform() < 0.5
    hour = rng.uniform(20, 28) % 24 if night else rng.uniform(8, 16)
    hours = hour + dT * np.arange(1, J + 1)
    day = np.clip(np.sin(np.pi * ((hours % 24) - 6) / 12), 0, None)
    pv = 0.0 if night else 3.2 * rng.uniform(0.4, 1.0) * day
    widen = np.sqrt(np.arange(1, J + 1))
    pv_half = rng.uniform(0.3, 0.6) * pv * widen
    w_PV_low = np.clip(pv - pv_half, 0, P.p_PV_max) * np.ones(J)
    w_PV_high = np.clip(pv + pv_half, 0, P.p_PV_max) * np.ones(J)
    # load a little above what PV leaves for the FC at its minimum: on/off is close;
    # capped so that the FC alone carries the worst case (feasible whatever the SoC)
    load = np.maximum(pv + P.p_F_min + rng.normal(0, 0.15, J), 0.3)
    load_half = rng.uniform(0.05, 0.12) * widen
    w_L_high = np.minimum(load + load_half, w_PV_low + P.p_F_max - 0.2)
    w_L_low = np.clip(np.minimum(load - load_half, w_L_high), 0.05, None)
    near_max = rng.uniform() < 0.5
    x0 = P.x_max - rng.uniform(0, 0.15) if near_max else P.x_min + rng.uniform(0, 0.15)
    if night:
        x0 = rng.uniform(P.x_min + 0.3, P.x_max - 0.3)
    return dict(x0=float(x0), delta_F_prev=int(night or rng.uniform() < 0.5),
                w_PV_low=w_PV_low, w_PV_high=w_PV_high, w_L_low=w_L_low, w_L_high=w_L_high)
