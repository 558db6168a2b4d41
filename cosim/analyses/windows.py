"""A campaign's windows: its tasks and their outcomes, the per-window table and
the paired statistics of the summary (:mod:`cosim.studies.campaign` runs them).

Each configuration is compared with a base (``fixed``) window by window: the
same window and seed, so the difference is paired; its mean gets a seeded
percentile bootstrap interval over the windows.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ..config import ExperimentConfig
from ..engine.schema import paths

BOOTSTRAP_RESAMPLES = 10_000
# the head of windows.csv; the flattened metrics follow
HEAD = ("window_start", "configuration", "status", "folder", "error")


@dataclass(frozen=True)
class Task:
    """One window x one configuration: a run folder under ``runs/``."""

    configuration: str
    start: Any  # pandas.Timestamp

    @property
    def stamp(self) -> str:
        return self.start.strftime("%Y%m%dT%H%M")

    @property
    def folder(self) -> str:
        return f"runs/{self.configuration}/{self.stamp}"

    @property
    def start_text(self) -> str:
        return self.start.strftime("%Y-%m-%d %H:%M")


@dataclass
class Outcome:
    task: Task
    result: dict


def flatten(m: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in m.items():
        name = f"{prefix}{key}"
        if key == "paths" and not prefix:  # every path, so the columns never depend on luck
            for p in paths():
                out[f"paths.{p}"] = int(value.get(p, 0))
        elif isinstance(value, dict):
            out.update(flatten(value, f"{name}."))
        elif isinstance(value, list):   # per horizon step: one column each
            out.update({f"{name}.{i}": v for i, v in enumerate(value)})
        else:
            out[name] = value
    return out


def windows_table(outcomes: list[Outcome]) -> tuple[tuple[str, ...], list[dict]]:
    """The columns and rows of ``windows.csv``."""
    rows, columns = [], list(HEAD)
    for o in outcomes:
        flat = flatten(o.result["metrics"]) if o.result.get("metrics") else {}
        for c in flat:
            if c not in columns:
                columns.append(c)
        rows.append({"window_start": o.task.start_text, "configuration": o.task.configuration,
                     "status": o.result["status"], "folder": o.task.folder,
                     "error": o.result.get("error", ""), **flat})
    return tuple(columns), rows


def windows_csv(outcomes: list[Outcome]) -> str:
    """``windows.csv``: floats as repr, so the text round-trips exactly."""
    columns, rows = windows_table(outcomes)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n", restval="")
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else "" if v is None else v)
                    for k, v in r.items()})
    return buf.getvalue()


def bootstrap_ci(diff: np.ndarray, seed: int, resamples: int = BOOTSTRAP_RESAMPLES,
                 level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``diff`` (seeded)."""
    diff = np.asarray(diff, dtype=float)
    if len(diff) < 2:
        return (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    means = diff[rng.integers(0, len(diff), (resamples, len(diff)))].mean(axis=1)
    a = (1 - level) / 2
    return float(np.quantile(means, a)), float(np.quantile(means, 1 - a))


def end_state_valued(x0: float):
    """The FC energy of a run with its end state valued: what the batteries end
    below their start (x0, pu h) is added, what they end above it taken off, one
    pu h of FC energy per pu h (the plant's battery is lossless, x = x0 - E_B, so
    that is what the FC would deliver to restore it). Every window starts from
    the same x0, so a comparison is not won by emptying the battery."""
    def value(m: dict) -> float:
        return m["fc_energy_puh"] + (x0 - m["soc_final"])
    return value


def runs_of(outcomes: list[Outcome], configuration: str) -> list[dict]:
    """The metrics of the configuration's complete runs, in the outcomes' order."""
    return [o.result["metrics"] for o in outcomes
            if o.task.configuration == configuration and o.result["status"] == "complete"]


def paired(outcomes: list[Outcome], configuration: str, key, base: str = "fixed"
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(window available PV, configuration's value, base's value) over the windows
    where both runs are complete, in time order; ``key`` names a metric or is a
    function of a run's metrics."""
    by = {(o.task.configuration, o.task.start): o.result.get("metrics") for o in outcomes
          if o.result["status"] == "complete"}
    starts = sorted({o.task.start for o in outcomes})
    pv, a, b = [], [], []
    for s in starts:
        ma, mb = by.get((configuration, s)), by.get((base, s))
        if ma and mb:
            pv.append(mb["pv_available_puh"])
            a.append(key(ma) if callable(key) else ma[key])
            b.append(key(mb) if callable(key) else mb[key])
    return np.array(pv), np.array(a), np.array(b)


def pairs_markdown(outcomes: list[Outcome], cfg: ExperimentConfig,
                   pairs: list[tuple[str, str]]) -> str:
    """Energy beside reliability for chosen pairs (a, b): per window a − b of PV,
    FC (end state valued), shed load, limit-violation samples, time outside the
    band and the worst frequency excursion, each as its mean with the seeded 95 %
    bootstrap interval over the windows where both are complete."""
    valued = end_state_valued(sum(cfg.topology.x0().values()))
    keys = (("PV (pu h)", "pv_energy_puh", "{:+.2f}"),
            ("FC, end state valued (pu h)", valued, "{:+.2f}"),
            ("shed (pu h)", "shed_energy_puh", "{:+.3f}"),
            ("limit violations", "limit_violations", "{:+.0f}"),
            ("outside the band (s)", "frequency_band_violation_s", "{:+.0f}"),
            ("worst excursion (rad/s)", "frequency_extreme_rad_s", "{:+.2f}"))
    seed = cfg.campaign.bootstrap_seed
    lines = ["| per window | windows | " + " | ".join(k[0] for k in keys) + " |",
             "|---|---|" + "---|" * len(keys)]
    for a, b in pairs:
        cells, n = [], 0
        for _, key, fmt in keys:
            _, va, vb = paired(outcomes, a, key, base=b)
            n = len(va)
            if n < 2:
                cells.append("–")
                continue
            d = va - vb
            lo, hi = bootstrap_ci(d, seed)
            cells.append(f"{fmt.format(d.mean())} [{fmt.format(lo)}, {fmt.format(hi)}]")
        lines.append(f"| {a} − {b} | {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def summary_markdown(outcomes: list[Outcome], cfg: ExperimentConfig) -> str:
    c = cfg.campaign
    confs = list(c.configurations)
    ok = [o for o in outcomes if o.result["status"] == "complete"]
    failed = len(outcomes) - len(ok)
    x0 = sum(cfg.topology.x0().values())
    valued = end_state_valued(x0)
    lines = [f"# Campaign: {c.describe()}", "",
             f"{len(ok)} of {len(outcomes)} tasks complete"
             + (f", {failed} failed (see windows.csv)" if failed else "") + ".", "",
             "## Totals over all windows", "",
             "| | " + " | ".join(confs) + " |", "|---|" + "---|" * len(confs)]

    def total(conf: str, key: str) -> float:
        return sum(m[key] for m in runs_of(ok, conf))


    rows = [("Windows complete", lambda g: str(sum(o.task.configuration == g for o in ok))),
            ("PV energy (pu h)", lambda g: f"{total(g, 'pv_energy_puh'):.2f}"),
            ("FC energy (pu h)", lambda g: f"{total(g, 'fc_energy_puh'):.2f}"),
            ("FC energy, end state valued (pu h)",
             lambda g: f"{sum(valued(m) for m in runs_of(ok, g)):.2f}"),
            ("Batteries' end SoC, mean over windows (pu h)", lambda g: (
                f"{np.mean([m['soc_final'] for m in runs_of(ok, g)]):.3f}" if runs_of(ok, g)
                else "–")),
            ("PV available (pu h)", lambda g: f"{total(g, 'pv_available_puh'):.2f}"),
            ("Curtailment share", lambda g: (
                f"{1 - total(g, 'pv_energy_puh') / total(g, 'pv_available_puh'):.1%}"
                if total(g, "pv_available_puh") > 0 else "–")),
            ("Shed load (pu h)", lambda g: f"{total(g, 'shed_energy_puh'):.4f}"),
            ("FC starts", lambda g: f"{total(g, 'fc_starts'):.0f}"),
            ("Steps not solved to optimality", lambda g: f"{total(g, 'fallback_steps'):.0f}"),
            ("Steps whose tie-break stage failed",
             lambda g: f"{total(g, 'tie_break_failed_steps'):.0f}"),
            ("Plant limit violations (samples)",
             lambda g: f"{total(g, 'limit_violations'):.0f}"),
            ("FC start-up below p_F_min (s)", lambda g: f"{total(g, 'fc_startup_s'):.1f}"),
            ("Time outside the frequency band (s)",
             lambda g: f"{total(g, 'frequency_band_violation_s'):.1f}"),
            ("… an update's transient (first 60 s) (s)",
             lambda g: f"{total(g, 'frequency_band_violation_transient_s'):.1f}"),
            ("Mean MPC solve time (s)", lambda g: (
                f"{np.mean([m['solve_time_mean_s'] for m in runs_of(ok, g)]):.4f}"
                if runs_of(ok, g) else "–"))]
    for label, fn in rows:
        lines.append(f"| {label} | " + " | ".join(fn(g) for g in confs) + " |")
    lines += ["", "## Worst events", "", "| configuration | worst frequency excursion "
              "(rad/s) | when (step, how solved) | largest limit excess (pu or pu h) | "
              "which, when |", "|---|---|---|---|---|"]
    for g in confs:
        lines.append(worst_events(g, [o for o in ok if o.task.configuration == g]))
    lines += box_section(ok, confs)
    for base, title in (("fixed", "fixed gains"),
                        ("adaptive_prescient", "perfect foresight (adaptive_prescient)")):
        others = [g for g in confs if g != base]
        if base not in confs or not others:
            if base == "fixed":
                lines += ["", "(no comparison: the campaign needs `fixed` and another "
                          "configuration)"]
            continue
        lines += ["", f"## Against {title}: mean per-window difference (95 % bootstrap "
                  f"interval, {BOOTSTRAP_RESAMPLES} resamples, seed {c.bootstrap_seed})", ""]
        lines += differences(outcomes, others, base, c.bootstrap_seed, valued)
    lines += ["", "Differences are per window (configuration minus base, same window and "
              "seed); the interval resamples windows; the percentages are of the base's "
              "totals. Every window starts with the batteries at "
              f"{x0:g} pu h; \"end state valued\" adds to a run's FC energy what its "
              "batteries end below that (takes off what they end above), 1 pu h per pu h, "
              "and the FC percentage and the thirds use it. The thirds split the windows "
              "by their available PV."]
    return "\n".join(lines) + "\n"


def box_section(ok: list[Outcome], confs: list[str]) -> list[str]:
    """summary.md's lines on the forecast box (:mod:`cosim.analyses.box`): per
    configuration, the mean over its windows of the time outside the box it
    planned for, and totals of what happened inside and outside it."""
    runs = {g: runs_of(ok, g) for g in confs}
    if not any(runs.values()):
        return []

    def mean(g, get, fmt):
        vals = [get(m["box"]) for m in runs[g] if "box" in m]
        return format(float(np.mean(vals)), fmt) if vals and len(vals) == len(runs[g]) \
            else "–"

    def tot(g, key, fmt):
        vals = [m["box"][key] for m in runs[g] if "box" in m]
        return format(float(np.sum(vals)), fmt) if vals and len(vals) == len(runs[g]) \
            else "–"

    rows = [("Time outside the box (either signal)", lambda g: mean(
                g, lambda b: b["outside_share"], ".1%")),
            ("… load above / below", lambda g: " / ".join(mean(
                g, lambda b, s=s: b["load"][f"{s}_share"], ".1%") for s in ("above", "below"))),
            ("… PV above / below", lambda g: " / ".join(mean(
                g, lambda b, s=s: b["pv"][f"{s}_share"], ".1%") for s in ("above", "below"))),
            ("Limit violations inside / outside the box (samples)", lambda g: " / ".join(
                tot(g, f"limit_violations_{w}", ".0f") for w in ("inside", "outside"))),
            ("Limit violations inside / outside the box (s)", lambda g: " / ".join(
                tot(g, f"limit_violation_s_{w}", ".0f") for w in ("inside", "outside"))),
            ("Time outside the band, inside / outside the box (s)", lambda g: " / ".join(
                tot(g, f"band_s_{w}", ".1f") for w in ("inside", "outside"))),
            ("First step's coverage of the realised samples, PV / load", lambda g: " / ".join(
                mean(g, lambda b, s=s: b["sample_coverage"][s][0], ".1%")
                for s in ("pv", "load")))]
    lines = ["", "## The forecast box", "",
             "Each sample of the realised PV availability and load against the box its "
             "interval's step planned for (means over the windows; violations and band "
             "time summed).", "",
             "| | " + " | ".join(confs) + " |", "|---|" + "---|" * len(confs)]
    for label, fn in rows:
        lines.append(f"| {label} | " + " | ".join(fn(g) for g in confs) + " |")
    return lines


def worst_events(conf: str, done: list[Outcome]) -> str:
    """A summary row: the configuration's largest |mu| and largest limit excess over
    its windows, each with the instant (window start + time in the run) it happened."""
    if not done:
        return f"| {conf} | – | – | – | – |"

    def when(o: Outcome, t_s: float | None) -> str:
        if t_s is None:
            return f"window {o.task.start_text} (time not recorded)"
        return f"{o.task.start + pd.Timedelta(seconds=t_s):%Y-%m-%d %H:%M:%S}"

    o = max(done, key=lambda o: o.result["metrics"]["frequency_extreme_rad_s"])
    m = o.result["metrics"]
    where = when(o, m.get("frequency_extreme_t_s"))
    if "frequency_extreme_k" in m:
        where += f" (k = {m['frequency_extreme_k']}, {m['frequency_extreme_path']})"
    excess = [(d["max_excess"], name, o, d.get("max_excess_t_s")) for o in done
              for name, d in o.result["metrics"]["limit_violation_detail"].items()]
    value, name, eo, t_s = max(excess, key=lambda e: e[0])
    which = f"{name}, {when(eo, t_s)}" if value > 0 else "none"
    return (f"| {conf} | {m['frequency_extreme_rad_s']:.3f} | {where} | {value:.4f} | "
            f"{which} |")


def differences(outcomes: list[Outcome], configurations: list[str], base: str,
                seed: int, valued) -> list[str]:
    """Markdown rows: each configuration minus ``base``, paired by window; ``valued``
    gives a run's FC energy with its end state valued (:func:`end_state_valued`)."""
    lines = [f"| configuration − {base} | windows | PV (pu h) | FC (pu h) | end SoC (pu h) | "
             "FC, end state valued (pu h) | PV (%) | FC, end state valued (%) | "
             "low-PV third: PV / FC valued (pu h) | high-PV third: PV / FC valued (pu h) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for g in configurations:
        pv_av, a_pv, f_pv = paired(outcomes, g, "pv_energy_puh", base)
        _, a_raw, f_raw = paired(outcomes, g, "fc_energy_puh", base)
        _, a_soc, f_soc = paired(outcomes, g, "soc_final", base)
        _, a_fc, f_fc = paired(outcomes, g, valued, base)
        n = len(pv_av)
        if n == 0:
            lines.append(f"| {g} | 0 | – | – | – | – | – | – | – | – |")
            continue
        cells = []
        for a, f in ((a_pv, f_pv), (a_raw, f_raw), (a_soc, f_soc), (a_fc, f_fc)):
            d = a - f
            lo, hi = bootstrap_ci(d, seed)
            cells.append(f"{d.mean():+.3f} [{lo:+.3f}, {hi:+.3f}]" if n > 1 else
                         f"{d.mean():+.3f}")
        for a, f in ((a_pv, f_pv), (a_fc, f_fc)):
            cells.append(f"{a.sum() / f.sum() - 1:+.1%}" if f.sum() > 0 else "–")
        order = np.argsort(pv_av, kind="stable")
        third = max(n // 3, 1)
        for idx in (order[:third], order[-third:]):
            cells.append(f"{(a_pv - f_pv)[idx].mean():+.3f} / {(a_fc - f_fc)[idx].mean():+.3f}")
        lines.append(f"| {g} | {n} | " + " | ".join(cells) + " |")
    return lines
