"""Does the synchronized-motion assumption hold? Per interval of a saved run.

For each 30 min interval the steady state the MPC plans with, eq. (8)-(9),
computed from the setpoints applied and the realised inputs of every saved
sample, is compared with the FMU trajectory saved in the run (no re-simulation,
no MPC). Per interval:

- ``settling_s``: time after the MPC update until every unit's power stays
  within 1 % of its steady-state change (band floored at 1e-3 pu);
- ``mu_extreme``: largest |mu| (rad/s) and ``mu_dev_max`` = max |mu - mu_ss|;
- ``mu_dev_transient`` / ``mu_dev_steady``: that maximum in the first minute after
  the update and later; ``mu_sync_dev_transient``: the first minute's max |mu -
  mu_sync|, mu_sync the synchronized motion along the ramped references (``[plant]
  T_ramp``; mu_sync = mu_ss with stepped updates);
- ``err_F_mean``, ``err_F_max``, ``err_B_mean``, ``err_B_max`` (``err_<unit>_...``
  for every unit of a larger microgrid): |p - p_ss| after settling (pu);
- ``energy_err_F``, ``energy_err_B`` (``energy_err_<unit>``): integral of
  p - p_ss over the interval (pu h), i.e. the energy error of the steady-state
  model;
- ``in_prediction``: share of the interval in which the battery power (every
  battery's) lay between the MPC's two predicted cases (the paper's Remark 1);
- flags where the assumption cannot hold: ``saturated`` (a limiter active),
  ``fc_switch`` (FC switched on or off), ``shed`` (load shed or extra curtailment).
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from plant import droop_sharing

from ..config import ExperimentConfig
from ..engine.folders import OwnedFolder, RunFolder, StudyFolder
from ..engine.schema import RunSchema, interval_hours, reference
from ..errors import RunFolderError
from .metrics import TRANSIENT_S, ordered_sum
from .plots import STYLE, save, subscript, unit_colours


def _columns(schema: RunSchema) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """What validate reads of steps.csv and plant.csv.gz for the run's units."""
    u = schema.units
    steps = ("k", *schema.applied, *schema.previous)
    plant = ("t", "k", "w_PV", "w_L", *(f"p_{n}" for n in u), "mu", *(f"lim_{n}" for n in u),
             *schema.soc_flags, "shedding", "p_shed", *schema.references)
    return steps, plant


def references(plant: pd.DataFrame, schema: RunSchema) -> dict[str, np.ndarray]:
    """The references the FMU's units used at every saved sample, as the FMU output
    them (``u_ref_F`` ..., :attr:`RunSchema.references`), by input name: after an
    update each ramps over ``[plant] T_ramp`` from the previous input to the new
    one (the FMU's model.c states how; tests/test_validate.py checks its
    outputs against a closed form), and is the input itself once the ramp is over."""
    return {n: plant[reference(n)].to_numpy() for n in schema.ramped}


def steady_frame(plant: pd.DataFrame, steps: pd.DataFrame, schema: RunSchema
                 ) -> pd.DataFrame:
    """Eq. (8)-(9) (:func:`plant.droop_sharing`) for every saved sample, from the
    applied setpoints and the realised inputs held over that sample's step: per
    unit ``p_<unit>`` and ``mu``, the steady state the MPC plans with; and
    ``p_<unit>_sync``, ``mu_sync``, the synchronized motion along the references
    in use (:func:`references`; equal to the plan once a ramp is over, and always
    with T_ramp = 0)."""
    s = steps.set_index("k").loc[plant["k"].to_numpy()]
    on = {f"delta_{f}": s[f"delta_{f}"].to_numpy() > 0.5 for f in schema.switched}
    w = dict(w_PV=plant["w_PV"].to_numpy(), w_L=plant["w_L"].to_numpy())
    p, _, mu = droop_sharing({**{n: s[n].to_numpy() for n in schema.ramped}, **on}, **w)
    q, _, mu_sync = droop_sharing({**references(plant, schema), **on}, **w)
    return pd.DataFrame({**{f"p_{n}": p[n] for n in schema.units}, "mu": mu,
                         **{f"p_{n}_sync": q[n] for n in schema.units}, "mu_sync": mu_sync},
                        index=plant.index)


def settling(t: np.ndarray, errors: dict[str, np.ndarray], moves: dict[str, float],
             horizon: float = 120.0) -> float:
    """The settling time after an update: the first sample from which every unit's
    power error ``errors[n]`` (p - p_ss, at the times ``t`` after the update) stays
    within 1 % of its steady-state move ``moves[n]``, the band floored at 1e-3 pu
    (1 % of 0.1 pu), so that a unit that barely moves is not held to rounding.
    Only the first ``horizon`` seconds count: settling after the update, not the
    later small input steps. The last sample's time if it never settles there."""
    outside = np.zeros(len(t), dtype=bool)
    for n, e in errors.items():
        outside |= np.abs(e) > 0.01 * max(moves[n], 0.1)
    late = np.flatnonzero(outside & (t <= horizon))
    return 0.0 if len(late) == 0 else float(t[min(late[-1] + 1, len(t) - 1)])


def _check(df: pd.DataFrame, cols, name: str) -> None:
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise RunFolderError(
            f"{name} lacks column(s) {', '.join(missing)}: not a complete droopmpc run"
        )


def validate_frames(steps: pd.DataFrame, plant: pd.DataFrame, schema: RunSchema
                    ) -> pd.DataFrame:
    """Per interval, the measures of the module docstring (per unit n: err_<n>_mean,
    err_<n>_max, energy_err_<n>), the synchronized motion along the references
    the FMU recorded."""
    step_cols, plant_cols = _columns(schema)
    _check(steps, step_cols, "steps.csv")
    _check(plant, plant_cols, "plant.csv.gz")
    if plant.empty or steps.empty:
        raise RunFolderError("the run has no completed interval")
    dT = interval_hours(plant)
    L = dT * 3600.0
    done = set(steps["k"])
    if not set(plant["k"]) <= done:
        raise RunFolderError(
            "plant.csv.gz has intervals that steps.csv lacks: the run folder is inconsistent"
        )
    units = schema.units
    ss = steady_frame(plant, steps, schema)
    rows = []
    prev_ss = None
    for k, grp in plant.groupby("k", sort=True):
        idx = grp.index
        t = grp["t"].to_numpy() - L * k
        e = {n: grp[f"p_{n}"].to_numpy() - ss.loc[idx, f"p_{n}"].to_numpy() for n in units}
        st = steps.loc[steps["k"] == k].iloc[0]
        first = ss.loc[idx[0]]
        d = {n: abs(first[f"p_{n}"] - prev_ss[f"p_{n}"]) if prev_ss is not None else 0.0
             for n in units}
        settle = settling(t, e, d)
        after = t >= settle
        dt = np.diff(np.concatenate([[0.0], t]))
        inside = np.ones(len(t), dtype=bool)
        for b in schema.storage:  # every battery between its two predicted cases
            lo = min(st.get(f"pred_p_{b}_high", np.nan), st.get(f"pred_p_{b}_low", np.nan))
            hi = max(st.get(f"pred_p_{b}_high", np.nan), st.get(f"pred_p_{b}_low", np.nan))
            inside &= ((grp[f"p_{b}"] >= lo - 1e-6) & (grp[f"p_{b}"] <= hi + 1e-6)).to_numpy()
        mu = grp["mu"].to_numpy()
        mu_dev = np.abs(mu - ss.loc[idx, "mu"].to_numpy())
        mu_swing = np.abs(mu - ss.loc[idx, "mu_sync"].to_numpy())
        first_minute = t <= TRANSIENT_S + 1e-9
        limited = np.zeros(len(grp), dtype=bool)
        for c in (*(f"lim_{n}" for n in units), *schema.soc_flags):
            limited |= grp[c].to_numpy() > 0.5
        row = dict(
            k=int(k),
            time_h=dT * k,
            settling_s=settle,
            mu_extreme=float(np.max(np.abs(mu))),
            mu_dev_max=float(np.max(mu_dev)),
            # the update's transient (the first minute) and the rest
            mu_dev_transient=float(np.max(mu_dev[first_minute], initial=0.0)),
            mu_dev_steady=float(np.max(mu_dev[~first_minute], initial=0.0)),
            # the swing about the synchronized motion along the ramps
            mu_sync_dev_transient=float(np.max(mu_swing[first_minute], initial=0.0)),
        )
        for n in units:
            row[f"err_mean_{n}"] = float(np.mean(np.abs(e[n][after])))
            row[f"err_max_{n}"] = float(np.max(np.abs(e[n][after])))
        for n in units:
            row[f"energy_err_{n}"] = float(np.sum(e[n] * dt) / 3600)
        row.update(
            in_prediction=float(np.sum(dt[inside]) / np.sum(dt)),
            saturated=bool(limited.any()),
            fc_switch=any(int(st[f"delta_{f}"]) != int(st[c])
                          for f, c in zip(schema.switched, schema.previous, strict=True)),
            fc_on=any(bool(int(st[f"delta_{f}"])) for f in schema.switched),
            shed=bool(grp["shedding"].any() or (grp["p_shed"] > 0).any()),
            setpoint_change=float(ordered_sum(d[n] for n in units)),
        )
        rows.append(row)
        prev_ss = ss.loc[idx[-1]]
    out = pd.DataFrame(rows)
    out["assumption_can_hold"] = ~(out["saturated"] | out["fc_switch"] | out["shed"])
    return out


def _units_of(v: pd.DataFrame) -> list[str]:
    """The units of a validation table, from its err_mean_<unit> columns."""
    head = "err_mean_"
    return [c[len(head):] for c in v.columns if c.startswith(head)]


def summarise(v: pd.DataFrame) -> dict:
    ok = v[v["assumption_can_hold"]]
    units = _units_of(v)
    return dict(
        intervals=int(len(v)),
        flagged=int((~v["assumption_can_hold"]).sum()),
        saturated=int(v["saturated"].sum()),
        fc_switch=int(v["fc_switch"].sum()),
        shed=int(v["shed"].sum()),
        settling_median_s=float(ok["settling_s"].median()) if len(ok) else None,
        settling_max_s=float(ok["settling_s"].max()) if len(ok) else None,
        err_after_settling_median_pu=float(
            np.median(np.max([ok[f"err_mean_{n}"] for n in units], axis=0))
        )
        if len(ok)
        else None,
        err_after_settling_max_pu=float(np.max(np.max([ok[f"err_max_{n}"] for n in units],
                                                      axis=0)))
        if len(ok)
        else None,
        energy_err_abs_sum_puh=float(np.sum(ordered_sum(np.abs(v[f"energy_err_{n}"])
                                                   for n in units))),
        energy_err_abs_sum_ok_puh=float(
            np.sum(ordered_sum(np.abs(ok[f"energy_err_{n}"]) for n in units))
        ),
        mu_extreme_rad_s=float(v["mu_extreme"].max()),
        mu_dev_max_rad_s=float(v["mu_dev_max"].max()),
        mu_dev_transient_max_rad_s=float(v["mu_dev_transient"].max()),
        mu_dev_steady_max_rad_s=float(v["mu_dev_steady"].max()),
        mu_sync_dev_transient_max_rad_s=float(v["mu_sync_dev_transient"].max()),
        mu_sync_dev_transient_max_ok_rad_s=float(ok["mu_sync_dev_transient"].max())
        if len(ok) else None,
        in_prediction_mean=float(v["in_prediction"].mean()),
    )


def _zoom_candidates(v: pd.DataFrame) -> dict[str, int]:
    picks = {}
    clean = v[v["assumption_can_hold"]]
    if len(clean):
        picks["setpoint change"] = int(clean.loc[clean["setpoint_change"].idxmax(), "k"])
    switched = v[v["fc_switch"]]
    on = switched[switched["fc_on"]]
    if len(on):
        picks["FC switch-on"] = int(on.iloc[0]["k"])
    elif len(switched):
        picks["FC switch-off"] = int(switched.iloc[0]["k"])
    sat = v[v["saturated"] & ~v["fc_switch"]]
    if len(sat):
        picks["saturation"] = int(sat.iloc[0]["k"])
    return picks


def plot_validation(
    runs: dict[str, tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]], out: Path,
    topology, T_ramp: float = 0.0,
) -> list[Path]:
    """The zooms (the first run's largest setpoint change, FC switch and saturation:
    the FMU, the plan's steady state and, with ramped updates, the synchronized
    motion along the ramps) and the error per interval of every run."""

    schema = RunSchema.of(topology)

    paths = []
    name, (steps, plant, v) = next(iter(runs.items()))
    picks = _zoom_candidates(v)
    ss = steady_frame(plant, steps, schema)
    colour = unit_colours(topology)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(
            len(picks), 1, figsize=(3.5, 1.6 * max(len(picks), 1)), squeeze=False
        )
        for ax, (label, k) in zip(axes[:, 0], picks.items(), strict=False):
            L = interval_hours(plant) * 3600.0
            sel = (plant["k"] == k) & (plant["t"] - L * k <= 30)
            t = plant.loc[sel, "t"] - L * k
            for unit in schema.units:
                sub = subscript(unit)
                ax.plot(
                    t, plant.loc[sel, f"p_{unit}"], color=colour[unit], label=f"$p{sub}$ FMU"
                )
                ax.plot(
                    t,
                    ss.loc[sel, f"p_{unit}"],
                    color=colour[unit],
                    ls="--",
                    lw=0.6,
                    label=f"$p{sub}$ steady state (8)",
                )
                if T_ramp > 0:
                    ax.plot(t, ss.loc[sel, f"p_{unit}_sync"], color=colour[unit], ls=":",
                            lw=0.8, label=f"$p{sub}$ (8) along the ramps")
            ax.set_title(f"{name}, interval k = {k} ({label})")
            ax.set_ylabel("power (pu)")
            ax.legend(ncol=2, loc="best", fontsize=5)
        axes[-1, 0].set_xlabel("time after the MPC update (s)")
        fig.tight_layout()
    paths += save(fig, out / "validation_zoom")
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 1, figsize=(3.5, 3.0), sharex=True)
        for g, (_, _, vv) in runs.items():
            ls = "-" if g == "adaptive" else "--"
            units = _units_of(vv)
            axes[0].semilogy(
                vv["time_h"],
                np.max([vv[f"err_max_{n}"] for n in units], axis=0) + 1e-12,
                ls=ls,
                color="k" if g == "adaptive" else "0.5",
                label=g,
            )
            axes[1].plot(
                vv["time_h"],
                ordered_sum(vv[f"energy_err_{n}"].abs() for n in units) * 1e3,
                ls=ls,
                color="k" if g == "adaptive" else "0.5",
                label=g,
            )
        first = next(iter(runs.values()))
        dT = interval_hours(first[1])
        for ax in axes:
            for _, r in first[2].iterrows():
                if not r["assumption_can_hold"]:
                    ax.axvspan(r["time_h"], r["time_h"] + dT, color="#fbe0e0", lw=0, zorder=0)
        axes[0].set_ylabel("max |p - p_ss| after\nsettling (pu)")
        axes[1].set_ylabel("|energy error|\n(1e-3 pu h)")
        axes[1].set_xlabel("time (h); shaded: assumption cannot hold")
        axes[0].legend()
        fig.align_ylabels(axes)
        fig.tight_layout()
    paths += save(fig, out / "validation_error")
    return paths


TOP_FILES = ("validation.json", "validation.md", "validation_zoom.png", "validation_zoom.pdf",
             "validation_error.png", "validation_error.pdf")


def runs_in(path: Path) -> tuple[dict[str, RunFolder], OwnedFolder]:
    """The runs of a saved study (its ``adaptive`` and ``fixed`` runs) or of one run,
    by configuration, and the folder that holds them."""
    if (path / "adaptive").is_dir() or (path / "fixed").is_dir():
        folders = {g: RunFolder(path / g) for g in ("adaptive", "fixed") if (path / g).is_dir()}
        return folders, StudyFolder(path)
    if (path / "run.json").is_file():
        run_folder = RunFolder(path)
        return {(run_folder.status() or {}).get("gains", "run"): run_folder}, run_folder
    raise RunFolderError(f"{path} is not a run or study folder")


def summary_table(summary: dict[str, dict]) -> str:
    """validation.md: one column per run of :func:`summarise`'s measures."""
    lines = ["| | " + " | ".join(summary) + " |", "|---|" + "---|" * len(summary)]
    labels = [
        ("intervals (flagged: saturation / FC switch / shed)", None),
        ("median / max settling time (s)", ("settling_median_s", "settling_max_s")),
        (
            "median / max abs(p - p_ss) after settling (pu)",
            ("err_after_settling_median_pu", "err_after_settling_max_pu"),
        ),
        (
            "sum abs(energy error), all / unflagged (pu h)",
            ("energy_err_abs_sum_puh", "energy_err_abs_sum_ok_puh"),
        ),
        ("max abs(mu) / max abs(mu - mu_ss) (rad/s)", ("mu_extreme_rad_s", "mu_dev_max_rad_s")),
        (
            "max abs(mu - mu_ss), first 60 s after an update / later (rad/s)",
            ("mu_dev_transient_max_rad_s", "mu_dev_steady_max_rad_s"),
        ),
        (
            "max abs(mu - mu_sync) along the ramped references, first 60 s, all / "
            "unflagged (rad/s)",
            ("mu_sync_dev_transient_max_rad_s", "mu_sync_dev_transient_max_ok_rad_s"),
        ),
        ("share of time p_B within the MPC's cases", ("in_prediction_mean", None)),
    ]
    for label, keys in labels:
        cells = []
        for s in summary.values():
            if keys is None:
                cells.append(
                    f"{s['intervals']} ({s['saturated']} / {s['fc_switch']} / {s['shed']})"
                )
            elif keys[1] is None:
                cells.append(f"{s[keys[0]]:.1%}")
            else:
                # either may be missing (no unflagged interval: every one saturated)
                cells.append(" / ".join("–" if v is None else f"{v:.3g}"
                                        for v in (s[keys[0]], s[keys[1]])))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def validate(path: Path) -> str:
    """Validate a saved run or study; write the tables and figures into it."""
    path = Path(path)
    folders, top = runs_in(path)
    runs, summary, ramps, topologies = {}, {}, {}, {}
    for g, f in folders.items():  # read and check everything before writing anything
        steps = f.read_steps()
        plant = f.read_plant(len(steps))
        cfg = ExperimentConfig.from_run_folder(f.path)
        topologies[g] = cfg.topology
        ramps[g] = cfg.plant.T_ramp
        runs[g] = (steps, plant, validate_frames(steps, plant, f.schema))
        summary[g] = summarise(runs[g][2])
        summary[g]["run_status"] = (f.status() or {}).get("status")
    table = summary_table(summary)
    with contextlib.ExitStack() as stack:
        for f in {id(x): x for x in [top, *folders.values()]}.values():
            if f.status() is not None:  # a folder of runs made one by one has no marker
                stack.enter_context(f.locked())
        for f in folders.values():
            f.may_write("validation.csv")
        if top.status() is not None:
            top.may_write(*TOP_FILES)
        for g, f in folders.items():
            runs[g][2].to_csv(f.path / "validation.csv", index=False)
            f.wrote("validation.csv")
        (path / "validation.json").write_text(json.dumps(summary, indent=1))
        plot_validation(runs, path, next(iter(topologies.values())),  # the zooms' run
                        next(iter(ramps.values())))
        (path / "validation.md").write_text(table)
        if top.status() is not None:
            top.wrote(*TOP_FILES)
    return (
        table + f"\nwritten: {path / 'validation.json'}, validation.md, validation_zoom.png, "
        "validation_error.png"
    )
