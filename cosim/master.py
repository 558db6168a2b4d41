"""The co-simulation master algorithm: the MPC in closed loop with the FMU plant.

At every MPC step k (one interval dT, 30 min by default): read x(k) from the
FMU; build the forecast intervals (eq. (21)); solve Problem 1; apply the
first-step inputs v(k) to the FMU; advance the one persistent FMU instance
through the interval in communication steps, feeding the realised PV
availability and load; record. The FMU's measured state is the only feedback:
nothing is taken from the MPC's own prediction.

Communication grid: after each MPC update ``fine_step`` (default 0.1 s) for
``fine_window`` (20 s), so the transients the setpoint change excites are in the
saved series (the validation of the synchronized-motion assumption reads them),
then ``comm_step`` (10 s) on multiples of it, ending exactly on the interval. The
realised signals are held over each communication step at their value at its
start; between samples the data are linear, and the load changes by at most
about 0.006 pu in 10 s, far below the forecast bands.

Run folders (:mod:`cosim.results`) are written by one process at a time, checked
before they are touched, and resumable after any stop: SIGINT and SIGTERM end a
run as ``interrupted`` (exit 130 / 143) at the next step boundary, a write error
as ``failed``.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.metadata
import platform
import signal
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from controller import MinmaxMPC
from controller.data import MicrogridData
from controller.forecast import Forecaster
from plant import Plant
from plant.build import build_fmu, fmu_checksum, source_digest

from .config import ExperimentConfig
from .results import Interrupted, RunFolder, RunFolderError, atomic_write, io_message
from .schema import BOUND_KEYS, CONFIGURATIONS, PAPER, RunSchema

# the files of a run folder; claimed in run.json when the run starts
RUN_FILES = ("config.toml", "provenance.json", "steps.csv", "plant.csv.gz", "checkpoint",
             "metrics.json", "fig3.png", "fig3.pdf")


@dataclass
class Progress:
    k: int
    steps: int
    last_solve: float
    path: str
    elapsed: float


def comm_grid(run, interval_s: float) -> np.ndarray:
    """Communication points within one MPC interval, seconds from its start: the
    fine window, then multiples of ``comm_step``, ending exactly on the interval."""
    n_fine = int(round(run.fine_window / run.fine_step))
    fine = np.arange(n_fine + 1) * run.fine_step
    first = np.floor(fine[-1] / run.comm_step + 1e-9) + 1
    last = int(round(interval_s / run.comm_step))
    coarse = np.arange(first, last + 1) * run.comm_step
    grid = np.concatenate([fine[fine < interval_s], coarse, [interval_s]])
    return np.unique(np.round(grid, 9))


@dataclass
class Setup:
    """Everything a run needs, built (and so validated) before a folder is touched."""

    cfg: ExperimentConfig
    gains: str
    data: MicrogridData
    forecaster: Forecaster
    mpc: MinmaxMPC
    fmu: Path
    grid: np.ndarray


def prepare(cfg: ExperimentConfig, gains: str | None) -> Setup:
    """Build data, forecasts, MPC and FMU: every check of the request happens here."""
    if gains not in CONFIGURATIONS:
        raise RunFolderError(f"--gains must be one of {', '.join(CONFIGURATIONS)}, "
                             f"got {gains!r}")
    mg = cfg.microgrid
    data = MicrogridData(**asdict(cfg.data))
    forecaster = Forecaster(data, J=mg.J, hours=cfg.run.hours, p_PV_max=mg.p_PV_max,
                            settings=cfg.forecast, dT=mg.dT)
    data.pv_available(np.array([0.0, cfg.steps * mg.interval_s]))  # the plant's window
    mpc = MinmaxMPC(mg, gains=CONFIGURATIONS[gains][0], settings=cfg.solver,
                    topology=cfg.topology)
    return Setup(cfg, gains, data, forecaster, mpc, build_fmu(topology=cfg.plant_topology()),
                 comm_grid(cfg.run, mg.interval_s))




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
                fmu_sha256=fmu_checksum(fmu), fmu_source_sha256=source_digest(),
                git_revision=rev, git_dirty=dirty, python=platform.python_version(),
                platform=platform.platform(), packages=versions,
                config_sha256=_sha(cfg.to_toml()))


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def request(cfg: ExperimentConfig, gains: str) -> dict:
    """What a run folder's results depend on, as stored in run.json."""
    text = cfg.to_toml()
    return dict(gains=gains, hours=cfg.run.hours, config_sha256=_sha(text),
                fmu_source_sha256=source_digest(), config=text)


def config_differences(old: ExperimentConfig, new: ExperimentConfig,
                       ignore: tuple[str, ...] = (), label: str = "run") -> list[str]:
    """``[section] key (run: a, requested: b)`` for every setting that differs
    (``ignore``: ``section.key`` names; ``label`` names the old side)."""
    a, b = old.to_dict(), new.to_dict()
    out = []
    for sec in a:
        for key in dict.fromkeys([*a[sec], *b[sec]]):
            va, vb = a[sec].get(key), b[sec].get(key)
            if f"{sec}.{key}" not in ignore and va != vb:
                name = "[[microgrid.unit]] tables" if key == "unit" else f"[{sec}] {key}"
                out.append(f"{name} ({label}: {va!r}, requested: {vb!r})")
    return out


class Stop:
    """Which signal asked the run to stop. The handler only records it: raising from
    a signal handler lets C extensions that poll for signals (CasADi does) swallow
    the exception, and the run went on as if nothing had happened."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def check(self) -> None:
        """Raise :class:`Interrupted` if SIGINT or SIGTERM arrived."""
        if self.signum is not None:
            raise Interrupted(self.signum)


@contextlib.contextmanager
def stop_on_signals():
    """SIGINT and SIGTERM are recorded (main thread only); ``check()`` raises
    :class:`Interrupted` at a safe point, and leaving the block does too."""
    stop = Stop()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum, frame):
        stop.signum = signum

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
        stop.check()
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _differences(folder: RunFolder, st: dict, cfg: ExperimentConfig | None,
                 gains: str | None) -> tuple[list[str], ExperimentConfig]:
    """How the run in ``folder`` differs from a request, hours aside (gains, an edited
    config.toml, the FMU sources, every setting); and the run's own configuration."""
    req = st.get("request") or {}
    if "config" not in req or _sha(req["config"]) != req.get("config_sha256"):
        raise RunFolderError(f"{folder.path / 'run.json'} does not hold the run's "
                             "configuration: the run can be neither resumed nor reused; "
                             "start over with --restart")
    old = ExperimentConfig.from_stored(req["config"])
    diff = []
    if gains is not None and gains != st.get("gains"):
        diff.append(f"--gains {gains} (the run's gains are {st.get('gains')})")
    with contextlib.suppress(FileNotFoundError):  # a kill before it was written: rewritten
        if _sha((folder.path / "config.toml").read_text(errors="replace")) != req[
                "config_sha256"]:
            diff.append("config.toml was changed after the run started (SHA-256 differs "
                        "from run.json; restore it)")
    if req.get("fmu_source_sha256") != source_digest():
        diff.append("the FMU sources changed since the run started (its saved plant state "
                    "belongs to the old build)")
    if cfg is not None:
        diff += config_differences(old, cfg, ignore=("run.hours",))
    return diff, old


def _resumed(folder: RunFolder, st: dict | None, cfg: ExperimentConfig | None,
             gains: str | None, hours: float | None) -> tuple[ExperimentConfig, str]:
    """The configuration a resumed run continues with; refuses what it cannot honour."""
    path = folder.path
    if st is None:
        raise RunFolderError(f"{path} holds no run to resume; start one without --resume")
    diff, old = _differences(folder, st, cfg, gains)
    if diff:
        raise RunFolderError(f"the run in {path} differs from this request: "
                             f"{'; '.join(diff[:3])}{' ...' if len(diff) > 3 else ''}. A "
                             "resumed run keeps its configuration, gains and FMU build: use "
                             "another --out, or start over with --restart")
    if cfg is not None and hours is None and cfg.run.hours != old.run.hours:
        hours = cfg.run.hours
    done_h = st.get("steps_done", 0) * old.microgrid.dT
    if hours is not None and hours != old.run.hours:
        if hours < done_h:
            raise RunFolderError(f"--hours {hours:g} is less than the {done_h:g} h the run in "
                                 f"{path} has done already")
        return old.with_hours(hours), st["gains"]
    if st.get("status") == "complete":
        raise RunFolderError(f"the run in {path} is already complete (give --hours above "
                             f"{old.run.hours:g} to extend it)")
    return old, st["gains"]


def run(cfg: ExperimentConfig | None, gains: str | None, out: str | Path,
        resume: bool = False, restart: bool = False,
        progress: Callable[[Progress], None] | None = None, hours: float | None = None,
        reuse_complete: bool = False) -> RunFolder:
    """Run one closed-loop co-simulation into the folder ``out``.

    A new run needs ``gains``; ``cfg`` defaults to the paper's study and ``hours``
    overrides ``[run] hours``. With ``resume`` the run continues with the
    configuration and gains it started with: a ``cfg`` or ``gains`` given must
    equal them (except hours: more hours extend the run, also a complete one).
    ``restart`` discards an incomplete run of ours in ``out`` and starts again.
    ``reuse_complete`` returns a complete run for the same request untouched.
    """
    t_start = time.perf_counter()
    folder = RunFolder(out)
    folder.check_ours()
    setup = None
    if not resume:
        cfg = (cfg or ExperimentConfig()).with_hours(hours)
        setup = prepare(cfg, gains)
    with stop_on_signals() as stop, folder.locked():
        st = folder.status()
        if reuse_complete and st is not None and st.get("status") == "complete":
            diff, old = _differences(folder, st, cfg, gains)
            old_hours = old.run.hours
            if not diff and old_hours == cfg.run.hours:
                return folder
            if diff or not (resume and cfg.run.hours > old_hours):
                diff += [f"[run] hours (run: {old_hours!r}, requested: {cfg.run.hours!r})"
                         ] if old_hours != cfg.run.hours else []
                raise RunFolderError(
                    f"{folder.path} holds a complete run for another request: "
                    f"{'; '.join(diff[:3])}; use another --out"
                    + (" (or --resume to extend it)" if cfg.run.hours > old_hours else ""))
        if resume:
            cfg, gains = _resumed(folder, st, cfg, gains, hours)
            setup = prepare(cfg, gains)
            verified = folder.verify_checkpoint()
            folder.may_write(*RUN_FILES)
            # everything checked: now touch
            folder.cut_to_checkpoint(verified[0] if verified else None)
            if cfg.run.hours != st["request"]["hours"]:
                ext = st.get("hours_history", [st["request"]["hours"]])
                folder.set_status(request=request(cfg, gains),
                                  hours_history=[*ext, cfg.run.hours])
            atomic_write(folder.path / "config.toml", cfg.to_toml().encode())
            if not (folder.path / "provenance.json").is_file():  # killed before it was written
                folder.write_json("provenance.json", provenance(cfg, setup.fmu, gains))
            folder.set_status(status="running", error=None, steps=cfg.steps,
                              resumed_at=[*st.get("resumed_at", []),
                                          int(verified[0]["k_done"]) if verified else 0])
        else:
            if st is not None:
                if not restart:
                    raise RunFolderError(
                        f"{folder.path} already holds a run (status {st.get('status')}); "
                        "continue it with --resume, start it over with --restart, or use "
                        "another --out")
                if st.get("status") == "complete":
                    raise RunFolderError(f"{folder.path} holds a complete run, which --restart "
                                         "never discards; use another --out")
                folder.remove_own_files()
            verified = None
            folder.may_write(*RUN_FILES)
            folder.set_status(status="running", gains=gains, steps=cfg.steps, steps_done=0,
                              request=request(cfg, gains), files=list(RUN_FILES))
            atomic_write(folder.path / "config.toml", cfg.to_toml().encode())
            folder.write_json("provenance.json", provenance(cfg, setup.fmu, gains))
        return _loop(folder, setup, verified, progress, t_start, stop)


def _loop(folder: RunFolder, setup: Setup, verified, progress, t_start: float,
          stop: Stop) -> RunFolder:
    """The MPC steps from the checkpoint (or 0) to the end; ``t_start`` is when the
    request arrived, so the set-up time includes data, forecasts, MPC and FMU."""
    cfg, mpc, data, forecaster, grid = (setup.cfg, setup.mpc, setup.data, setup.forecaster,
                                        setup.grid)
    mg = cfg.microgrid
    K, J, L = cfg.steps, mg.J, mg.interval_s
    plant: Plant | None = None
    k0 = k = 0
    topo = cfg.topology
    schema = RunSchema.of(topo)
    fcs, bats = schema.fcs, schema.batteries
    # every FC starts in [microgrid] delta_F_0
    delta_prev = {f: mg.delta_F_0 for f in fcs}
    columns = schema.step_columns(J)
    timing = dict.fromkeys(("forecast", "mpc", "fmu", "io"), 0.0)
    clock = time.perf_counter
    t_run = clock()
    try:
        if verified is not None:
            meta, fmu_state, mpc_state = verified
            k0, saved = int(meta["k_done"]), meta["delta_prev"]
            # a checkpoint of the paper's topology before units had names holds one bit
            delta_prev = saved if isinstance(saved, dict) else {fcs[0]: int(saved)}
            mpc.restore_plan(mpc_state)
            # any valid start: the saved state replaces it
            plant = Plant(setup.fmu, parameters=cfg.plant_parameters(),
                          inputs={**{f"delta_{f}": True for f in fcs}, "w_L": 0.5,
                                  f"u_{bats[0]}": 0.5})
            plant.deserialize(fmu_state, meta["fmu_time"])
        t_setup = clock() - t_start
        k = k0
        for k in range(k0, K):
            stop.check()  # between steps: a step is written whole or not at all
            t0 = k * L
            x_k = (dict(zip(bats, plant.get_vector(schema.soc), strict=True))
                   if plant is not None else topo.x0())
            c0 = clock()
            b = forecaster.bounds(k, CONFIGURATIONS[setup.gains][1])
            c1 = clock()
            d = mpc.solve(x0={n: float(v) for n, v in x_k.items()},
                          delta_F_prev={n: int(v) for n, v in delta_prev.items()}, **b)
            c2 = clock()
            timing["forecast"] += c1 - c0
            timing["mpc"] += c2 - c1
            times = t0 + grid
            w_pv, w_l = data.pv_available(times), data.load(times)
            inputs = d.inputs()
            if plant is None:
                plant = Plant(setup.fmu, parameters=cfg.plant_parameters(),
                              inputs={**inputs, "w_PV": w_pv[0], "w_L": w_l[0]})
            plant.set(**inputs)
            rows, flags = plant.sweep(times, {"w_PV": w_pv, "w_L": w_l}, schema.record,
                                      schema.flags)
            c3 = clock()
            timing["fmu"] += c3 - c2
            table = {"t": times[1:], "k": k, "w_PV": w_pv[:-1], "w_L": w_l[:-1],
                     **{name: rows[:, j] for j, name in enumerate(schema.record)}, **inputs,
                     **{name: flags[:, j] for j, name in enumerate(schema.flags)}}
            folder.append_plant(table, len(grid) - 1)
            folder.append_step(step_row(k, x_k, delta_prev, d, b, forecaster.realised(k), J,
                                        mg.dT, schema), columns)
            delta_prev = dict(d.delta)
            folder.save_checkpoint(k + 1, plant.serialize(), plant.time, mpc.plan_state(),
                                   {"delta_prev": delta_prev})
            folder.set_status(steps_done=k + 1, last_solve_s=round(d.solve_time, 4),
                              last_path=d.path)
            timing["io"] += clock() - c3
            if progress:
                progress(Progress(k + 1, K, d.solve_time, d.path, time.perf_counter() - t_run))
        stop.check()
        from .metrics import compute_metrics
        from .plots import plot_run

        c4 = clock()
        metrics = compute_metrics(folder, cfg)
        folder.write_json("metrics.json", metrics)
        plot_run(folder, cfg)
        timing["metrics_plots"] = clock() - c4
        timing["setup"] = t_setup
        timing["loop"] = c4 - t_run
        stop.check()
        folder.set_status(status="complete", error=None, timing_s=timing)
        return folder
    except Interrupted as exc:
        _mark(folder, "interrupted", f"stopped by signal {exc.signum} at step {k}")
        raise
    except OSError as exc:
        msg = io_message(exc, f"the run in {folder.path} stopped at step {k}")
        _mark(folder, "failed", msg)
        raise RunFolderError(msg) from None
    except BaseException as exc:
        _mark(folder, "failed", f"{type(exc).__name__}: {exc}")
        raise
    finally:
        if plant is not None:
            plant.close()


def _mark(folder: RunFolder, status: str, error: str) -> None:
    """Record how the run ended, if the folder can still be written."""
    with contextlib.suppress(OSError):  # else it stays "running", which resumes as well
        folder.set_status(status=status, error=error)


def step_row(k: int, x_k: dict, delta_prev: dict, d, b: dict, real: dict, J: int,
             dT: float, schema: RunSchema = PAPER) -> dict:
    """One row of ``steps.csv`` (columns: ``schema.step_columns(J)``)."""
    tr = d.trajectories
    row = dict(k=k, time_h=k * dT,
               **{c: float(x_k[n]) for c, n in zip(schema.measured, schema.batteries,
                                                    strict=True)},
               **{c: int(delta_prev[n]) for c, n in zip(schema.previous, schema.fcs,
                                                        strict=True)},
               **d.inputs(), objective=d.objective, gap=d.gap, solve_time=d.solve_time,
               path=d.path, status=d.status,
               relaxation=max(d.relaxation.values()) if d.relaxation else 0.0,
               w_PV_real=float(real["w_PV"][0]), w_L_real=float(real["w_L"][0]))
    for key in BOUND_KEYS:
        for j in range(J):
            row[f"{key}_{j}"] = float(b[key][j])
    for s in ("high", "low"):
        for n in (*(f"p_{u}" for u in schema.units), "p_PV", "mu"):
            v = tr.get(f"{n}_{s}")
            row[f"pred_{n}_{s}"] = float(v[0]) if v is not None else np.nan
        for col, bat in zip(schema.soc, schema.batteries, strict=True):
            v = tr.get(f"x_{bat}_{s}")
            row[f"pred_{col}_{s}"] = float(v[1]) if v is not None else np.nan
    row["message"] = d.message.replace("\n", " ").replace("\r", " ")[:300]
    return row
