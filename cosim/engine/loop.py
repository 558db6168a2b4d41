"""The co-simulation master algorithm: the MPC in closed loop with the FMU plant.

At every MPC step k (one interval dT, 30 min by default): read x(k) from the
FMU; build the forecast intervals (eq. (21)), or the scenarios of the scenario
MPC; let the configuration's controller decide (Problem 1, the scenario MPC or
the rules: :func:`controller_of`); apply the first-step inputs v(k) to the FMU;
advance the one persistent FMU instance through the interval in communication
steps, feeding the realised PV availability and load; record. The FMU's
measured state is the only feedback: nothing is taken from the MPC's own
prediction.

Communication grid: after each MPC update ``fine_step`` (default 0.1 s) for
``fine_window`` (20 s), so the transients the setpoint change excites are in the
saved series (the validation of the synchronized-motion assumption reads them),
then ``comm_step`` (10 s) on multiples of it, ending exactly on the interval. The
realised signals are held over each communication step at their value at its
start; between samples the data are linear, and the load changes by at most
about 0.006 pu in 10 s, far below the forecast bands.

Run folders (:mod:`cosim.engine.folders`, whose policy is
:mod:`cosim.engine.policy`) are written by one process at a time, checked
before they are touched, and resumable after any stop: SIGINT and SIGTERM end a
run as ``interrupted`` (exit 130 / 143) at the next step boundary, a write error
as ``failed``.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controller.registry import Configuration, Context, Controller, RegistryError, registry
from plant import FMUFactory, Plant, PlantFactory
from plant.build import build_fmu
from sitedata.data import MicrogridData
from sitedata.forecast import Forecaster

from ..config import ExperimentConfig, configurations, open_data
from ..errors import Interrupted, RunFolderError
from . import policy
from .folders import RunFolder, io_message
from .schema import BOUND_KEYS, RunSchema
from .signals import Stop, stop_on_signals

# what a run's analyses write once its last step is done (metrics.json, figures)
Finish = Callable[[RunFolder, ExperimentConfig], None]
# steps whose realised PV and load are evaluated together (a week of 30-min steps)
REALISED_BLOCK = 336


@dataclass
class Progress:
    k: int               # steps done
    steps: int           # steps of the run
    last_solve: float
    path: str
    elapsed: float       # s since this process started stepping, at step k0
    k0: int = 0          # the step it started from (a resumed run's checkpoint)

    def eta(self) -> float | None:
        """Seconds left at this process's own rate (None before its first step)."""
        done = self.k - self.k0
        return self.elapsed / done * (self.steps - self.k) if done > 0 else None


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
    name: str  # the configuration's name
    data: MicrogridData
    forecaster: Forecaster
    mpc: Controller
    plant: PlantFactory
    grid: np.ndarray
    configuration: Configuration
    scenarios: int  # the forecast draws a "scenarios" configuration plans with


@dataclass
class ControllerSetup:
    """What a configuration's controller needs beside its plant: the data, the
    forecaster, the controller, its declaration and its scenario count."""

    data: MicrogridData
    forecaster: Forecaster
    mpc: Controller
    configuration: Configuration
    scenarios: int


def prepare_controller(cfg: ExperimentConfig, configuration: str | None) -> ControllerSetup:
    """Build the data, forecasts and controller of ``configuration``, checking the
    request (the closed loop's and a served run's alike)."""
    known = configurations()
    if configuration not in known:
        raise RunFolderError(f"--configuration must be one of {', '.join(known)}, got "
                             f"{configuration!r}")
    mg = cfg.microgrid
    data = open_data(cfg.data)
    forecaster = Forecaster(data, mg, hours=cfg.run.hours, settings=cfg.forecast)
    data.pv_available(np.array([0.0, cfg.steps * mg.interval_s]))  # the plant's window
    return ControllerSetup(data, forecaster, controller_of(cfg, configuration),
                           known[configuration], scenarios_of(cfg, configuration))


def prepare(cfg: ExperimentConfig, configuration: str | None,
            plant: PlantFactory | None = None) -> Setup:
    """Build data, forecasts, MPC and plant (``plant``, by default the FMU of the
    configuration's topology): every check of the request happens here."""
    c = prepare_controller(cfg, configuration)
    plant = plant if plant is not None else FMUFactory(build_fmu(topology=cfg.topology))
    return Setup(cfg, configuration, c.data, c.forecaster, c.mpc, plant,
                 comm_grid(cfg.run, cfg.microgrid.interval_s), c.configuration, c.scenarios)


def _settings(cfg: ExperimentConfig, name: str):
    """(the controller type of the configuration ``name``, its section's settings)."""
    t = registry().type_of(name)
    return t, (cfg.section(t.section.name) if t.section is not None else None)


def controller_of(cfg: ExperimentConfig, name: str) -> Controller:
    """The controller of the configuration ``name`` (controller.registry), built by
    its own declaration from the microgrid, the solver settings and its section."""
    t, settings = _settings(cfg, name)
    why = t.refuses(cfg.topology)
    if why:
        raise RunFolderError(f"--configuration {name}: {why}")
    try:
        return t.build(Context(registry().configuration(name), cfg.microgrid, cfg.topology,
                               cfg.solver, settings))
    except RegistryError as exc:
        raise RunFolderError(str(exc)) from None


def scenarios_of(cfg: ExperimentConfig, name: str) -> int:
    """How many forecast draws the configuration ``name`` plans with (0 unless its
    forecast is ``scenarios``)."""
    t, settings = _settings(cfg, name)
    if registry().configuration(name).forecast != "scenarios":
        return 0
    return int(t.scenarios(settings))


def forecast_of(forecaster: Forecaster, k: int, conf: Configuration, K: int
                ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """(what the controller's solve takes, the bounds steps.csv records) at step k:
    the configuration's bounds (:meth:`Forecaster.bounds`), or for a ``scenarios``
    configuration the first K scenarios and their envelope as the bounds."""
    if conf.forecast != "scenarios":
        b = forecaster.bounds(k, conf.forecast)
        return b, b
    pv, load = (a[:K] for a in forecaster.scenarios(k))
    return {"w_PV": pv, "w_L": load}, {"w_PV_low": pv.min(axis=0), "w_PV_high": pv.max(axis=0),
                                       "w_L_low": load.min(axis=0),
                                       "w_L_high": load.max(axis=0)}


def run(cfg: ExperimentConfig | None, configuration: str | None, out: str | Path,
        resume: bool = False, restart: bool = False,
        progress: Callable[[Progress], None] | None = None, hours: float | None = None,
        reuse_complete: bool = False, finish: Finish | None = None,
        plant: PlantFactory | None = None) -> RunFolder:
    """Run one closed-loop co-simulation into the folder ``out``.

    A new run needs ``configuration`` (a name of :func:`cosim.config.configurations`:
    ``adaptive``, ``fixed``, ``rule``, ...); ``cfg`` defaults to the paper's study and ``hours``
    overrides ``[run] hours``. With ``resume`` the run continues with the
    settings and configuration it started with: a ``cfg`` or ``configuration`` given must
    equal them (except hours: more hours extend the run, also a complete one).
    ``restart`` discards an incomplete run of ours in ``out`` and starts again.
    ``reuse_complete`` returns a complete run for the same request untouched
    (:mod:`cosim.engine.policy` decides all of these).

    ``finish(folder, cfg)`` writes what the run's analyses make of its tables
    (metrics.json, the figure: :func:`cosim.studies.closed_loop.run` passes it)
    after the last step and before the run is marked complete, so a complete
    run always has them.

    ``plant`` makes the plant instances (:class:`plant.protocol.PlantFactory`);
    by default the FMU built for the configuration's topology. A run resumes only
    on the plant it started with (its identity is in run.json).
    """
    t_start = time.perf_counter()
    folder = RunFolder(out)
    folder.check_ours()
    setup = None
    if not resume:
        cfg = (cfg or ExperimentConfig()).with_hours(hours)
        setup = prepare(cfg, configuration, plant)
    with stop_on_signals() as stop, folder.locked():
        st = folder.status()
        if reuse_complete and policy.reusable(folder, st, cfg, configuration, resume, plant):
            return folder
        if resume:
            cfg, configuration = policy.resumed(folder, st, cfg, configuration, hours, plant)
            setup = prepare(cfg, configuration, plant)
        verified = policy.begin(folder, st, cfg, configuration, setup.plant, resume, restart,
                                data=setup.data.summary())
        return _loop(folder, setup, verified, progress, t_start, stop, finish)


def _loop(folder: RunFolder, setup: Setup, verified, progress, t_start: float,
          stop: Stop, finish: Finish | None) -> RunFolder:
    """The MPC steps from the checkpoint (or 0) to the end; ``t_start`` is when the
    request arrived, so the set-up time includes data, forecasts, MPC and FMU."""
    cfg, mpc, data, forecaster, grid = (setup.cfg, setup.mpc, setup.data, setup.forecaster,
                                        setup.grid)
    mg = cfg.microgrid
    K, J, L = cfg.steps, mg.J, mg.interval_s
    conf = setup.configuration
    plant: Plant | None = None
    k0 = k = 0
    topo = cfg.topology
    schema = RunSchema.of(topo)
    fcs, bats = schema.switched, schema.storage
    # every FC starts in its delta_0 (the paper's [microgrid] delta_F_0)
    delta_prev = topo.delta0()
    columns = schema.step_columns(J)
    timing = dict.fromkeys(("forecast", "mpc", "fmu", "io"), 0.0)
    clock = time.perf_counter
    t_run = clock()
    try:
        if verified is not None:
            meta, fmu_state, mpc_state = verified
            k0, delta_prev = int(meta["k_done"]), meta["delta_prev"]
            mpc.restore_plan(mpc_state)
            # any valid start: the saved state replaces it
            plant = setup.plant.open(cfg.plant_parameters(),
                                     {**{f"delta_{f}": True for f in fcs}, "w_L": 0.5,
                                      f"u_{bats[0]}": 0.5})
            plant.deserialize(fmu_state, meta["fmu_time"])
        t_setup = clock() - t_start
        k = k0
        for k in range(k0, K):
            stop.check()  # between steps: a step is written whole or not at all
            if (k - k0) % REALISED_BLOCK == 0:
                # the communication points of the next block of steps and the realised
                # PV and load at them, in one evaluation (elementwise, so each step's
                # values are those of its own; a block bounds the memory of long runs)
                block = np.arange(k, min(k + REALISED_BLOCK, K))[:, None] * L + grid
                w_pv_block = data.pv_available(block.ravel()).reshape(block.shape)
                w_l_block = data.load(block.ravel()).reshape(block.shape)
            x_k = (dict(zip(bats, plant.get_vector(schema.soc), strict=True))
                   if plant is not None else topo.x0())
            state = measured_state(schema, plant, topo)
            c0 = clock()
            f, b = forecast_of(forecaster, k, conf, setup.scenarios)
            c1 = clock()
            d = mpc.solve(x0={n: float(v) for n, v in x_k.items()},
                          delta_prev={n: int(v) for n, v in delta_prev.items()}, **state, **f)
            c2 = clock()
            timing["forecast"] += c1 - c0
            timing["mpc"] += c2 - c1
            i = (k - k0) % REALISED_BLOCK
            times, w_pv, w_l = block[i], w_pv_block[i], w_l_block[i]
            inputs = d.inputs()
            if plant is None:
                plant = setup.plant.open(cfg.plant_parameters(),
                                         {**inputs, "w_PV": w_pv[0], "w_L": w_l[0]})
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
                                        mg.dT, schema, state), columns)
            delta_prev = dict(d.delta)
            folder.save_checkpoint(k + 1, plant.serialize(), plant.time, mpc.plan_state(),
                                   {"delta_prev": delta_prev})
            folder.set_status(steps_done=k + 1, last_solve_s=round(d.solve_time, 4),
                              last_path=d.path)
            timing["io"] += clock() - c3
            if progress:
                progress(Progress(k + 1, K, d.solve_time, d.path, time.perf_counter() - t_run,
                                  k0))
        stop.check()
        c4 = clock()
        if finish is not None:
            finish(folder, cfg)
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


def measured_state(schema: RunSchema, plant: Plant | None, topology) -> dict[str, dict]:
    """Every role state but the SoC that the controller is given, by its keyword and
    unit (``on_time`` of a diesel set, h): read off the plant, or before the plant
    is opened (step 0) the topology's initial values."""
    out: dict[str, dict] = {}
    if not schema.states:
        return out
    values = (plant.get_vector(tuple(src for _, src, *_ in schema.states)) if plant is not None
              else None)
    for n, (_, _, keyword, unit, scale) in enumerate(schema.states):
        if values is not None:
            v = float(values[n]) * scale
        else:
            v = float(next(getattr(u, r.state.initial) for r in topology.roles
                           if r.state.keyword == keyword for u in topology.having(r)
                           if u.name == unit))
        out.setdefault(keyword, {})[unit] = v
    return out


def step_row(k: int, x_k: dict, delta_prev: dict, d, b: dict, real: dict, J: int,
             dT: float, schema: RunSchema, state: dict | None = None) -> dict:
    """One row of ``steps.csv`` (columns: ``schema.step_columns(J)``); ``state``:
    :func:`measured_state`."""
    tr = d.trajectories
    state = state or {}
    row = dict(k=k, time_h=k * dT,
               **{c: float(x_k[n]) for c, n in zip(schema.measured, schema.storage,
                                                    strict=True)},
               **{c: int(delta_prev[n]) for c, n in zip(schema.previous, schema.switched,
                                                        strict=True)},
               **{c: state[kw][unit] for c, _, kw, unit, _ in schema.states},
               **d.inputs(), objective=d.objective, gap=d.gap, solve_time=d.solve_time,
               path=d.path, tie_break=d.tie_break, status=d.status,
               relaxation=max(d.relaxation.values()) if d.relaxation else 0.0,
               w_PV_real=float(real["w_PV"][0]), w_L_real=float(real["w_L"][0]))
    for key in BOUND_KEYS:
        for j in range(J):
            row[f"{key}_{j}"] = float(b[key][j])
    for s in ("high", "low"):
        for n in (*(f"p_{u}" for u in schema.units), "p_PV", "mu"):
            v = tr.get(f"{n}_{s}")
            row[f"pred_{n}_{s}"] = float(v[0]) if v is not None else np.nan
        for col, bat in zip(schema.soc, schema.storage, strict=True):
            v = tr.get(f"x_{bat}_{s}")
            row[f"pred_{col}_{s}"] = float(v[1]) if v is not None else np.nan
    row["message"] = d.message.replace("\n", " ").replace("\r", " ")[:300]
    return row
