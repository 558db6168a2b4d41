"""Is the phasor plant right in the seconds after an update? A saved run's updates
replayed through both plants.

The phasor plant (``DroopMicrogrid``) integrates the droop law (7a)-(7b) on a
quasi-static network; the detailed plant (``DroopMicrogridEMT``) has each
inverter's LC filter and inner loops, the Q-V droop, RL lines, a PCC capacitor
and a grid-following PV unit with its PLL. Both are generated from the run's
topology. For each chosen interval k >= 1 of a saved run (every update by
default) both plants run ``SETTLE_S`` on the inputs applied before the update
(step k-1's setpoints, gains and FC bits, the PV and load of the run's last
sample before it), so that they are in its steady state, limiters included,
with each battery arriving at the state of charge the MPC measured at step k.
Then step k's decision is applied and both are stepped through the first
``window`` seconds on the run's communication points (refined, ``FINE``), fed
the run's realised PV and load. The replays are tables of the run's own format,
so the run's metric definitions apply to them unchanged.

The steady state a plant is measured against is that of eq. (8)-(9) for the
decision and the realised inputs, its load increased by what the network loses
(:func:`network_loss`; nothing in the phasor plant, about 1.7 % of a unit's
power at 1 pu in the detailed one), and mu_sync is the synchronized motion along
the ramped references (``[plant] T_ramp``). Per interval and plant:

- ``unit_mu_peak``, ``unit_mu_swing``, ``spread``: the connected units' own droop
  frequencies mu_i = -d theta_i/dt (defined alike in both plants): max |mu_i|,
  max |mu_i - mu_sync|, and the largest spread max_i mu_i - min_i mu_i (zero
  in synchronized motion);
- ``mu_peak``, ``mu_dev``, ``mu_swing``, ``outside_band``: the PCC frequency, the
  phasor plant's ``mu`` and the detailed plant's as its PLL measures it
  (``mu_pll``): max |mu|, max |mu - mu_ss|, max |mu - mu_sync|, and the time
  with |mu| above the band (s);
- ``pcc_mu_peak``, ``pcc_mu_swing``: the same of ``mu``, which in the detailed
  plant is the PCC voltage's instantaneous angle rate (a step of the load kicks
  it for a few milliseconds);
- ``excess``: the largest excess over a limit (pu, or pu h for a state of
  charge), as the run's metrics count it (an FC start-up is not below p_min),
  and ``excess_at``, which;
- ``settling``: the settling time of :func:`cosim.analyses.validate.settling`
  within the window (the window's length if a unit has not settled);
- ``error_<plant>``: why the replay failed, if it did (the row has no measures
  of that plant then).

Per interval: ``fc_switch`` (an FC switched on or off), ``limited_start`` (a
limiter, the SoC band or shedding held a unit at the update: a held unit's
frequency then depends on its limiter's history, not on the inputs, so the
replay's start can differ from the run's). Between the plants: ``dp_max`` (max
over units and samples of |p_phasor - p_detailed|, pu) with ``dp_unit`` and
``dp_t`` (s after the update), ``dp_end`` at the window's end, and ``dmu_max``,
``dmu_t`` of the PCC frequency. ``replay_dp`` and ``replay_dmu`` are the phasor
replay's largest differences from the saved run on the run's own points (when
replayed with the run's T_ramp): how close the start is to the state the run
had.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from plant import FMUFactory, PlantError, PlantFactory
from plant.build import build_fmu
from plant.models import DEFAULT, named

from ..analyses.metrics import TOL, TRANSIENT_S, fc_startup, limit_violations
from ..analyses.plots import STYLE, save, subscript, unit_colours
from ..analyses.validate import runs_in, settling, steady_frame
from ..config import ExperimentConfig
from ..engine.cluster import check_workers, map_cases
from ..engine.folders import RunFolder, new_output_folder
from ..engine.schema import RunSchema, interval_hours
from ..errors import RunFolderError

# the plant the runs use and the one that checks it (plant.models), by name: the
# zoom's columns are <measure>_phasor and <measure>_detailed
PLANTS = {m.name: m.folder for m in (DEFAULT, named("detailed"))}
MEASURES = ("unit_mu_peak", "unit_mu_swing", "spread", "mu_peak", "mu_dev", "mu_swing",
            "outside_band", "pcc_mu_peak", "pcc_mu_swing", "excess", "settling")


@dataclass(frozen=True)
class ZoomSettings:
    """What to replay: ``intervals`` (None: every update of the run), the first
    ``window`` seconds after each, with the ramp time ``T_ramp`` (None: the run's)."""

    intervals: tuple[int, ...] | None = None
    window: float = TRANSIENT_S
    T_ramp: float | None = None

    def check(self, cfg: ExperimentConfig, steps: int) -> tuple[int, ...]:
        """The intervals to replay, after every check of the settings against the
        run (one line naming the option and its allowed range)."""
        L = cfg.microgrid.interval_s
        if not (isinstance(self.window, int | float) and 0.0 < self.window <= L):
            raise RunFolderError(f"--window = {self.window!r} must lie in (0, {L:g}] s "
                                 "(the run's MPC interval)")
        if self.T_ramp is not None and not (
                isinstance(self.T_ramp, int | float) and 0.0 <= self.T_ramp <= L):
            raise RunFolderError(f"--T-ramp = {self.T_ramp!r} must lie in [0, {L:g}] s "
                                 "(the run's MPC interval)")
        if steps < 2:
            raise RunFolderError(f"the run has {steps} completed interval(s): an update "
                                 "needs at least 2")
        if self.intervals is None:
            return tuple(range(1, steps))
        for k in self.intervals:
            if not 1 <= k < steps:
                raise RunFolderError(f"--intervals: {k} is not an update of the run; its "
                                     f"updates are 1..{steps - 1} (0 is its start)")
        return tuple(sorted(set(self.intervals)))


def parse_intervals(text: str) -> tuple[int, ...]:
    """``"1,5-8,20"`` -> (1, 5, 6, 7, 8, 20); one line naming the option if not."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        lo, dash, hi = part.partition("-")
        try:
            a = int(lo)
            b = int(hi) if dash else a
        except ValueError:
            raise RunFolderError(f"--intervals = {text!r}: {part!r} is not an interval "
                                 "number or a range a-b (e.g. 1,5-8,20)") from None
        if b < a:
            raise RunFolderError(f"--intervals = {text!r}: the range {part!r} is empty")
        out.extend(range(a, b + 1))
    return tuple(out)


# The replays' communication points after an update, finer than a run's, so that
# the peaks of the inner loops' and the PLL's transients (milliseconds to tens of
# them) are sampled, and the droop's swing (seconds) as a run samples it: every
# FINE[i][1] seconds until FINE[i][0] s after the update, the run's own points
# always among them. Each point costs the detailed plant at least one solver step.
FINE = ((0.2, 1e-3), (2.0, 1e-2), (math.inf, 0.1))


def fine_times(run_times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The replay's points from the update ``run_times[0]`` on, and for each the
    run step it lies in (index into ``run_times[1:]``, whose inputs it holds)."""
    t0, pieces, owner = run_times[0], [run_times[:1]], [np.array([-1])]
    for i, (a, b) in enumerate(zip(run_times[:-1], run_times[1:], strict=True)):
        dt = next(d for end, d in FINE if a - t0 < end - 1e-9)
        n = max(int(np.ceil((b - a) / dt - 1e-9)), 1)
        pieces.append(a + (b - a) * np.arange(1, n + 1) / n)
        owner.append(np.full(n, i))
    return np.concatenate(pieces), np.concatenate(owner)


@dataclass(frozen=True)
class Window:
    """One update's replay inputs, read from the saved run."""

    k: int
    times: np.ndarray     # s: the update's time, then the replay's points (FINE)
    before: dict          # the inputs applied before the update, with w_PV and w_L
    after: dict           # the decision of step k
    w_PV: np.ndarray      # the run's realised inputs held over each step
    w_L: np.ndarray
    x_0: dict             # the batteries' state of charge at the start (pu h; SETTLE_S)
    run: pd.DataFrame     # the run's own rows of the window
    on_run: np.ndarray    # which of times[1:] are the run's points (its rows, in order)
    limited: bool         # a limiter, the SoC band or shedding held a unit at the update


# How long both plants run on the inputs before the update, before it: a plant's
# start is the droop law's steady state with its limiters relaxed, which is not
# the steady state where a limiter or the SoC band holds a unit; the limiters'
# integrators (k_lim = 0.5 1/s) settle within it.
SETTLE_S = 120.0


def settle_start(x: float, p: float, battery) -> float:
    """The state of charge to start a battery with SETTLE_S before the update so
    that it reaches the run's ``x`` there at the run's power ``p`` (held over the
    settling; kept within the battery's bounds)."""
    return min(max(x + p * SETTLE_S / 3600.0, battery.x_min), battery.x_max)


def windows(steps: pd.DataFrame, plant: pd.DataFrame, topology, intervals: tuple[int, ...],
            window: float) -> list[Window]:
    """The replay inputs of ``intervals`` (see the module docstring)."""
    schema = RunSchema.of(topology)
    storage = topology.storage
    L = interval_hours(plant) * 3600.0
    s = steps.set_index("k")
    applied = schema.applied
    out = []
    for k in intervals:
        last = plant[plant["k"] == k - 1].iloc[-1]
        rows = plant[(plant["k"] == k) & (plant["t"] - L * k <= window + 1e-9)]
        before = {n: float(s.at[k - 1, n]) for n in applied}
        before.update(w_PV=float(last["w_PV"]), w_L=float(last["w_L"]))
        times, owner = fine_times(np.concatenate([[L * k], rows["t"].to_numpy()]))
        owner = owner[1:]
        on_run = np.r_[owner[1:] != owner[:-1], True]  # each run step's last point
        out.append(Window(
            k=k, times=times, before=before, after={n: float(s.at[k, n]) for n in applied},
            w_PV=rows["w_PV"].to_numpy()[owner], w_L=rows["w_L"].to_numpy()[owner],
            x_0={b: settle_start(float(s.at[k, f"x_measured_{b}"]), float(last[f"p_{b}"]),
                                 unit) for b, unit in zip(schema.storage, storage, strict=True)},
            run=rows.reset_index(drop=True), on_run=on_run,
            limited=bool(any(last[c] > 0.5 for c in schema.flags))))
    return out


def replay(plant: PlantFactory, w: Window, parameters: dict, schema: RunSchema
           ) -> tuple[pd.DataFrame, dict[str, np.ndarray]]:
    """One window through one plant: a table in the run's plant format whose first
    row is the start (interval k-1's inputs, at the update's time), and per row
    the power the network loses (``loss``, pu; :func:`network_loss`, zero in the
    phasor plant) and, where the plant has a PLL, its frequency (``mu_pll``)."""
    params = {**parameters, **{f"x_0_{b}": x for b, x in w.x_0.items()}}
    t_update = float(w.times[0])
    p = plant.open(params, w.before, start_time=t_update - SETTLE_S,
                   instance_name=f"zoom{w.k}")
    try:
        detailed = all(n in p.outputs for n in DETAILED_OUTPUTS)
        record = (*schema.record, *(DETAILED_OUTPUTS if detailed else ()))
        p.step_to(t_update)
        start = p.get_vector(record)
        start_flags = p.get_flags(schema.flags)
        p.set(**w.after)
        rows, flags = p.sweep(w.times, {"w_PV": w.w_PV, "w_L": w.w_L}, record, schema.flags)
    finally:
        p.close()
    n = len(w.times) - 1
    rec = np.vstack([start, rows])
    table = {"t": w.times, "k": np.r_[w.k - 1, np.full(n, w.k)],
             "w_PV": np.r_[w.before["w_PV"], w.w_PV], "w_L": np.r_[w.before["w_L"], w.w_L]}
    table.update({name: rec[:, j] for j, name in enumerate(record)})
    table.update({name: np.r_[w.before[name], np.full(n, w.after[name])]
                  for name in schema.applied})
    fl = np.vstack([start_flags, flags])
    table.update({name: fl[:, j] for j, name in enumerate(schema.flags)})
    extra = {"loss": network_loss(w.times, table, schema) if detailed else np.zeros(n + 1)}
    if detailed:
        extra["mu_pll"] = table["mu_pll"]
    return pd.DataFrame(table, columns=list(schema.plant_columns)), extra


DETAILED_OUTPUTS = ("E_loss", "p_load", "mu_pll")  # the detailed plant's, used here


def network_loss(times: np.ndarray, table: dict, schema: RunSchema) -> np.ndarray:
    """The power the detailed plant's lines and coupling inductors lose (pu) at each
    row: over each communication step the mean, from its loss energy ``E_loss``
    (pu h); at the start, where the network is in steady state, the balance of the
    units' and the PV unit's powers against the load's."""
    start = sum(table[f"p_{n}"][0] for n in schema.units) + table["p_PV"][0] \
        - table["p_load"][0]
    return np.r_[start, np.diff(table["E_loss"]) * 3600.0 / np.diff(times)]


def frequency(mu: np.ndarray, ss: pd.DataFrame, now: np.ndarray, dt: np.ndarray,
              mu_max: float) -> dict:
    """The frequency measures of the module docstring, of ``mu`` at the rows ``now``."""
    m = mu[now]
    return dict(mu_peak=float(np.max(np.abs(m))),
                mu_dev=float(np.max(np.abs(m - ss["mu"].to_numpy()[now]))),
                mu_swing=float(np.max(np.abs(m - ss["mu_sync"].to_numpy()[now]))),
                outside_band=float(np.sum(dt[np.abs(m) > mu_max])))


def measures(frame: pd.DataFrame, extra: dict[str, np.ndarray], steps: pd.DataFrame,
             cfg: ExperimentConfig, schema: RunSchema) -> dict:
    """The per-plant measures of the module docstring for one replay; the steady
    state shares the load and the network's loss. The detailed plant's frequency
    is its PLL's (``mu_pll``, what a meter sees); the instantaneous frequency of
    its PCC voltage, which steps of the load or the references kick for a few
    milliseconds, is given as ``pcc_<measure>``."""
    L = cfg.microgrid.interval_s
    ss = steady_frame(frame.assign(w_L=frame["w_L"] + extra["loss"]), steps, schema)
    now = (frame["k"] == frame["k"].iloc[-1]).to_numpy()
    t = frame["t"].to_numpy()[now] - frame["t"].iloc[0]
    e = {n: frame[f"p_{n}"].to_numpy()[now] - ss[f"p_{n}"].to_numpy()[now]
         for n in schema.units}
    d = {n: abs(ss[f"p_{n}"].to_numpy()[now][0] - ss[f"p_{n}"].iloc[0]) for n in schema.units}
    startup = fc_startup(frame, cfg)
    limits = limit_violations(frame[now], cfg, startup=startup[now])
    at, worst = max(limits.items(), key=lambda item: item[1]["max_excess"])
    dt = np.diff(np.r_[0.0, t])
    mu_max = cfg.microgrid.mu_max
    pcc = frequency(frame["mu"].to_numpy(), ss, now, dt, mu_max)
    out = frequency(meter(frame, extra), ss, now, dt, mu_max)
    # the units' own droop frequencies, d theta_i / dt, defined alike in both plants:
    # their largest excursion, their swing about the synchronized motion and their
    # spread (synchronized motion is one frequency for all)
    on = np.column_stack([frame[f"delta_{n}"].to_numpy()[now] > 0.5 if n in schema.switched
                          else np.ones(now.sum(), dtype=bool) for n in schema.units])
    mu_i = np.column_stack([frame[f"mu_{n}"].to_numpy()[now] for n in schema.units])
    sync = ss["mu_sync"].to_numpy()[now][:, None]
    out.update(
        unit_mu_peak=float(np.max(np.abs(mu_i), where=on, initial=0.0)),
        unit_mu_swing=float(np.max(np.abs(mu_i - sync), where=on, initial=0.0)),
        spread=float(np.max(np.max(mu_i, axis=1, where=on, initial=-np.inf)
                            - np.min(mu_i, axis=1, where=on, initial=np.inf))),
    )
    out.update(
        excess=worst["max_excess"] if worst["max_excess"] > TOL else 0.0,
        excess_at=at if worst["max_excess"] > TOL else "",
        settling=settling(t, e, d, horizon=L),
        **{f"pcc_{k}": v for k, v in pcc.items()},
    )
    return out


def meter(frame: pd.DataFrame, extra: dict[str, np.ndarray]) -> np.ndarray:
    """A replay's frequency as :func:`measures` reads it: the PLL's where there is one."""
    return extra.get("mu_pll", frame["mu"].to_numpy())


def compare(w: Window, replays: dict[str, tuple[pd.DataFrame, dict]], schema: RunSchema,
            as_run: bool = True) -> dict:
    """Where the two replays disagree, and (``as_run``: replayed with the run's own
    T_ramp) how far the phasor one is from the run."""
    (a, ea), (b, eb) = replays["phasor"], replays["detailed"]
    t = a["t"].to_numpy()[1:] - w.times[0]
    dp = {n: np.abs(a[f"p_{n}"].to_numpy() - b[f"p_{n}"].to_numpy())[1:] for n in schema.units}
    unit = max(dp, key=lambda n: dp[n].max())
    dmu = np.abs(meter(a, ea) - meter(b, eb))[1:]
    if as_run:
        replay_dp = max(float(np.max(np.abs(a[f"p_{n}"].to_numpy()[1:][w.on_run]
                                            - w.run[f"p_{n}"].to_numpy())))
                        for n in schema.units)
        replay_dmu = float(np.max(np.abs(a["mu"].to_numpy()[1:][w.on_run]
                                         - w.run["mu"].to_numpy())))
    else:  # replayed with another T_ramp than the run's: nothing to compare with
        replay_dp = replay_dmu = math.nan
    return dict(dp_max=float(dp[unit].max()), dp_end=max(float(v[-1]) for v in dp.values()),
                dp_unit=unit, dp_t=float(t[int(np.argmax(dp[unit]))]),
                dmu_max=float(dmu.max()), dmu_t=float(t[int(np.argmax(dmu))]),
                replay_dp=replay_dp, replay_dmu=replay_dmu)


def window_replays(w: Window, plants: dict[str, PlantFactory], parameters: dict,
                   steps: pd.DataFrame, cfg: ExperimentConfig
                   ) -> tuple[dict, dict[str, tuple[pd.DataFrame, dict]]]:
    """One update through every plant: its row of the table and the replays."""
    schema = RunSchema.of(cfg.topology)
    row: dict = dict(k=w.k, time_h=w.times[0] / 3600.0,
                     fc_switch=any(w.before[f"delta_{f}"] != w.after[f"delta_{f}"]
                                   for f in schema.switched),
                     limited_start=w.limited)
    replays = {}
    for name, plant in plants.items():
        # a plant that fails (loses synchronism, say) is a finding of the window,
        # recorded in its row, not the end of the replay
        try:
            replays[name] = replay(plant, w, parameters, schema)
            row[f"error_{name}"] = ""
        except PlantError as exc:
            row[f"error_{name}"] = " ".join(str(exc).split())[-300:]
            continue
        for key, value in measures(*replays[name], steps, cfg, schema).items():
            row[f"{key}_{name}"] = value
    if len(replays) == len(plants):
        row.update(compare(w, replays, schema,
                           as_run=parameters["T_ramp"] == cfg.plant.T_ramp))
    return row, replays


def window_row(*args) -> dict:
    """:func:`window_replays`' row only (what a worker sends back)."""
    return window_replays(*args)[0]


@dataclass(frozen=True)
class RunZoom:
    """One run's replayed updates: the table and what it takes to replay one again."""

    table: pd.DataFrame
    windows: dict[int, Window]
    plants: dict[str, PlantFactory]
    parameters: dict
    steps: pd.DataFrame
    cfg: ExperimentConfig

    def replays(self, k: int) -> dict[str, tuple[pd.DataFrame, dict]]:
        """Interval k's replays (:func:`replay`) by plant, computed again."""
        return window_replays(self.windows[k], self.plants, self.parameters, self.steps,
                              self.cfg)[1]


def zoom_run(folder: RunFolder, settings: ZoomSettings, workers: int = 1,
             plants: dict[str, PlantFactory] | None = None) -> RunZoom:
    """Every chosen update of one saved run through every plant (``plants`` by the
    names of :data:`PLANTS`, default each model's FMU for the run's topology), on
    ``workers`` processes (:func:`cosim.engine.cluster.map_cases`)."""
    steps = folder.read_steps()
    plant = folder.read_plant(len(steps))
    cfg = ExperimentConfig.from_run_folder(folder.path)
    intervals = settings.check(cfg, len(steps))
    parameters = cfg.plant_parameters()
    if settings.T_ramp is not None:
        parameters["T_ramp"] = float(settings.T_ramp)
    plants = plants or {name: FMUFactory(build_fmu(topology=cfg.topology, model=model))
                        for name, model in PLANTS.items()}
    ws = windows(steps, plant, cfg.topology, intervals, settings.window)
    rows = map_cases(window_row, [(w, plants, parameters, steps, cfg) for w in ws], workers)
    return RunZoom(pd.DataFrame(rows), {w.k: w for w in ws}, plants, parameters, steps, cfg)


def summarise(table: pd.DataFrame) -> dict:
    """Over the table's intervals, per measure: the maximum of each plant, and the
    largest and the median difference detailed - phasor of one interval."""
    out: dict = dict(intervals=int(len(table)), fc_switches=int(table["fc_switch"].sum()),
                     limited_starts=int(table["limited_start"].sum()),
                     failed={p: int((table[f"error_{p}"].fillna("") != "").sum())
                             for p in PLANTS})
    table = table.reindex(columns=list(dict.fromkeys([
        *table.columns, *(f"{m}_{p}" for m in MEASURES for p in PLANTS), *BETWEEN])))
    for m in MEASURES:
        a, b = table[f"{m}_phasor"], table[f"{m}_detailed"]
        out[m] = dict(phasor_max=_max(a), detailed_max=_max(b), diff_max=_max((b - a).abs()),
                      phasor_median=_median(a), detailed_median=_median(b),
                      diff_median=_median(b - a))
    for m in BETWEEN:
        out[m] = _max(table[m])
    out["dmu_worst_interval"] = (int(table.loc[table["dmu_max"].idxmax(), "k"])
                                 if table["dmu_max"].notna().any() else None)
    out["excess_intervals"] = {p: int((table[f"excess_{p}"] > 0).sum()) for p in PLANTS}
    out["band_intervals"] = {p: int((table[f"outside_band_{p}"] > 0).sum()) for p in PLANTS}
    return out


BETWEEN = ("dp_max", "dp_end", "dmu_max", "replay_dp", "replay_dmu")


def _max(values: pd.Series) -> float | None:
    return float(values.max()) if values.notna().any() else None


def _median(values: pd.Series) -> float | None:
    return float(values.median()) if values.notna().any() else None


def clean(table: pd.DataFrame) -> pd.DataFrame:
    """The intervals whose update is a setpoint and gain change alone: no FC switch,
    and no limiter, SoC band or shedding holding a unit at the update (where the
    frequency of a held unit depends on its limiter's history, not on the inputs)."""
    return table[~table["fc_switch"] & ~table["limited_start"]]


LABELS = (("the units' droop frequencies μ_i: max \\|μ_i\\| (rad/s)", "unit_mu_peak", "{:.3g}"),
          ("… max \\|μ_i − μ_sync\\| (rad/s)", "unit_mu_swing", "{:.3g}"),
          ("… max spread max_i μ_i − min_i μ_i (rad/s)", "spread", "{:.3g}"),
          ("PCC frequency (detailed: its PLL's): max \\|μ\\| (rad/s)", "mu_peak", "{:.3g}"),
          ("… max \\|μ − μ_ss\\| (rad/s)", "mu_dev", "{:.3g}"),
          ("… max \\|μ − μ_sync\\| (rad/s)", "mu_swing", "{:.3g}"),
          ("… time outside the band (s)", "outside_band", "{:.3g}"),
          ("PCC voltage's instantaneous frequency: max \\|μ\\| (rad/s)", "pcc_mu_peak",
           "{:.3g}"),
          ("… max \\|μ − μ_sync\\| (rad/s)", "pcc_mu_swing", "{:.3g}"),
          ("peak limit excess (pu)", "excess", "{:.3g}"),
          ("settling time, worst interval (s)", "settling", "{:.3g}"),
          ("settling time, median interval (s)", "settling", "{:.3g}", "median"))


# the table's labels that hold maths, as the manual typesets them (docs/results/
# detailed.md; \lvert, \rvert: a bar would end the table's cell); the CLI and zoom.md
# keep the plain labels, which read in a terminal
MANUAL = {
    "the units' droop frequencies μ_i: max \\|μ_i\\| (rad/s)":
        r"the units' droop frequencies \(\mu_i\): max \(\lvert \mu_i \rvert\) (rad/s)",
    "… max \\|μ_i − μ_sync\\| (rad/s)": r"… max \(\lvert \mu_i - \mu_{sync} \rvert\) (rad/s)",
    "… max spread max_i μ_i − min_i μ_i (rad/s)":
        r"… max spread \(\max_i \mu_i - \min_i \mu_i\) (rad/s)",
    "max \\|μ\\| (rad/s)": r"max \(\lvert \mu \rvert\) (rad/s)",
    "… max \\|μ − μ_ss\\| (rad/s)": r"… max \(\lvert \mu - \mu_{ss} \rvert\) (rad/s)",
    "… max \\|μ − μ_sync\\| (rad/s)": r"… max \(\lvert \mu - \mu_{sync} \rvert\) (rad/s)",
    "max \\|p_phasor − p_detailed\\|": r"max \(\lvert p_{phasor} - p_{detailed} \rvert\)",
    "max \\|μ_phasor − μ_detailed\\|": r"max \(\lvert \mu_{phasor} - \mu_{detailed} \rvert\)",
    "max \\|Δp\\| (pu) / \\|Δμ\\| (rad/s)":
        r"max \(\lvert \Delta p \rvert\) (pu) / \(\lvert \Delta \mu \rvert\) (rad/s)",
}


def for_manual(table: str) -> str:
    """:func:`table_markdown`'s text with its maths typeset for the manual."""
    for plain, maths in MANUAL.items():
        table = table.replace(plain, maths)
    return table


def _g(value, fmt: str = "{:.3g}") -> str:
    return "–" if value is None else fmt.format(value)


def table_markdown(summaries: dict[str, dict], window: float) -> str:
    """The summary table, one column per summary (a run's intervals, or a subset):
    each plant's worst interval and the largest difference of one interval."""
    cols = list(summaries.values())

    def row(label: str, cell) -> str:
        return f"| {label} | " + " | ".join(cell(s) for s in cols) + " |"

    lines = [f"The first {window:g} s after each update. Cells: phasor / detailed, the "
             "worst (or median) interval of each; after the semicolon the largest "
             "difference of one interval.", "",
             "| | " + " | ".join(summaries) + " |", "|---|" + "---|" * len(cols),
             row("updates (FC switches / limited at the update)",
                 lambda s: f"{s['intervals']} ({s['fc_switches']} / {s['limited_starts']})"),
             row("replays that failed, phasor / detailed (the CSV's error columns)",
                 lambda s: f"{s['failed']['phasor']} / {s['failed']['detailed']}")]
    for label, key, fmt, *stat in LABELS:
        of = stat[0] if stat else "max"  # each plant's worst or median interval
        lines.append(row(label, lambda s, key=key, fmt=fmt, of=of: (
            f"{_g(s[key][f'phasor_{of}'], fmt)} / {_g(s[key][f'detailed_{of}'], fmt)}; "
            f"{_g(s[key]['diff_max'], fmt)}")))
    lines += [
        row("intervals with a limit excess, phasor / detailed",
            lambda s: f"{s['excess_intervals']['phasor']} / {s['excess_intervals']['detailed']}"),
        row("intervals outside the band, phasor / detailed",
            lambda s: f"{s['band_intervals']['phasor']} / {s['band_intervals']['detailed']}"),
        row("max \\|p_phasor − p_detailed\\|, at any time / at the window's end (pu)",
            lambda s: f"{_g(s['dp_max'])} / {_g(s['dp_end'])}"),
        row("max \\|μ_phasor − μ_detailed\\| (rad/s), at interval",
            lambda s: f"{_g(s['dmu_max'])}, k = {s['dmu_worst_interval']}"),
        row("phasor replay against the saved run, max \\|Δp\\| (pu) / \\|Δμ\\| (rad/s)",
            lambda s: f"{_g(s['replay_dp'], '{:.2g}')} / {_g(s['replay_dmu'], '{:.2g}')}")]
    return "\n".join(lines) + "\n"


def plot_zoom(replays: dict[str, tuple[pd.DataFrame, dict]], k: int, topology, title: str,
              out: Path) -> list[Path]:
    """Frequency and power of both plants through one window (log time, so that the
    milliseconds after the update and the minute are both in view)."""
    schema = RunSchema.of(topology)
    colour = unit_colours(topology)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 1, figsize=(3.5, 3.2), sharex=True)
        for name, ls in (("phasor", "--"), ("detailed", "-")):
            f, extra = replays[name]
            t = (f["t"] - f["t"].iloc[0]).to_numpy()[1:]
            if "mu_pll" in extra:
                axes[0].plot(t, f["mu"].to_numpy()[1:], color="0.6", lw=0.5,
                             label=f"{name}, PCC voltage (clipped)")
            axes[0].plot(t, meter(f, extra)[1:], color="k", ls=ls, lw=0.8,
                         label=f"{name}, PLL" if "mu_pll" in extra else name)
            for n in schema.units:
                axes[1].plot(t, f[f"p_{n}"].to_numpy()[1:], color=colour[n], ls=ls, lw=0.8,
                             label=f"$p{subscript(n)}$ {name}")
        # the PCC voltage's angle rate spikes far beyond the rest for milliseconds:
        # the axis shows the plants' frequencies, the spikes leave it
        shown = np.concatenate([meter(*replays[n])[1:] for n in ("phasor", "detailed")])
        lo, hi = shown.min(), shown.max()
        pad = 0.15 * max(hi - lo, 1e-3)
        axes[0].set_ylim(lo - pad, hi + pad)
        axes[0].set_ylabel("μ (rad/s)")
        axes[1].set_ylabel("power (pu)")
        axes[1].set_xscale("log")
        axes[1].set_xlabel("time after the MPC update (s)")
        axes[0].set_title(f"{title}, interval k = {k}")
        axes[0].legend(fontsize=5)
        axes[1].legend(ncol=2, fontsize=5)
        fig.align_ylabels(axes)
        fig.tight_layout()
    return save(fig, out)


def zoom(run: Path, out: Path, settings: ZoomSettings = ZoomSettings(),
         workers: int | None = None) -> str:
    """Replay a saved run's (or study's) updates through both plants; write the
    tables and figures of the intervals where they disagree most (of all, and of
    those without an FC switch or a limit at the update) into ``out``."""
    check_workers(workers)
    folders, _ = runs_in(Path(run))
    for f in folders.values():  # every check before anything is computed or written
        steps = len(f.read_steps())
        settings.check(ExperimentConfig.from_run_folder(f.path), steps)
    out = new_output_folder(out, "zoom")
    summaries, ramps, files = {}, {}, []  # summaries by column of zoom.md
    for g, f in folders.items():
        z = zoom_run(f, settings, workers or os.cpu_count() or 1)
        ramps[g] = z.parameters["T_ramp"]
        whole, unflagged = summarise(z.table), summarise(clean(z.table))
        summaries[f"{g} (T_ramp {z.parameters['T_ramp']:g} s)"] = whole
        summaries[f"{g}, without FC switch or limit at the update"] = unflagged
        z.table.to_csv(out / f"zoom_{g}.csv", index=False)
        files.append(out / f"zoom_{g}.csv")
        # the update where the plants differ most, and the same among the updates
        # without an FC switch or a limit at the update
        for name, summary in ((f"zoom_{g}", whole), (f"zoom_{g}_clean", unflagged)):
            k = summary["dmu_worst_interval"]
            if k is not None:
                files += plot_zoom(z.replays(k), k, z.cfg.topology, g, out / name)
    text = table_markdown(summaries, settings.window)
    (out / "zoom.json").write_text(json.dumps(dict(
        run=str(Path(run).resolve()), window_s=settings.window, T_ramp_s=ramps,
        summary=summaries), indent=1, default=_plain))
    (out / "zoom.md").write_text(text)
    return text + f"\nwritten: {out / 'zoom.md'}, zoom.json, " + ", ".join(
        p.name for p in files)


def _plain(value):
    if isinstance(value, np.integer | np.floating):
        return value.item()
    if isinstance(value, float) and math.isnan(value):
        return None
    raise TypeError(type(value))
