"""The co-simulation master algorithm (SPEC section 6).

At every MPC step k (30 min): read x(k) from the FMU; build the forecast
intervals; solve Problem 1; apply the first-step inputs v(k) to the FMU; advance
the one persistent FMU instance through 1800 s in communication steps, feeding
the realised PV availability and load; record. The FMU's measured state is the
only feedback: nothing is taken from the MPC's own prediction.

Communication grid: after each MPC update ``fine_step`` (default 0.1 s) for
``fine_window`` (20 s), so the transients the setpoint change excites are in the
saved series (the validation of the synchronized-motion assumption reads them),
then ``comm_step`` (10 s). The realised signals are held over each communication
step at their value at its start; between samples the data are linear, and the
load changes by at most about 0.006 pu in 10 s, far below the forecast bands.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.metadata
import platform
import subprocess
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from controller import MinmaxMPC
from controller.data import MicrogridData
from controller.forecast import Forecaster
from plant import Plant
from plant.build import build_fmu, fmu_checksum

from .config import ExperimentConfig
from .results import RunFolder

RECORD = ("p_F", "p_B", "p_PV", "pm_F", "pm_B", "mu", "mu_F", "mu_B", "x", "E_F", "E_B",
          "E_PV", "E_L", "E_shed", "E_curt", "p_shed", "p_curt")
FLAGS = ("lim_F", "lim_B", "lim_soc", "shedding")
BOUND_KEYS = ("w_PV_low", "w_PV_high", "w_L_low", "w_L_high")


@dataclass
class Progress:
    k: int
    steps: int
    last_solve: float
    path: str
    elapsed: float


def comm_grid(run) -> np.ndarray:
    """Communication points within one MPC interval, seconds from its start."""
    n_fine = int(round(run.fine_window / run.fine_step))
    fine = np.arange(n_fine + 1) * run.fine_step
    coarse_start = fine[-1]
    n_coarse = int(round((1800.0 - coarse_start) / run.comm_step))
    coarse = coarse_start + np.arange(1, n_coarse + 1) * run.comm_step
    grid = np.concatenate([fine, coarse])
    if grid[-1] < 1800.0 - 1e-9:  # fine window not a multiple of comm_step
        grid = np.append(grid, 1800.0)
    return np.round(grid, 9)


def plant_parameters(cfg: ExperimentConfig) -> dict[str, float]:
    mg = cfg.microgrid
    shared = dict(x_0=mg.x_0, x_min=mg.x_min, x_max=mg.x_max, p_F_min=mg.p_F_min,
                  p_F_max=mg.p_F_max, p_B_min=mg.p_B_min, p_B_max=mg.p_B_max)
    return {**asdict(cfg.plant), **shared}


def provenance(cfg: ExperimentConfig, fmu: Path, gains: str) -> dict:
    versions = {}
    for pkg in ("numpy", "scipy", "pandas", "casadi", "pyscipopt", "fmpy", "statsmodels",
                "matplotlib", "gurobipy"):
        with contextlib.suppress(importlib.metadata.PackageNotFoundError):
            versions[pkg] = importlib.metadata.version(pkg)
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).parent, timeout=5).stdout.strip() or None
        dirty = bool(subprocess.run(["git", "status", "--porcelain"], capture_output=True,
                                    text=True, cwd=Path(__file__).parent,
                                    timeout=5).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        rev, dirty = None, None
    return dict(gains=gains, seed=cfg.forecast.seed, fmu=str(fmu),
                fmu_sha256=fmu_checksum(fmu), git_revision=rev, git_dirty=dirty,
                python=platform.python_version(), platform=platform.platform(),
                packages=versions,
                config_sha256=hashlib.sha256(cfg.to_toml().encode()).hexdigest())


def run(cfg: ExperimentConfig, gains: str, out: str | Path, resume: bool = False,
        progress: Callable[[Progress], None] | None = None) -> RunFolder:
    """Run one closed-loop co-simulation into the folder ``out``."""
    t_start = time.perf_counter()
    folder = RunFolder(out)
    folder.prepare(resume)
    if resume:  # a resumed run continues with the configuration it started with
        cfg = ExperimentConfig.from_toml(folder.path / "config.toml")
        gains = folder.status()["gains"]
    mg, rs = cfg.microgrid, cfg.run
    K, J = rs.steps, mg.J
    # everything that can fail on bad input fails here, before anything is written
    data = MicrogridData(**asdict(cfg.data))
    forecaster = Forecaster(data, J=J, hours=rs.hours, p_PV_max=mg.p_PV_max,
                            settings=cfg.forecast)
    mpc = MinmaxMPC(mg, gains=gains, settings=cfg.solver)
    fmu = build_fmu()
    grid = comm_grid(rs)
    if not resume:
        (folder.path / "config.toml").write_text(cfg.to_toml())
        folder.write_json("provenance.json", provenance(cfg, fmu, gains))
        folder.set_status(status="running", gains=gains, steps=K, steps_done=0)

    t_setup = time.perf_counter() - t_start
    plant: Plant | None = None
    k0, delta_prev = 0, mg.delta_F_0
    if resume:
        meta, fmu_state, mpc_state = folder.load_checkpoint()
        k0, delta_prev = meta["k_done"], meta["delta_prev"]
        mpc.restore_plan(mpc_state)
        plant = Plant(fmu, parameters=plant_parameters(cfg), inputs={"delta_F": True,
                                                                   "w_L": 0.5, "u_B": 0.5})
        plant.deserialize(fmu_state, meta["fmu_time"])
    step_columns: list[str] | None = None
    t_run = time.perf_counter()
    timing = dict.fromkeys(("forecast", "mpc", "fmu", "io"), 0.0)
    clock = time.perf_counter
    try:
        for k in range(k0, K):
            t0 = k * 1800.0
            x_k = plant.get("x")["x"] if plant is not None else mg.x_0
            c0 = clock()
            b = forecaster.bounds(k)
            c1 = clock()
            d = mpc.solve(x0=float(x_k), delta_F_prev=int(delta_prev), **b)
            c2 = clock()
            timing["forecast"] += c1 - c0
            timing["mpc"] += c2 - c1
            times = t0 + grid
            w_pv, w_l = data.pv_available(times), data.load(times)
            inputs = d.inputs()
            if plant is None:
                plant = Plant(fmu, parameters=plant_parameters(cfg),
                              inputs={**inputs, "w_PV": w_pv[0], "w_L": w_l[0]})
            plant.set(**inputs)
            rows = np.empty((len(grid) - 1, len(RECORD)))
            flags = np.empty((len(grid) - 1, len(FLAGS)), dtype=int)
            for i in range(len(grid) - 1):
                plant.set(w_PV=float(w_pv[i]), w_L=float(w_l[i]))
                plant.step(float(grid[i + 1] - grid[i]))
                rows[i] = plant.get_vector(RECORD)
                flags[i] = plant.get_flags(FLAGS)
            c3 = clock()
            timing["fmu"] += c3 - c2
            frame = pd.DataFrame(rows, columns=list(RECORD))
            frame.insert(0, "t", times[1:])
            frame.insert(1, "k", k)
            frame.insert(2, "w_PV", w_pv[:-1])
            frame.insert(3, "w_L", w_l[:-1])
            for name, value in inputs.items():
                frame[name] = value
            for j, name in enumerate(FLAGS):
                frame[name] = flags[:, j]
            folder.append_plant(frame)
            real = forecaster.realised(k)
            row = step_row(k, x_k, delta_prev, d, b, real, J)
            step_columns = step_columns or list(row)
            folder.append_step(row, step_columns)
            delta_prev = d.delta_F
            folder.save_checkpoint(k + 1, plant.serialize(), plant.time, mpc.plan_state(),
                                   {"delta_prev": int(delta_prev)})
            folder.set_status(steps_done=k + 1, last_solve_s=round(d.solve_time, 4),
                              last_path=d.path)
            timing["io"] += clock() - c3
            if progress:
                progress(Progress(k + 1, K, d.solve_time, d.path, time.perf_counter() - t_run))
    except BaseException as exc:
        folder.set_status(status="failed" if not isinstance(exc, KeyboardInterrupt)
                          else "interrupted", error=f"{type(exc).__name__}: {exc}")
        raise
    finally:
        if plant is not None:
            plant.close()
    from .metrics import compute_metrics
    from .plots import plot_run

    c4 = clock()
    metrics = compute_metrics(folder, cfg)
    folder.write_json("metrics.json", metrics)
    plot_run(folder, cfg)
    timing["metrics_plots"] = clock() - c4
    timing["setup"] = t_setup
    timing["loop"] = c4 - t_run
    folder.set_status(status="complete", error=None, timing_s=timing)
    return folder


def step_row(k: int, x_k: float, delta_prev: int, d, b: dict, real: dict, J: int) -> dict:
    tr = d.trajectories
    row = dict(k=k, time_h=k * 0.5, x_measured=float(x_k), delta_F_prev=int(delta_prev),
               u_F=d.u_F, u_B=d.u_B, u_PV=d.u_PV, delta_F=d.delta_F, chi_F=d.chi_F,
               chi_B=d.chi_B, objective=d.objective, gap=d.gap, solve_time=d.solve_time,
               path=d.path, status=d.status,
               relaxation=max(d.relaxation.values()) if d.relaxation else 0.0,
               w_PV_real=float(real["w_PV"][0]), w_L_real=float(real["w_L"][0]))
    for key in BOUND_KEYS:
        for j in range(J):
            row[f"{key}_{j}"] = float(b[key][j])
    for s in ("high", "low"):
        for n in ("p_F", "p_B", "p_PV", "mu"):
            v = tr.get(f"{n}_{s}")
            row[f"pred_{n}_{s}"] = float(v[0]) if v is not None else np.nan
        v = tr.get(f"x_{s}")
        row[f"pred_x_{s}"] = float(v[1]) if v is not None else np.nan
    row["message"] = d.message.replace("\n", " ")[:300]
    return row
