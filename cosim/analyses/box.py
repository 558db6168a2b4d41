"""Where the realised PV and load leave the box the MPC planned for.

Each step k plans its first interval for the forecast box ``[w_low_0, w_high_0]``
of the PV availability and of the load (``steps.csv``; eq. (21)'s min and max of
the scenarios, or a controller's own bounds). The plant is fed the realised
values, sample by sample (``plant.csv.gz``: each row holds its ``w_PV`` and
``w_L`` over its duration). A sample is *outside* the box when either value is
above its upper bound or below its lower one; the PV availability is compared
as the MPC sees it, limited to the PV unit's rating p_PV_max.

:func:`box_statistics` gives, per run: the share of time outside (either signal),
per signal the shares above and below and their sample counts, the limit
violations and the time outside the frequency band inside and outside the box,
and the coverage of every horizon step's box, measured on the samples of the
interval it was planned for (the forecaster's own coverage of the realised
samples, where ``forecast_coverage`` counts interval means).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

TOL = 1e-9   # pu: a value this close to a bound is on it (inside)
SIGNALS = {"pv": "PV", "load": "L"}


def _bounds(steps: pd.DataFrame, plant: pd.DataFrame, s: str, j: int = 0
            ) -> tuple[np.ndarray, np.ndarray]:
    """Per plant row, the bounds of signal ``s`` its interval's step planned for its
    j-th horizon step (rows of intervals without such a step: NaN)."""
    by_k = steps.set_index("k")
    lo = plant["k"].map(by_k[f"w_{s}_low_{j}"]).to_numpy(dtype=float)
    hi = plant["k"].map(by_k[f"w_{s}_high_{j}"]).to_numpy(dtype=float)
    return lo, hi


def _values(plant: pd.DataFrame, s: str, p_PV_max: float) -> np.ndarray:
    v = plant[f"w_{s}"].to_numpy(dtype=float)
    return np.minimum(v, p_PV_max) if s == "PV" else v


def outside(steps: pd.DataFrame, plant: pd.DataFrame, p_PV_max: float
            ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per signal (``pv``, ``load``), the (above, below) masks of the plant rows
    against their interval's first-step box."""
    out = {}
    for key, s in SIGNALS.items():
        lo, hi = _bounds(steps, plant, s)
        v = _values(plant, s, p_PV_max)
        out[key] = (v > hi + TOL, v < lo - TOL)
    return out


def sample_coverage(steps: pd.DataFrame, plant: pd.DataFrame, p_PV_max: float, J: int
                    ) -> dict[str, list[float | None]]:
    """Per signal, per horizon step j: the share of time inside the box step k
    planned for interval k + j, over the samples of interval k + j (every k whose
    interval k + j the run holds; None for a j no such interval is left for)."""
    dt = durations(plant)
    by_k = {k: g.index.to_numpy() for k, g in plant.groupby("k")}
    out: dict[str, list[float]] = {}
    for key, s in SIGNALS.items():
        v = _values(plant, s, p_PV_max)
        shares = []
        for j in range(J):
            inside = total = 0.0
            for k, lo, hi in zip(steps["k"], steps[f"w_{s}_low_{j}"],
                                 steps[f"w_{s}_high_{j}"], strict=True):
                rows = by_k.get(int(k) + j)
                if rows is None:
                    continue
                ok = (v[rows] >= lo - TOL) & (v[rows] <= hi + TOL)
                inside += float(np.sum(dt[rows][ok]))
                total += float(np.sum(dt[rows]))
            shares.append(inside / total if total > 0 else None)   # a run too short
        out[key] = shares
    return out


def durations(plant: pd.DataFrame) -> np.ndarray:
    """Each row's duration, s: the time since the row before (the first row's: the
    step after it, the grid being the same in every interval)."""
    t = plant["t"].to_numpy(dtype=float)
    return np.diff(np.concatenate([[t[0] - (t[1] - t[0]) if len(t) > 1 else 0.0], t]))


def box_statistics(steps: pd.DataFrame, plant: pd.DataFrame, p_PV_max: float, J: int,
                   violations: dict[str, np.ndarray], band: np.ndarray) -> dict:
    """The module docstring's statistics. ``violations``: per limited quantity, the
    mask of the rows that violate it; ``band``: the rows outside the frequency
    band."""
    dt = durations(plant)
    masks = outside(steps, plant, p_PV_max)
    out_any = np.zeros(len(plant), dtype=bool)
    result: dict = {}
    total = float(np.sum(dt))
    for key, (above, below) in masks.items():
        out_any |= above | below
        result[key] = {"above_share": float(np.sum(dt[above]) / total),
                       "below_share": float(np.sum(dt[below]) / total),
                       "above_samples": int(np.sum(above)),
                       "below_samples": int(np.sum(below))}
    viol = np.zeros(len(plant), dtype=bool)
    count_in = count_out = 0
    for m in violations.values():
        m = np.asarray(m, dtype=bool)
        viol |= m
        count_in += int(np.sum(m & ~out_any))
        count_out += int(np.sum(m & out_any))
    result.update({
        "outside_share": float(np.sum(dt[out_any]) / total),
        "outside_samples": int(np.sum(out_any)),
        "limit_violations_inside": count_in,
        "limit_violations_outside": count_out,
        "limit_violation_s_inside": float(np.sum(dt[viol & ~out_any])),
        "limit_violation_s_outside": float(np.sum(dt[viol & out_any])),
        "band_s_inside": float(np.sum(dt[band & ~out_any])),
        "band_s_outside": float(np.sum(dt[band & out_any])),
        "sample_coverage": sample_coverage(steps, plant, p_PV_max, J),
    })
    return result
