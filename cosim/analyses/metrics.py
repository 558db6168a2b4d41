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

from microgrid import KINDS

from ..config import ExperimentConfig
from ..engine.folders import RunFolder
from ..engine.schema import RunSchema, decided
from .box import box_statistics, durations

TOL = 1e-6  # pu: what counts as a limit violation in the plant
REF_TOL = 1e-12  # pu: a reference this close to a threshold has reached it
TRANSIENT_S = 60.0  # s after an MPC update: its transient (frequency band split)


def fc_startup(plant: pd.DataFrame, cfg: ExperimentConfig, fc=None) -> np.ndarray:
    """The samples of FC start-ups (of every FC, or of ``fc``, a FuelCell of the
    run's topology). In an interval where the FC is switched on (off in the
    interval before), the start-up lasts from the switch-on until its power first
    reaches p_F_min once its own reference has (``u_ref_<fc>``, as the FMU
    recorded it): connected at zero power, the FC must pass below its minimum,
    and with ramped references (``[plant] T_ramp``) its setpoint rises from 0 and
    passes p_F_min only after T_ramp * p_F_min / u_F. A start-up is not a
    violation (``limit_violations``). With T_ramp = 0 the start-up ends when the
    power first reaches p_F_min."""
    if fc is None:
        mask = np.zeros(len(plant), dtype=bool)
        for f in cfg.topology.switched:
            mask |= fc_startup(plant, cfg, f)
        return mask
    k = plant["k"].to_numpy()
    on = plant[f"delta_{fc.name}"].to_numpy() > 0.5
    p_F, u_F = plant[f"p_{fc.name}"].to_numpy(), plant[f"u_{fc.name}"].to_numpy()
    u_ref = plant[f"u_ref_{fc.name}"].to_numpy()
    mask = np.zeros(len(plant), dtype=bool)
    starts = np.flatnonzero(np.diff(k) != 0) + 1  # first row of every interval but k0
    for i in starts:
        if on[i] and not on[i - 1]:
            rows = np.arange(i, len(k))[k[i:] == k[i]]
            # the reference is up at p_F_min, or at a setpoint below it (its ramp's
            # end); REF_TOL absorbs the rounding of a sample on the crossing itself
            up = (u_ref[rows] >= min(fc.p_min, u_F[i]) - REF_TOL if u_F[i] > 0
                  else np.zeros(len(rows), dtype=bool))
            reached = np.flatnonzero((p_F[rows] >= fc.p_min - TOL) & up)
            mask[rows[:reached[0]] if len(reached) else rows] = True
    return mask


def limit_excess(plant: pd.DataFrame, cfg: ExperimentConfig,
                 startup: dict | np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Per unit power (``p_<unit>``) and state of charge, how far each sample is
    beyond its limit (<= 0 within it); :func:`limit_violations` counts them."""
    T = cfg.topology
    schema = RunSchema.of(T)
    if startup is not None and not isinstance(startup, dict):  # one mask for every FC
        startup = {f.name: startup for f in T.switched}
    excess = {}
    for f in T.switched:
        p = plant[f"p_{f.name}"]
        on = plant[f"delta_{f.name}"].to_numpy() > 0.5
        below = f.p_min - p.to_numpy()
        if startup is not None:
            below = np.where(startup[f.name], -np.inf, below)
        excess[f"p_{f.name}"] = np.where(on, np.maximum(p - f.p_max, below), np.abs(p))
    for b in T.storage:
        p = plant[f"p_{b.name}"]
        excess[f"p_{b.name}"] = np.maximum(p - b.p_max, b.p_min - p)
    for b, col in zip(T.storage, schema.soc, strict=True):
        excess[col] = np.maximum(plant[col] - b.x_max, b.x_min - plant[col])
    return {name: np.asarray(e, dtype=float) for name, e in excess.items()}


def limit_violations(plant: pd.DataFrame, cfg: ExperimentConfig,
                     startup: dict | np.ndarray | None = None) -> dict:
    """Samples where the plant left a limit by more than TOL, and the largest excess,
    per unit power (``p_<unit>``) and state of charge (``x``, or ``x_<battery>``).
    FC start-up samples (``startup``: a mask per FC name, see :func:`fc_startup`)
    are not counted below the FC's p_min."""
    excess = limit_excess(plant, cfg, startup)
    out = {}
    t = plant["t"].to_numpy()
    for name, e in excess.items():
        e = np.asarray(e, dtype=float)
        i = int(np.argmax(e))
        # where the largest excess happened (seconds from the run's start), if any
        out[name] = {"count": int(np.sum(e > TOL)), "max_excess": float(max(e[i], 0.0)),
                     "max_excess_t_s": float(t[i]) if e[i] > 0 else None}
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


def ordered_sum(values):
    """A sum from its first term (for one unit: that unit's value, bit for bit)."""
    values = list(values)
    total = values[0]
    for v in values[1:]:
        total = total + v
    return total


def switched_metrics(u, steps: pd.DataFrame, plant: pd.DataFrame, dT: float) -> dict:
    """A switched unit's starts and hours on, from the decisions."""
    delta = steps[f"delta_{u.name}"].to_numpy()
    prev = np.concatenate([[steps[f"delta_prev_{u.name}"].iloc[0]], delta[:-1]])
    return {"starts": int(np.sum((delta == 1) & (prev == 0))),
            "on_hours": float(np.sum(delta) * dT)}


def storage_metrics(u, steps: pd.DataFrame, plant: pd.DataFrame, dT: float) -> dict:
    """A storage unit's lowest, highest and final state of charge."""
    x = plant[f"x_{u.name}"]
    return {"soc_min": float(x.min()), "soc_max": float(x.max()),
            "soc_final": float(x.iloc[-1])}


def up_time_metrics(u, steps: pd.DataFrame, plant: pd.DataFrame, dT: float) -> dict:
    """A unit with a minimum up time: its stops before the up time as the plant
    flagged them (rising edges of ``early_<unit>``) and its shortest run that
    ended in the run (hours on from a start, or from the run's start, to a stop;
    None if no run ended)."""
    early = plant[f"early_{u.name}"].to_numpy() > 0.5
    rises = int(np.sum(early[1:] & ~early[:-1]) + early[0])
    delta = steps[f"delta_{u.name}"].to_numpy()
    on0 = int(steps[f"delta_prev_{u.name}"].iloc[0])
    lengths, run = [], (u.on_time_0 / dT if on0 else 0.0)
    for b in delta:
        if b:
            run += 1
        elif run:
            lengths.append(run * dT)
            run = 0.0
    return {"short_runs": rises, "shortest_run_h": float(min(lengths)) if lengths else None}


# what the metrics count of each unit role (microgrid.roles), by role name
ROLE_METRICS = {"switched": switched_metrics, "storage": storage_metrics,
                "up_time": up_time_metrics}


def compute_metrics(folder: RunFolder, cfg: ExperimentConfig) -> dict:
    """The run's metrics: totals over the units (FC energy of every FC, SoC of the
    stored energy of every battery, ...) and, under ``units``, each unit's own."""
    steps = folder.read_steps()
    plant = folder.read_plant(len(steps))
    mg = cfg.microgrid
    T = cfg.topology
    schema = RunSchema.of(T)
    last = plant.iloc[-1]
    dt = durations(plant)
    # available PV over the run: integral of the held w_PV, limited by the rating
    pv_avail = float(np.sum(np.minimum(plant["w_PV"], mg.p_PV_max) * dt) / 3600)
    units: dict[str, dict] = {}
    for u in T.units:   # each unit's energy, then what each of its roles counts
        units[u.name] = {"kind": u.kind, "energy_puh": float(last[f"E_{u.name}"])}
        for r in u.roles:
            units[u.name].update(ROLE_METRICS[r.name](u, steps, plant, mg.dT))
    stored = ordered_sum(plant[col] for col in schema.soc)
    mu = plant["mu"].to_numpy()
    band = (mu < mg.mu_min - 1e-9) | (mu > mg.mu_max + 1e-9)
    cov = {}
    for s in ("PV", "L"):
        lo, hi = steps[f"w_{s}_low_0"], steps[f"w_{s}_high_0"]
        real = steps[f"w_{s}_real"]
        cov[s] = float(np.mean((real >= lo - 1e-9) & (real <= hi + 1e-9)))
    startups = {f.name: fc_startup(plant, cfg, f) for f in T.switched}
    startup = np.logical_or.reduce(list(startups.values()))
    viol = limit_violations(plant, cfg, startups)
    over = {n: e > TOL for n, e in limit_excess(plant, cfg, startups).items()}
    for name, u in units.items():
        u["limit_violations"] = viol[f"p_{name}"]["count"]
        if name in startups:
            u["startup_s"] = float(np.sum(dt[startups[name]]))
    transient = update_transient(plant, band, mg.interval_s)
    worst = int(np.argmax(np.abs(mu)))  # the sample of the largest |mu|
    worst_k = int(plant["k"].iloc[worst])
    solve = steps["solve_time"].to_numpy()
    e_units = ordered_sum(last[f"E_{n}"] for n in schema.units)
    return {
        "hours": float(len(steps) * mg.dT),
        "pv_energy_puh": float(last["E_PV"]),
        "fc_energy_puh": float(ordered_sum(last[f"E_{n}"] for n in schema.switched)),
        "battery_energy_puh": float(ordered_sum(last[f"E_{n}"] for n in schema.storage)),
        "load_energy_puh": float(last["E_L"]),
        "pv_available_puh": pv_avail,
        "curtailment_share": float(1 - last["E_PV"] / pv_avail) if pv_avail > 0 else 0.0,
        "extra_curtailment_puh": float(last["E_curt"]),
        "shed_energy_puh": float(last["E_shed"]),
        "fc_starts": sum(units[n]["starts"] for n in schema.switched),
        "fc_on_hours": float(ordered_sum(units[n]["on_hours"] for n in schema.switched)),
        "soc_min": float(stored.min()),
        "soc_max": float(stored.max()),
        "soc_final": float(stored.iloc[-1]),
        "solve_time_mean_s": float(solve.mean()),
        "solve_time_median_s": float(np.median(solve)),
        "solve_time_max_s": float(solve.max()),
        "gap_max": float(np.nanmax(steps["gap"])) if steps["gap"].notna().any() else None,
        "paths": {str(k): int(v) for k, v in steps["path"].value_counts().items()},
        "fallback_steps": int(np.sum(~steps["path"].isin(decided()))),
        # optimal steps whose tie-break stage failed: the optimum's own plan applied
        "tie_break_failed_steps": int(np.sum(steps["tie_break"] == "failed")),
        "infeasible_steps": int(np.sum(steps["path"].isin(["soft", "shifted", "heuristic"]))),
        "limit_violations": sum(v["count"] for v in viol.values()),
        "limit_violation_detail": viol,
        "frequency_band_violation_s": float(np.sum(dt[band & transient])
                                            + np.sum(dt[band & ~transient])),
        "frequency_band_violation_transient_s": float(np.sum(dt[band & transient])),
        "frequency_band_violation_steady_s": float(np.sum(dt[band & ~transient])),
        "fc_startup_s": float(np.sum(dt[startup])),
        "frequency_extreme_rad_s": float(np.abs(mu)[worst]),
        # where it happened: seconds from the start, the MPC step and how it was solved
        "frequency_extreme_t_s": float(plant["t"].iloc[worst]),
        "frequency_extreme_k": worst_k,
        "frequency_extreme_path": str(steps["path"].iloc[min(worst_k, len(steps) - 1)]),
        "forecast_coverage": {"pv": cov["PV"], "load": cov["L"]},
        "energy_balance_error_puh": float(e_units + last["E_PV"]
                                          - (last["E_L"] - last["E_shed"])),
        # where the realised PV and load left the planned box (cosim.analyses.box)
        "box": box_statistics(steps, plant, mg.p_PV_max, mg.J, over, band),
        "units": units,
    }


PAPER_TABLE_III = {"adaptive": {"pv_energy_puh": 24.18, "fc_energy_puh": 26.734,
                                "solve_time_mean_s": 0.058, "solve_time_max_s": 0.584},
                   "fixed": {"pv_energy_puh": 22.489, "fc_energy_puh": 28.416,
                             "solve_time_mean_s": 0.013, "solve_time_max_s": 0.1079}}


def comparison_table(metrics: dict[str, dict], paper: bool = True) -> str:
    """Markdown: the paper's Table III next to ours, plus what the paper did not report.
    ``paper = False`` (another microgrid or other data than the paper's): ours only,
    with a row per unit."""
    a, f = metrics["adaptive"], metrics["fixed"]
    if not paper:
        return _units_table(a, f)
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
             ("Steps whose tie-break stage failed", "tie_break_failed_steps", "{}"),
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


def _units_table(a: dict, f: dict) -> str:
    """Adaptive vs fixed for a microgrid other than the paper's: totals, then each
    unit (FC: energy, starts / on-hours; battery: energy delivered, SoC range)."""
    def rel(x: float, y: float) -> str:
        return f"{x / y - 1:+.1%}" if abs(y) > 1e-9 else "n/a"

    lines = ["| | Adaptive | Fixed | adaptive vs fixed |", "|---|---|---|---|"]
    # fc_energy_puh is every switched unit's: named by their kinds where not all FCs
    kinds = list(dict.fromkeys(u["kind"] for u in a["units"].values() if "starts" in u))
    switched = ("FC energy, all FCs (pu h)" if kinds == ["fc"] else
                f"{', '.join(KINDS[k].label for k in kinds)} energy, all switched units (pu h)")
    for label, key in (("PV energy (pu h)", "pv_energy_puh"),
                       (switched, "fc_energy_puh"),
                       ("Battery energy delivered, all (pu h)", "battery_energy_puh")):
        # what the batteries deliver is a net of charge and discharge, near zero over
        # a run: its difference in pu h, where a ratio would only magnify the noise
        diff = (f"{a[key] - f[key]:+.3f} pu h" if key == "battery_energy_puh"
                else rel(a[key], f[key]))
        lines.append(f"| {label} | {a[key]:.3f} | {f[key]:.3f} | {diff} |")
    lines.append(f"| Curtailment share | {a['curtailment_share']:.1%} | "
                 f"{f['curtailment_share']:.1%} | |")
    for name, ua in a["units"].items():
        uf = f["units"][name]
        label = KINDS[ua["kind"]].label
        unit = f"{label if label.isupper() else label.lower()} {name}"
        # each role's rows, by the metrics its ROLE_METRICS entry gave the unit
        if "soc_min" in ua:
            lines.append(f"| {unit}: energy delivered (pu h) | {ua['energy_puh']:.3f} | "
                         f"{uf['energy_puh']:.3f} | |")
            lines.append(f"| {unit}: SoC range (pu h) | {ua['soc_min']:.3f} – "
                         f"{ua['soc_max']:.3f} | {uf['soc_min']:.3f} – {uf['soc_max']:.3f} | |")
        else:
            lines.append(f"| {unit}: energy (pu h) | {ua['energy_puh']:.3f} | "
                         f"{uf['energy_puh']:.3f} | {rel(ua['energy_puh'], uf['energy_puh'])} |")
        if "starts" in ua:
            lines.append(f"| {unit}: starts / on-hours | {ua['starts']} / "
                         f"{ua['on_hours']:.1f} | {uf['starts']} / {uf['on_hours']:.1f} | |")
        if "short_runs" in ua:
            def runs(m: dict) -> str:
                shortest = "–" if m["shortest_run_h"] is None else f"{m['shortest_run_h']:g}"
                return f"{shortest} / {m['short_runs']}"
            lines.append(f"| {unit}: shortest run (h) / early stops | {runs(ua)} | "
                         f"{runs(uf)} | |")
    for label, key, fmt in (("Mean / max solve time (s)", None, None),
                            ("Steps not solved to optimality", "fallback_steps", "{}"),
                            ("Steps whose tie-break stage failed", "tie_break_failed_steps",
                             "{}"),
                            ("Shed load (pu h)", "shed_energy_puh", "{:.4f}"),
                            ("Plant limit violations (samples)", "limit_violations", "{}"),
                            ("FC start-ups below p_min (s)", "fc_startup_s", "{:.1f}"),
                            ("Time outside the frequency band (s)",
                             "frequency_band_violation_s", "{:.1f}")):
        if key is None:
            va = f"{a['solve_time_mean_s']:.3f} / {a['solve_time_max_s']:.3f}"
            vf = f"{f['solve_time_mean_s']:.3f} / {f['solve_time_max_s']:.3f}"
        else:
            va, vf = fmt.format(a[key]), fmt.format(f[key])
        lines.append(f"| {label} | {va} | {vf} | |")
    return "\n".join(lines) + "\n"
