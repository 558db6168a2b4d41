"""What a run reports, computed from its saved files only (checked against the
run-table schema, so a damaged table is refused, never summarised).

Two rules: time outside the frequency band is split into the transient of an
MPC update (the first ``TRANSIENT_S`` = 60 s of an interval, less the rest of an
excursion already under way at the update, :func:`update_transient`) and the
rest (steady: realised inputs outside the forecast bands, limits), with
``frequency_band_violation_s`` their sum; and an FC start-up (from switch-on until
its power first reaches p_F_min once its own, possibly ramped, reference has) is
counted as ``fc_startup_s``, not as a limit violation. Every other sample beyond
a limit by more than ``TOL`` counts."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .config import ExperimentConfig
from .results import RunFolder

TOL = 1e-6  # pu: what counts as a limit violation in the plant
TRANSIENT_S = 60.0  # s after an MPC update: its transient (frequency band split)


def _durations(plant: pd.DataFrame) -> np.ndarray:
    t = plant["t"].to_numpy()
    return np.diff(np.concatenate([[t[0] - (t[1] - t[0]) if len(t) > 1 else 0.0], t]))


def fc_startup(plant: pd.DataFrame, cfg: ExperimentConfig) -> np.ndarray:
    """The samples of FC start-ups. In an interval where the FC is switched on
    (off in the interval before), the start-up lasts from the switch-on until its
    power first reaches p_F_min once its own reference has: connected at zero
    power, the FC must pass below its minimum, and with ramped references
    (``[plant] T_ramp``) its setpoint rises from 0 and passes p_F_min only after
    T_ramp * p_F_min / u_F. A start-up is not a violation (``limit_violations``).
    With T_ramp = 0 the start-up ends when the power first reaches p_F_min."""
    mg = cfg.microgrid
    k = plant["k"].to_numpy()
    t = plant["t"].to_numpy()
    on = plant["delta_F"].to_numpy() > 0.5
    p_F, u_F = plant["p_F"].to_numpy(), plant["u_F"].to_numpy()
    T = cfg.plant.T_ramp
    mask = np.zeros(len(plant), dtype=bool)
    starts = np.flatnonzero(np.diff(k) != 0) + 1  # first row of every interval but k0
    for i in starts:
        if on[i] and not on[i - 1]:
            rows = np.arange(i, len(k))[k[i:] == k[i]]
            t_ref = k[i] * mg.interval_s + T * min(mg.p_F_min / u_F[i], 1.0) if (
                u_F[i] > 0) else np.inf
            reached = np.flatnonzero((p_F[rows] >= mg.p_F_min - TOL)
                                     & (t[rows] >= t_ref - 1e-9))
            mask[rows[:reached[0]] if len(reached) else rows] = True
    return mask


def limit_violations(plant: pd.DataFrame, cfg: ExperimentConfig,
                     startup: np.ndarray | None = None) -> dict:
    """Samples where the plant left a limit by more than TOL, and the largest excess.
    FC start-up samples (``startup``, see :func:`fc_startup`) are not counted
    below p_F_min."""
    mg = cfg.microgrid
    on = plant["delta_F"].to_numpy() > 0.5
    below = mg.p_F_min - plant["p_F"].to_numpy()
    if startup is not None:
        below = np.where(startup, -np.inf, below)
    excess = {
        "p_F": np.where(on, np.maximum(plant["p_F"] - mg.p_F_max, below),
                        np.abs(plant["p_F"])),
        "p_B": np.maximum(plant["p_B"] - mg.p_B_max, mg.p_B_min - plant["p_B"]),
        "x": np.maximum(plant["x"] - mg.x_max, mg.x_min - plant["x"]),
    }
    out = {}
    for name, e in excess.items():
        e = np.asarray(e, dtype=float)
        out[name] = {"count": int(np.sum(e > TOL)), "max_excess": float(max(e.max(), 0.0))}
    return out


def update_transient(plant: pd.DataFrame, band: np.ndarray, interval_s: float) -> np.ndarray:
    """The samples whose time outside the band an MPC update may have caused: the
    first ``TRANSIENT_S`` after an update, except the continuation of an excursion
    that was under way at the update (outside the band on the same side since the
    last sample before it, which the update did not start and has not yet ended;
    with ramped references it ends only as the ramp goes on)."""
    t, k = plant["t"].to_numpy(), plant["k"].to_numpy()
    mu = plant["mu"].to_numpy()
    window = t - k * interval_s <= TRANSIENT_S + 1e-9
    side = np.sign(mu) * band  # +1 above, -1 below the band, 0 inside
    carried = np.zeros(len(t), dtype=bool)
    for i in np.flatnonzero(np.diff(k) != 0) + 1:  # first sample after each update
        j = i
        while j < len(t) and window[j] and k[j] == k[i] and side[j] != 0 and side[j] == side[i - 1]:
            carried[j] = True
            j += 1
    return window & ~carried


def compute_metrics(folder: RunFolder, cfg: ExperimentConfig) -> dict:
    steps = folder.read_steps()
    plant = folder.read_plant(len(steps))
    mg = cfg.microgrid
    last = plant.iloc[-1]
    dt = _durations(plant)
    # available PV over the run: integral of the held w_PV, limited by the rating
    pv_avail = float(np.sum(np.minimum(plant["w_PV"], mg.p_PV_max) * dt) / 3600)
    delta = steps["delta_F"].to_numpy()
    prev = np.concatenate([[steps["delta_F_prev"].iloc[0]], delta[:-1]])
    mu = plant["mu"].to_numpy()
    band = (mu < mg.mu_min - 1e-9) | (mu > mg.mu_max + 1e-9)
    cov = {}
    for s in ("PV", "L"):
        lo, hi = steps[f"w_{s}_low_0"], steps[f"w_{s}_high_0"]
        real = steps[f"w_{s}_real"]
        cov[s] = float(np.mean((real >= lo - 1e-9) & (real <= hi + 1e-9)))
    startup = fc_startup(plant, cfg)
    viol = limit_violations(plant, cfg, startup)
    transient = update_transient(plant, band, mg.interval_s)
    solve = steps["solve_time"].to_numpy()
    return {
        "hours": float(len(steps) * mg.dT),
        "pv_energy_puh": float(last["E_PV"]),
        "fc_energy_puh": float(last["E_F"]),
        "battery_energy_puh": float(last["E_B"]),
        "load_energy_puh": float(last["E_L"]),
        "pv_available_puh": pv_avail,
        "curtailment_share": float(1 - last["E_PV"] / pv_avail) if pv_avail > 0 else 0.0,
        "extra_curtailment_puh": float(last["E_curt"]),
        "shed_energy_puh": float(last["E_shed"]),
        "fc_starts": int(np.sum((delta == 1) & (prev == 0))),
        "fc_on_hours": float(np.sum(delta) * mg.dT),
        "soc_min": float(plant["x"].min()),
        "soc_max": float(plant["x"].max()),
        "soc_final": float(last["x"]),
        "solve_time_mean_s": float(solve.mean()),
        "solve_time_median_s": float(np.median(solve)),
        "solve_time_max_s": float(solve.max()),
        "gap_max": float(np.nanmax(steps["gap"])) if steps["gap"].notna().any() else None,
        "paths": {str(k): int(v) for k, v in steps["path"].value_counts().items()},
        "fallback_steps": int(np.sum(steps["path"] != "optimal")),
        "infeasible_steps": int(np.sum(steps["path"].isin(["soft", "shifted", "heuristic"]))),
        "limit_violations": sum(v["count"] for v in viol.values()),
        "limit_violation_detail": viol,
        "frequency_band_violation_s": float(np.sum(dt[band & transient])
                                            + np.sum(dt[band & ~transient])),
        "frequency_band_violation_transient_s": float(np.sum(dt[band & transient])),
        "frequency_band_violation_steady_s": float(np.sum(dt[band & ~transient])),
        "fc_startup_s": float(np.sum(dt[startup])),
        "frequency_extreme_rad_s": float(np.max(np.abs(mu))),
        "forecast_coverage": {"pv": cov["PV"], "load": cov["L"]},
        "energy_balance_error_puh": float(last["E_F"] + last["E_B"] + last["E_PV"]
                                          - (last["E_L"] - last["E_shed"])),
    }


PAPER_TABLE_III = {"adaptive": {"pv_energy_puh": 24.18, "fc_energy_puh": 26.734,
                                "solve_time_mean_s": 0.058, "solve_time_max_s": 0.584},
                   "fixed": {"pv_energy_puh": 22.489, "fc_energy_puh": 28.416,
                             "solve_time_mean_s": 0.013, "solve_time_max_s": 0.1079}}


def comparison_table(metrics: dict[str, dict]) -> str:
    """Markdown: the paper's Table III next to ours, plus what the paper did not report."""
    a, f = metrics["adaptive"], metrics["fixed"]
    pa, pf = PAPER_TABLE_III["adaptive"], PAPER_TABLE_III["fixed"]
    rows = [
        ("Cumulative PV energy (pu h)", "pv_energy_puh", "{:.3f}"),
        ("Cumulative FC energy (pu h)", "fc_energy_puh", "{:.3f}"),
    ]
    lines = ["| | Adaptive (ours) | Fixed (ours) | Adaptive (paper) | Fixed (paper) |",
             "|---|---|---|---|---|"]
    for label, key, fmt in rows:
        lines.append(f"| {label} | {fmt.format(a[key])} | {fmt.format(f[key])} | "
                     f"{pa[key]} | {pf[key]} |")
    lines.append(f"| Mean / max solve time (s) | {a['solve_time_mean_s']:.3f} / "
                 f"{a['solve_time_max_s']:.3f} | {f['solve_time_mean_s']:.3f} / "
                 f"{f['solve_time_max_s']:.3f} | {pa['solve_time_mean_s']} / "
                 f"{pa['solve_time_max_s']} | {pf['solve_time_mean_s']} / "
                 f"{pf['solve_time_max_s']} |")
    extra = [("PV available (pu h)", "pv_available_puh", "{:.3f}"),
             ("Curtailment share", "curtailment_share", "{:.1%}"),
             ("FC starts / on-hours", None, None),
             ("SoC range (pu h)", None, None),
             ("Steps not solved to optimality", "fallback_steps", "{}"),
             ("Shed load (pu h)", "shed_energy_puh", "{:.4f}"),
             ("Plant limit violations (samples)", "limit_violations", "{}"),
             ("FC start-up below p_F_min (s)", "fc_startup_s", "{:.1f}"),
             ("Time outside the frequency band (s)", "frequency_band_violation_s", "{:.1f}"),
             ("… an update's transient (first 60 s) / the rest (s)", None, None)]
    for label, key, fmt in extra:
        if key is None and label.startswith("FC"):
            va = f"{a['fc_starts']} / {a['fc_on_hours']:.1f}"
            vf = f"{f['fc_starts']} / {f['fc_on_hours']:.1f}"
        elif key is None and label.startswith("…"):
            va, vf = (f"{m['frequency_band_violation_transient_s']:.1f} / "
                      f"{m['frequency_band_violation_steady_s']:.1f}" for m in (a, f))
        elif key is None:
            va = f"{a['soc_min']:.3f} – {a['soc_max']:.3f}"
            vf = f"{f['soc_min']:.3f} – {f['soc_max']:.3f}"
        else:
            va, vf = fmt.format(a[key]), fmt.format(f[key])
        lines.append(f"| {label} | {va} | {vf} | – | – |")
    ca, cf = a["forecast_coverage"], f["forecast_coverage"]
    lines.append(f"| Forecast coverage PV / load (1st step) | {ca['pv']:.0%} / {ca['load']:.0%}"
                 f" | {cf['pv']:.0%} / {cf['load']:.0%} | – | – |")
    def rel(key: str) -> str:
        return f"{a[key] / f[key] - 1:+.1%}" if f[key] > 1e-9 else "n/a (zero in fixed)"

    lines.append("")
    lines.append(f"Adaptive vs fixed: PV energy {rel('pv_energy_puh')}, FC energy "
                 f"{rel('fc_energy_puh')} (paper: +7.5 %, −6 %).")
    return "\n".join(lines) + "\n"
