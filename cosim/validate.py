"""Does the synchronized-motion assumption hold? Per interval of a saved run.

For each 30 min interval the steady state the MPC plans with, eq. (8)-(9),
computed from the setpoints applied and the realised inputs of every saved
sample, is compared with the FMU trajectory saved in the run (no re-simulation,
no MPC). Per interval:

- ``settling_s``: time after the MPC update until both units' powers stay
  within 1 % of their steady-state change (band floored at 1e-3 pu);
- ``mu_extreme``: largest |mu| (rad/s) and ``mu_dev_max`` = max |mu - mu_ss|;
- ``mu_dev_transient`` / ``mu_dev_steady``: that maximum in the first minute after
  the update and later; ``mu_sync_dev_transient``: the first minute's max |mu -
  mu_sync|, mu_sync the synchronized motion along the ramped references (``[plant]
  T_ramp``; mu_sync = mu_ss with stepped updates);
- ``err_F_mean``, ``err_F_max``, ``err_B_mean``, ``err_B_max``: |p - p_ss| after
  settling (pu);
- ``energy_err_F``, ``energy_err_B``: integral of p - p_ss over the interval
  (pu h), i.e. the energy error of the steady-state model;
- ``in_prediction``: share of the interval in which the battery power lay
  between the MPC's two predicted cases (the paper's Remark 1);
- flags where the assumption cannot hold: ``saturated`` (a limiter active),
  ``fc_switch`` (FC switched on or off), ``shed`` (load shed or extra curtailment).
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import numpy as np
import pandas as pd

from .config import ExperimentConfig
from .metrics import TRANSIENT_S
from .results import OwnedFolder, RunFolder, RunFolderError, StudyFolder
from .schema import interval_hours

STEP_COLS = ("k", "u_F", "u_B", "u_PV", "chi_F", "chi_B", "delta_F", "delta_F_prev")
PLANT_COLS = (
    "t",
    "k",
    "w_PV",
    "w_L",
    "p_F",
    "p_B",
    "mu",
    "lim_F",
    "lim_B",
    "lim_soc",
    "shedding",
    "p_shed",
)


RAMPED = ("u_F", "u_B", "u_PV", "chi_F", "chi_B")


def references(plant: pd.DataFrame, steps: pd.DataFrame, T_ramp: float = 0.0
               ) -> dict[str, np.ndarray]:
    """The references the FMU's units use at every saved sample (its outputs
    ``u_F_ref`` ..., stated here in closed form from the applied inputs): at the
    update of interval k each moves linearly from the previous interval's input to
    the new one over ``T_ramp`` (<= the interval, so a ramp ends by the next
    update); the PV limit ramps between the limits in effect, from min(u_PV,
    w_PV) with w_PV at the update to min(u_PV, w_PV) with w_PV of the sample, and
    is u_PV once the ramp is over; an FC switched on ramps u_F from 0 and uses
    its gain at once; the first interval is where the FMU starts, in the steady
    state of its inputs."""
    s = steps.set_index("k")
    k = plant["k"].to_numpy()
    applied = {n: s.loc[k, n].to_numpy(dtype=float) for n in RAMPED}
    if not T_ramp > 0:
        return applied
    ks = np.sort(steps["k"].to_numpy())
    prev = {n: s[n].reindex(ks - 1).to_numpy(dtype=float) for n in RAMPED}
    switched_on = ((s.loc[ks, "delta_F"].to_numpy() > 0.5)
                   & (s.loc[ks, "delta_F_prev"].to_numpy() < 0.5))
    prev["u_F"] = np.where(switched_on, 0.0, prev["u_F"])
    prev["chi_F"] = np.where(switched_on, s.loc[ks, "chi_F"].to_numpy(), prev["chi_F"])
    pos = np.searchsorted(ks, k)
    L = interval_hours(plant) * 3600.0
    frac = np.clip((plant["t"].to_numpy() - k * L) / T_ramp, 0.0, 1.0)
    first = plant.groupby("k")["w_PV"].transform("first").to_numpy()  # at the update
    out = {}
    for n in RAMPED:
        start, aim = prev[n][pos], applied[n]
        if n == "u_PV":  # from the limit in effect at the update to the one now
            start, aim = np.minimum(start, first), np.minimum(aim, plant["w_PV"].to_numpy())
        ramped = start + (aim - start) * frac
        # no ramp in the first interval (start is NaN: no interval before it)
        out[n] = np.where((frac >= 1.0) | np.isnan(start), applied[n], ramped)
    return out


def steady_frame(plant: pd.DataFrame, steps: pd.DataFrame, T_ramp: float = 0.0
                 ) -> pd.DataFrame:
    """Eq. (8)-(9) (:func:`plant.steady_state`) for every saved sample, from the
    applied setpoints and the realised inputs held over that sample's step:
    ``p_F``, ``p_B``, ``mu``, the steady state the MPC plans with; and ``p_F_sync``,
    ``p_B_sync``, ``mu_sync``, the synchronized motion along the references in use
    (:func:`references`; equal to the plan once a ramp is over, and always with
    T_ramp = 0)."""
    from plant import steady_state

    s = steps.set_index("k").loc[plant["k"].to_numpy()]
    on = s["delta_F"].to_numpy() > 0.5
    w = dict(w_PV=plant["w_PV"].to_numpy(), w_L=plant["w_L"].to_numpy(), delta_F=on)
    ss = steady_state(**{n: s[n].to_numpy() for n in RAMPED}, **w)
    sync = steady_state(**references(plant, steps, T_ramp), **w) if T_ramp > 0 else ss
    return pd.DataFrame({"p_F": ss.p_F, "p_B": ss.p_B, "mu": ss.mu, "p_F_sync": sync.p_F,
                         "p_B_sync": sync.p_B, "mu_sync": sync.mu}, index=plant.index)


def _check(df: pd.DataFrame, cols, name: str) -> None:
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise RunFolderError(
            f"{name} lacks column(s) {', '.join(missing)}: not a complete droopmpc run"
        )


def validate_frames(steps: pd.DataFrame, plant: pd.DataFrame, T_ramp: float = 0.0
                    ) -> pd.DataFrame:
    """Per interval, the measures of the module docstring; ``T_ramp``, the run's
    ``[plant] T_ramp``, for the synchronized motion along the ramps."""
    _check(steps, STEP_COLS, "steps.csv")
    _check(plant, PLANT_COLS, "plant.csv.gz")
    if plant.empty or steps.empty:
        raise RunFolderError("the run has no completed interval")
    dT = interval_hours(plant)
    L = dT * 3600.0
    done = set(steps["k"])
    if not set(plant["k"]) <= done:
        raise RunFolderError(
            "plant.csv.gz has intervals that steps.csv lacks: the run folder is inconsistent"
        )
    ss = steady_frame(plant, steps, T_ramp)
    rows = []
    prev_ss = None
    for k, grp in plant.groupby("k", sort=True):
        idx = grp.index
        t = grp["t"].to_numpy() - L * k
        e_F = grp["p_F"].to_numpy() - ss.loc[idx, "p_F"].to_numpy()
        e_B = grp["p_B"].to_numpy() - ss.loc[idx, "p_B"].to_numpy()
        st = steps.loc[steps["k"] == k].iloc[0]
        first = ss.loc[idx[0]]
        d_F = abs(first["p_F"] - prev_ss["p_F"]) if prev_ss is not None else 0.0
        d_B = abs(first["p_B"] - prev_ss["p_B"]) if prev_ss is not None else 0.0
        band_F, band_B = 0.01 * max(d_F, 0.1), 0.01 * max(d_B, 0.1)
        outside = (np.abs(e_F) > band_F) | (np.abs(e_B) > band_B)
        early = t <= 120.0  # settling after the update, not the later small input steps
        late = np.flatnonzero(outside & early)
        settle = 0.0 if len(late) == 0 else float(t[min(late[-1] + 1, len(t) - 1)])
        after = t >= settle
        dt = np.diff(np.concatenate([[0.0], t]))
        pB_lo = min(st.get("pred_p_B_high", np.nan), st.get("pred_p_B_low", np.nan))
        pB_hi = max(st.get("pred_p_B_high", np.nan), st.get("pred_p_B_low", np.nan))
        inside = (grp["p_B"] >= pB_lo - 1e-6) & (grp["p_B"] <= pB_hi + 1e-6)
        mu = grp["mu"].to_numpy()
        mu_dev = np.abs(mu - ss.loc[idx, "mu"].to_numpy())
        mu_swing = np.abs(mu - ss.loc[idx, "mu_sync"].to_numpy())
        first_minute = t <= TRANSIENT_S + 1e-9
        rows.append(
            dict(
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
                err_F_mean=float(np.mean(np.abs(e_F[after]))),
                err_F_max=float(np.max(np.abs(e_F[after]))),
                err_B_mean=float(np.mean(np.abs(e_B[after]))),
                err_B_max=float(np.max(np.abs(e_B[after]))),
                energy_err_F=float(np.sum(e_F * dt) / 3600),
                energy_err_B=float(np.sum(e_B * dt) / 3600),
                in_prediction=float(np.sum(dt[inside.to_numpy()]) / np.sum(dt)),
                saturated=bool((grp["lim_F"] | grp["lim_B"] | grp["lim_soc"]).any()),
                fc_switch=bool(int(st["delta_F"]) != int(st["delta_F_prev"])),
                fc_on=bool(int(st["delta_F"])),
                shed=bool(grp["shedding"].any() or (grp["p_shed"] > 0).any()),
                setpoint_change=float(d_F + d_B),
            )
        )
        prev_ss = ss.loc[idx[-1]]
    out = pd.DataFrame(rows)
    out["assumption_can_hold"] = ~(out["saturated"] | out["fc_switch"] | out["shed"])
    return out


def summarise(v: pd.DataFrame) -> dict:
    ok = v[v["assumption_can_hold"]]
    return dict(
        intervals=int(len(v)),
        flagged=int((~v["assumption_can_hold"]).sum()),
        saturated=int(v["saturated"].sum()),
        fc_switch=int(v["fc_switch"].sum()),
        shed=int(v["shed"].sum()),
        settling_median_s=float(ok["settling_s"].median()) if len(ok) else None,
        settling_max_s=float(ok["settling_s"].max()) if len(ok) else None,
        err_after_settling_median_pu=float(
            np.median(np.maximum(ok["err_F_mean"], ok["err_B_mean"]))
        )
        if len(ok)
        else None,
        err_after_settling_max_pu=float(np.max(np.maximum(ok["err_F_max"], ok["err_B_max"])))
        if len(ok)
        else None,
        energy_err_abs_sum_puh=float(np.sum(np.abs(v["energy_err_F"]) + np.abs(v["energy_err_B"]))),
        energy_err_abs_sum_ok_puh=float(
            np.sum(np.abs(ok["energy_err_F"]) + np.abs(ok["energy_err_B"]))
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
    T_ramp: float = 0.0,
) -> list[Path]:
    """The zooms (the first run's largest setpoint change, FC switch and saturation:
    the FMU, the plan's steady state and, with ramped updates, the synchronized
    motion along the ramps) and the error per interval of every run."""
    import matplotlib.pyplot as plt

    from .plots import COLOURS, STYLE, save

    paths = []
    name, (steps, plant, v) = next(iter(runs.items()))
    picks = _zoom_candidates(v)
    ss = steady_frame(plant, steps, T_ramp)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(
            len(picks), 1, figsize=(3.5, 1.6 * max(len(picks), 1)), squeeze=False
        )
        for ax, (label, k) in zip(axes[:, 0], picks.items(), strict=False):
            L = interval_hours(plant) * 3600.0
            sel = (plant["k"] == k) & (plant["t"] - L * k <= 30)
            t = plant.loc[sel, "t"] - L * k
            for unit in ("F", "B"):
                ax.plot(
                    t, plant.loc[sel, f"p_{unit}"], color=COLOURS[unit], label=f"$p_{unit}$ FMU"
                )
                ax.plot(
                    t,
                    ss.loc[sel, f"p_{unit}"],
                    color=COLOURS[unit],
                    ls="--",
                    lw=0.6,
                    label=f"$p_{unit}$ steady state (8)",
                )
                if T_ramp > 0:
                    ax.plot(t, ss.loc[sel, f"p_{unit}_sync"], color=COLOURS[unit], ls=":",
                            lw=0.8, label=f"$p_{unit}$ (8) along the ramps")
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
            axes[0].semilogy(
                vv["time_h"],
                np.maximum(vv["err_F_max"], vv["err_B_max"]) + 1e-12,
                ls=ls,
                color="k" if g == "adaptive" else "0.5",
                label=g,
            )
            axes[1].plot(
                vv["time_h"],
                (vv["energy_err_F"].abs() + vv["energy_err_B"].abs()) * 1e3,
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


def validate(path: Path) -> str:
    """Validate a saved run or study; write the tables and figures into it."""
    path = Path(path)
    if (path / "adaptive").is_dir() or (path / "fixed").is_dir():
        folders = {g: RunFolder(path / g) for g in ("adaptive", "fixed") if (path / g).is_dir()}
        top: OwnedFolder = StudyFolder(path)
    elif (path / "run.json").is_file():
        run_folder = RunFolder(path)
        folders = {(run_folder.status() or {}).get("gains", "run"): run_folder}
        top = run_folder
    else:
        raise RunFolderError(f"{path} is not a run or study folder")
    runs, summary, ramps = {}, {}, {}
    for g, f in folders.items():  # read and check everything before writing anything
        steps = f.read_steps()
        plant = f.read_plant(len(steps))
        ramps[g] = ExperimentConfig.from_run_folder(f.path).plant.T_ramp
        runs[g] = (steps, plant, validate_frames(steps, plant, ramps[g]))
        summary[g] = summarise(runs[g][2])
        summary[g]["run_status"] = (f.status() or {}).get("status")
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
                a, b = s[keys[0]], s[keys[1]]
                cells.append(f"{a:.3g} / {b:.3g}" if a is not None else "–")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    table = "\n".join(lines) + "\n"
    with contextlib.ExitStack() as stack:
        for f in {id(x): x for x in [top, *folders.values()]}.values():
            if f.status() is not None:  # studies made before study.json: unlocked top
                stack.enter_context(f.locked())
        for f in folders.values():
            f.may_write("validation.csv")
        if top.status() is not None:
            top.may_write(*TOP_FILES)
        for g, f in folders.items():
            runs[g][2].to_csv(f.path / "validation.csv", index=False)
            f.wrote("validation.csv")
        (path / "validation.json").write_text(json.dumps(summary, indent=1))
        plot_validation(runs, path, next(iter(ramps.values())))  # the zooms' run
        (path / "validation.md").write_text(table)
        if top.status() is not None:
            top.wrote(*TOP_FILES)
    return (
        table + f"\nwritten: {path / 'validation.json'}, validation.md, validation_zoom.png, "
        "validation_error.png"
    )
