"""What is measured in a replayed window (the package docstring defines each
measure), how two plants' replays are compared, and a run's table of them."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from plant import FMUFactory, PlantError, PlantFactory
from plant.build import build_fmu

from ...analyses.metrics import TOL, fc_startup, limit_violations
from ...analyses.validate import settling, steady_frame
from ...config import ExperimentConfig
from ...engine.cluster import map_cases
from ...engine.folders import RunFolder
from ...engine.schema import RunSchema
from .replay import PLANTS, replay
from .windows import Window, ZoomSettings, windows

MEASURES = ("unit_mu_peak", "unit_mu_swing", "spread", "mu_peak", "mu_dev", "mu_swing",
            "outside_band", "pcc_mu_peak", "pcc_mu_swing", "excess", "settling")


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
