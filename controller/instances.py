"""Seeded random instances of Problem 1 with realistic forecast intervals.

Used by the tests and by ``benchmarks/mpc_speed.py``. An instance is a time of
day, a clear-sky PV bell scaled by cloudiness, a household-like load, intervals
that widen with the horizon step (as ARIMA scenario bands do), a state of
charge and the previous FC state.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from microgrid import Battery, FuelCell, Topology, paper

from .parameters import MicrogridParameters

# the paper's FC and battery (Table II): the instances of the paper's microgrid
# are drawn against their limits
F, B = paper().units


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
    x0 = float(B.x_min + (B.x_max - B.x_min) * rng.beta(1.2, 3.0))
    return dict(x0=x0, delta_prev=int(rng.uniform() < 0.7), w_PV_low=w_PV_low,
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
    load = np.maximum(pv + F.p_min + rng.normal(0, 0.15, J), 0.3)
    load_half = rng.uniform(0.05, 0.12) * widen
    w_L_high = np.minimum(load + load_half, w_PV_low + F.p_max - 0.2)
    w_L_low = np.clip(np.minimum(load - load_half, w_L_high), 0.05, None)
    near_max = rng.uniform() < 0.5
    x0 = B.x_max - rng.uniform(0, 0.15) if near_max else B.x_min + rng.uniform(0, 0.15)
    if night:
        x0 = rng.uniform(B.x_min + 0.3, B.x_max - 0.3)
    return dict(x0=float(x0), delta_prev=int(night or rng.uniform() < 0.5),
                w_PV_low=w_PV_low, w_PV_high=w_PV_high, w_L_low=w_L_low, w_L_high=w_L_high)


def scaled_topology(n_fc: int, n_bat: int) -> Topology:
    """``n_fc`` fuel cells and ``n_bat`` batteries of different sizes and costs, each
    of the paper's size class (Table II): FC i has p_max = 2 (1 + 0.25 i') pu for
    i' = 0, -1, +1, -2, ... (alternating around the paper's 2 pu), p_min = 10 % of
    it and a per-pu cost 1.56 (1 + 0.08 i); battery k has the paper's +-1 pu and
    0.2-3 pu h scaled alike and c_B = 0.1 (1 + 0.1 k). Different sizes avoid the
    symmetric twins a branch and bound would explore twice. Used by the scaling
    benchmark and the tests of larger microgrids."""
    def size(i: int) -> float:
        step = (i + 1) // 2 * (1 if i % 2 else -1)       # 0, +1, -1, +2, -2, ...
        return max(0.25, 1.0 + 0.25 * step)

    fcs = tuple(FuelCell(f"F{i + 1}", p_min=0.2 * size(i), p_max=2.0 * size(i),
                         c_Fru=0.13 * size(i), c_Fru_lin=1.56 * (1 + 0.08 * i), c_Fsw=0.9)
                for i in range(n_fc))
    bats = tuple(Battery(f"B{k + 1}", p_min=-1.0 * size(k), p_max=1.0 * size(k),
                         x_min=0.2 * size(k), x_max=3.0 * size(k), x_0=0.3 * size(k),
                         c_B=0.1 * (1 + 0.1 * k))
                 for k in range(n_bat))
    return Topology(fcs + bats)


def scaled_parameters(topology: Topology, params: MicrogridParameters | None = None
                      ) -> MicrogridParameters:
    """Table II with the PV rating scaled to the topology's FC capacity (the paper's
    4 pu PV beside a 2 pu FC)."""
    P = params or MicrogridParameters()
    scale = sum(u.p_max for u in topology.switched) / F.p_max
    return replace(P, p_PV_max=P.p_PV_max * scale)


def topology_instance(rng: np.random.Generator, topology: Topology,
                      hard: bool = False) -> dict:
    """An instance of :func:`random_instance` (or :func:`hard_instance`) for a larger
    microgrid: PV and load scaled by the FC capacity against the paper's 2 pu, each
    battery's state of charge drawn within its range, each FC's previous state
    drawn (on with probability 0.7); ``x0`` and ``delta_prev`` by unit name."""
    scale = sum(u.p_max for u in topology.switched) / F.p_max
    base = (hard_instance if hard else random_instance)(rng, MicrogridParameters())
    inst = {k: np.asarray(base[k]) * scale
            for k in ("w_PV_low", "w_PV_high", "w_L_low", "w_L_high")}
    inst["x0"] = {b.name: float(b.x_min + (b.x_max - b.x_min) * rng.beta(1.2, 3.0))
                  for b in topology.storage}
    inst["delta_prev"] = {f.name: int(rng.uniform() < 0.7) for f in topology.switched}
    return inst
