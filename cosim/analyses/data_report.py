"""``droopmpc data``: what the plant and the forecasts will be fed, before a run.

For each series (PV availability and load, shipped or the user's file): where it
comes from, its span, step and time zone, the samples filled across gaps, its
annual energy, peak and mean in pu; for the load also the share of hours whose
mean exceeds what the grid-forming units can deliver together (every FC at its
``p_max`` and every battery discharging at its ``p_max``: those hours need PV).
It checks the run's window (with the forecasts' training days before it and the
horizon after it) as a run would, and draws the week from the run's start.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from sitedata.data import MicrogridData, Signal, interpolant_integral, seconds
from sitedata.forecast import window

from ..config import ExperimentConfig, open_data
from ..errors import UserError
from .plots import COLOURS, STYLE, save_as

HOURS_PER_YEAR = 8760.0
WEEK_H = 168.0


def _stats(sig: Signal, gain) -> dict[str, float]:
    """Energy per year, peak and mean in pu of a signal over its whole span, and
    its hourly means (from the exact integral of the interpolant)."""
    y = gain(sig.y)
    span = sig.t[-1] - sig.t[0]
    total = interpolant_integral(sig.t, y, np.array([sig.t[-1]]))[0]
    hours = np.arange(sig.t[0], sig.t[-1] - 3600.0 + 1e-6, 3600.0)
    integral = interpolant_integral
    hourly = (integral(sig.t, y, hours + 3600.0) - integral(sig.t, y, hours)) / 3600.0
    mean = total / span
    return {"mean": mean, "peak": float(y.max()), "annual": mean * HOURS_PER_YEAR,
            "hourly": hourly}


def _origin(data: MicrogridData, name: str) -> tuple[str, str, int, int]:
    """(file or shipped extract, time zone, samples filled, values clipped) of a series."""
    s = data.sources.get(name)
    if s is None:
        shipped = {"[data.pv]": "shipped NSRDB GHI, Golden CO (p_PV_peak law)",
                   "[data.load]": "shipped SimBench H0 households (load_scale)"}[name]
        zone = {"[data.pv]": "UTC-07:00", "[data.load]": "UTC+01:00 (day of year)"}[name]
        return shipped, zone, 0, 0
    src = data.pv_source if name == "[data.pv]" else data.load_source
    # the digest a run records of the bytes it read (run.json's data_sha256)
    return f"{src.file} (SHA-256 {s.sha256[:16]})", s.time_zone, s.filled, s.clipped


def check_figure(figure: Path) -> None:
    """Refuse a figure path that exists (never overwritten), lies in no folder or
    one that cannot be written, or names no figure format: before any work."""
    try:
        if figure.exists():
            raise UserError(f"{figure} exists; it is never overwritten: name another --figure")
        if not figure.parent.is_dir():
            raise UserError(f"--figure {figure}: the folder {figure.parent} does not exist")
    except OSError as exc:
        raise UserError(f"--figure {figure}: {exc.strerror or exc}") from None
    if figure.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise UserError(f"--figure {figure} must end in .png, .pdf or .svg")
    if not os.access(figure.parent, os.W_OK | os.X_OK):
        raise UserError(f"--figure {figure}: cannot write in {figure.parent} "
                        "(permission denied)")


def report(cfg: ExperimentConfig, figure: Path | None = None) -> str:
    """The summary as text; with ``figure``, the one-week figure written there
    (refused if it exists), everything checked before the figure is written."""
    if figure is not None:
        check_figure(figure)
    data = open_data(cfg.data)
    mg = cfg.microgrid
    data.interval_means(*window(mg, cfg.run.hours, cfg.forecast), mg.dT)  # as a run reads
    cap = (sum(u.p_max for u in cfg.topology.switched)
           + sum(u.p_max for u in cfg.topology.storage))
    lines = [f"run: {data.t0:%Y-%m-%d %H:%M} + {cfg.run.hours:g} h (UTC{data.clock}), "
             f"training from {cfg.forecast.train_days:g} days before; window covered by "
             "both series"]
    pv = _stats(data.pv_signal, data.pv_signal.to_pu)
    load = _stats(data.load_signal, data.load_signal.to_pu)
    for name, st in (("[data.pv]", pv), ("[data.load]", load)):
        origin, zone, filled, clipped = _origin(data, name)
        sig = data.pv_signal if name == "[data.pv]" else data.load_signal
        step = sig.step
        what = "PV availability" if name == "[data.pv]" else "load"
        lines.append(f"{what} {name}: {origin}")
        lines.append(f"  span {sig.where}; step {step / 60:g} min; time zone {zone}; "
                     f"{filled} samples filled" + (f", {clipped} values below zero set to 0"
                                                  if clipped else ""))
        lines.append(f"  annual energy {st['annual']:.1f} pu h; peak {st['peak']:.3f} pu; "
                     f"mean {st['mean']:.3f} pu")
    over = float(np.mean(load["hourly"] > cap))
    lines.append(f"load above FC + battery capacity ({cap:g} pu): {over:.2%} of hours")
    # the week from the run's start, every 5 min (shorter where a series ends first)
    hours = min([WEEK_H] + [(sig.t[-1] - seconds(data.timestamp(0.0))[0]) / 3600.0
                            for sig in (data.pv_signal, data.load_signal)
                            if sig.year0 is None])
    if figure is None:
        return "\n".join(lines)
    t = np.arange(0.0, hours * 3600.0 + 1.0, 300.0)
    w_pv, w_l = data.pv_available(t), data.load(t)
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(7.0, 2.4))
        ax.plot(t / 3600.0, w_pv, color=COLOURS["PV"], label="PV availability $w_{PV}$")
        ax.plot(t / 3600.0, w_l, color=COLOURS["L"], label="load $w_L$")
        ax.axhline(cap, color="#999999", lw=0.6, ls="--", label=f"FC + battery ({cap:g} pu)")
        ax.set_xlabel(f"hours from {data.t0:%Y-%m-%d %H:%M} (UTC{data.clock})")
        ax.set_ylabel("pu")
        ax.set_xlim(0, hours)
        ax.set_ylim(0, 1.3 * max(cap, float(w_pv.max()), float(w_l.max())))
        ax.legend(loc="upper left", ncol=3)
        fig.tight_layout()
    try:
        save_as(fig, Path(figure))
    except OSError as exc:
        raise UserError(f"--figure {figure}: cannot be written: {exc.strerror or exc}"
                        ) from None
    lines.append(f"figure: {figure}")
    return "\n".join(lines)
