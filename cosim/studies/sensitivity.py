"""Where the synchronized-motion assumption fails: a sweep through the FMU.

For each droop gain chi (both units, including values beyond the paper's range
[0.314, 3.141]), filter constant tau (0.1-2 s) and coupling reactance X
(0.05-0.5 pu), the FMU starts in steady state and takes the disturbance an MPC
update brings: ``STEP`` pu of setpoint moved from the battery to the FC
(u_F + STEP, u_B - STEP), which excites the units' relative swing (a load step
is shared in proportion and barely does). Measured: damping ratio (log
decrement), 1 % settling time, overshoot, loss of synchronism. Drawn over
them: the linearised estimates of :mod:`cosim.analyses.smallsignal`. Independent
runs go to the parallel runner (:mod:`cosim.engine.cluster`).
"""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from controller import MicrogridParameters
from plant import FMUPlant, PlantError, steady_state
from plant.build import build_fmu

from ..analyses.plots import STYLE, save
from ..analyses.smallsignal import (
    coefficients,
    damping_from_peaks,
    overshoot,
    plant_modes,
    settling_time,
    step_response,
)
from ..engine.cluster import check_workers, map_cases
from ..engine.folders import new_output_folder, save_results

STEP = 1.0  # pu of setpoint moved from the battery to the FC
BASE = dict(u_F=0.8, u_B=0.2, u_PV=0.0, w_PV=0.0, w_L=1.0, delta_F=True)
PAPER = MicrogridParameters()  # Table II's gain range, inside the swept one
CHI = (0.1, PAPER.chi_min, 1.0, PAPER.chi_max, 6.0, 10.0, 20.0)
TAU = (0.1, 0.25, 0.5, 1.0, 2.0)
X = (0.05, 0.1, 0.2, 0.3, 0.5)


def one_case(chi: float, tau: float, X_: float, horizon: float = 60.0, dt: float = 0.01,
             fmu_path: Path | None = None) -> dict:
    """One setpoint redistribution through the FMU (``fmu_path``, default: the
    cached build) against the small-signal model."""

    inputs = dict(BASE, chi_F=chi, chi_B=chi)
    new = dict(inputs, u_F=BASE["u_F"] + STEP, u_B=BASE["u_B"] - STEP)
    ss = steady_state(**new)
    params = dict(
        tau_F=tau,
        tau_B=tau,
        X_F=X_,
        X_B=X_,
        x_0_B=1.5,
        k_lim=min(0.5, 0.5 / tau),
        p_max_F=10.0,
        p_max_B=10.0,
        p_min_B=-10.0,
    )
    old = steady_state(**inputs)
    step = ss.p_F - old.p_F
    band = 0.01 * abs(step)
    # the small-signal model at the new equilibrium, and its response to the same step
    # (the units F, B with a = V^2 / X = 1 / X_)
    k = coefficients([ss.p_F, ss.p_B], [1.0 / X_, 1.0 / X_])
    lin = plant_modes([chi, chi], [tau, tau], k)
    t_lin = np.arange(int(round(horizon / dt)) + 1) * dt
    lin_err = step_response([chi, chi], [tau, tau], k, [STEP, -STEP], t_lin)[:, 0] - step
    out = dict(
        chi=chi,
        tau=tau,
        X=X_,
        zeta_lin=lin.zeta,
        omega_n_lin=lin.omega_n,
        settling_lin=settling_time(t_lin, lin_err, band),
        lost_sync=False,
    )
    try:
        with FMUPlant(fmu_path, parameters=params, inputs=inputs) as p:
            p.set(**new)
            t, d = p.advance(horizon, dt, ("p_F",))
    except PlantError as exc:
        out.update(
            lost_sync=True,
            zeta=np.nan,
            settling=np.nan,
            overshoot=np.nan,
            message=str(exc).splitlines()[-1][:200],
        )
        return out
    err = d[:, 0] - ss.p_F
    zeta, _ = damping_from_peaks(t, err)
    out.update(zeta=zeta, settling=settling_time(t, err, band), overshoot=overshoot(err, step))
    return out


def sweep(cases: list[tuple], workers: int | None = None, fmu_path: Path | None = None,
          case=None) -> list[dict]:
    """``case(*c, fmu_path=...)`` for every tuple c of ``cases`` (default:
    :func:`one_case`), in order, on ``workers`` processes of the parallel runner
    (cosim.engine.cluster; default: the cores, at most 4)."""

    fmu_path = fmu_path or build_fmu()  # once, not in every worker
    run = functools.partial(case or one_case, fmu_path=fmu_path)
    return map_cases(run, cases, workers or min(os.cpu_count() or 1, 4))


def _heatmap(ax, results, xkey, xs, ykey, ys, value, lin_value, title):
    grid = np.full((len(ys), len(xs)), np.nan)
    lin = np.full_like(grid, np.nan)
    lost = np.zeros_like(grid, dtype=bool)
    for r in results:
        if r[xkey] in xs and r[ykey] in ys:
            i, j = ys.index(r[ykey]), xs.index(r[xkey])
            grid[i, j], lin[i, j], lost[i, j] = r[value], r[lin_value], r["lost_sync"]
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    cs = ax.contour(np.arange(len(xs)), np.arange(len(ys)), lin, colors="w", linewidths=0.6)
    ax.clabel(cs, fontsize=5, fmt="%.2g")
    for i, j in zip(*np.nonzero(lost), strict=True):
        ax.text(j, i, "×", ha="center", va="center", color="r", fontsize=8)
    ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
    ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys])
    ax.set_title(title)
    return im


def plot(results: list[dict], out: Path) -> list[Path]:

    paths = []
    taus = sorted({r["tau"] for r in results if r["X"] == 0.1})
    xs_ = sorted({r["X"] for r in results if r["tau"] == 0.5})
    chis = sorted({r["chi"] for r in results})
    for name, ykey, ys, fixed in (("tau", "tau", taus, ("X", 0.1)), ("X", "X", xs_, ("tau", 0.5))):
        sub = [r for r in results if r[fixed[0]] == fixed[1]]
        with plt.rc_context(STYLE):
            fig, axes = plt.subplots(1, 2, figsize=(7.0, 2.6))
            for ax, (val, lin, title) in zip(
                axes,
                (
                    ("zeta", "zeta_lin", "damping ratio (colour: FMU, lines: linear)"),
                    ("settling", "settling_lin", "1 % settling time (s)"),
                ),
                strict=True,
            ):
                im = _heatmap(ax, sub, "chi", chis, ykey, ys, val, lin, title)
                fig.colorbar(im, ax=ax, fraction=0.05)
                ax.set_xlabel(r"droop gain $\chi$ (rad/(s pu))")
                ax.set_ylabel(r"$\tau$ (s)" if ykey == "tau" else r"$X$ (pu)")
            fig.suptitle(
                f"setpoint step {STEP} pu (battery to FC), {fixed[0]} = {fixed[1]}; "
                "× loss of synchronism",
                fontsize=7,
            )
            fig.tight_layout()
        paths += save(fig, out / f"sensitivity_{name}")
    return paths


def sensitivity(out: Path, quick: bool = False, workers: int | None = None,
                fmu_path: Path | None = None) -> str:
    check_workers(workers)
    out = new_output_folder(out, "sensitivity sweep")
    chis = (PAPER.chi_min, PAPER.chi_max, 20.0) if quick else CHI
    taus = (0.1, 0.5, 2.0) if quick else TAU
    xs = (0.05, 0.1, 0.5) if quick else X
    cases = sorted(
        {(c, t, 0.1) for c in chis for t in taus} | {(c, 0.5, x) for c in chis for x in xs}
    )
    results = sweep(cases, workers, fmu_path)
    save_results(out, "sensitivity.json", json.dumps(results, indent=1, default=float).encode())
    plot(results, out)
    ok = [r for r in results if not r["lost_sync"] and np.isfinite(r["zeta"]) and r["zeta"] < 0.9]
    dz = [abs(r["zeta"] / r["zeta_lin"] - 1) for r in ok]
    lost = [r for r in results if r["lost_sync"]]
    st = [abs(r["settling"] / r["settling_lin"] - 1) for r in results
          if not r["lost_sync"] and np.isfinite(r["settling"]) and np.isfinite(r["settling_lin"])]
    lines = [
        f"{len(results)} cases; loss of synchronism in {len(lost)}: "
        + ", ".join(f"chi={r['chi']:g} tau={r['tau']:g} X={r['X']:g}" for r in lost),
        f"damping: FMU vs linearised, median relative difference {np.median(dz):.1%}, "
        f"max {np.max(dz):.1%} (oscillatory cases)",
        f"1 % settling time: FMU vs linear response, median relative difference "
        f"{np.median(st):.1%}, max {np.max(st):.1%}",
        f"results in {out} (sensitivity.json, sensitivity_tau.png, sensitivity_X.png)",
    ]
    return "\n".join(lines)
