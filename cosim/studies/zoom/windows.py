"""Which updates of a saved run to replay, and what each replay starts from:
the settings, the fine grid of communication points and one window per update."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from plant.generate import check_buildable
from plant.models import MODELS

from ...analyses.metrics import TRANSIENT_S
from ...config import ExperimentConfig
from ...engine.schema import RunSchema, interval_hours
from ...errors import RunFolderError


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
        for m in MODELS:  # the zoom replays through every plant model
            try:
                check_buildable(cfg.topology, m.dynamics())
            except ValueError as exc:
                raise RunFolderError(f"the run cannot be zoomed: the {m.name} plant of its "
                                     f"microgrid cannot be built: {exc}") from None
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
