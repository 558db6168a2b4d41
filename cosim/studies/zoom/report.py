"""The zoom's results: the summary over a run's windows, its table (for a terminal
and for the manual), the figure of one window, and ``droopmpc zoom`` itself."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ...analyses.plots import STYLE, save, subscript, unit_colours
from ...analyses.validate import runs_in
from ...config import ExperimentConfig
from ...engine.cluster import check_workers
from ...engine.folders import new_output_folder
from ...engine.schema import RunSchema
from .measures import MEASURES, meter, zoom_run
from .replay import PLANTS
from .windows import ZoomSettings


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


def zoom(run: Path, out: Path, settings: ZoomSettings | None = None,
         workers: int | None = None) -> str:
    """Replay a saved run's (or study's) updates through both plants; write the
    tables and figures of the intervals where they disagree most (of all, and of
    those without an FC switch or a limit at the update) into ``out``."""
    settings = settings or ZoomSettings()
    check_workers(workers)
    folders, _ = runs_in(Path(run))
    for f in folders.values():  # every check before anything is computed or written
        f.check_not_in_use()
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
