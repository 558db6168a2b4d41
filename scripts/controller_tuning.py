"""The measurements behind two defaults, on 2011 (the year the controllers are
compared on is 2012): the rule-based controller's thresholds ``[rule] soc_on,
soc_off`` and the scenario MPC's ``[scenario] K``.

Each variant is an ordinary campaign (``droopmpc campaign``) in its own folder
under OUT, so every number here can be re-read or resumed:

    python scripts/controller_tuning.py rule OUT        # thresholds, 12 windows x 48 h
    python scripts/controller_tuning.py scenario OUT    # K, 4 windows x 12 h

``rule`` prints per threshold pair the totals over the windows (FC energy with
the end state valued, shed load, limit-violation samples, time outside the band)
and marks the pair chosen: the least valued FC energy among the pairs whose shed
load is at most the least one plus 0.01 pu h per window. ``scenario`` prints per K
the mean per-window difference to K = 100 (PV, valued FC) with its 95 %
bootstrap interval, and marks the smallest K whose intervals contain 0: that K
is within its own uncertainty of planning with all the scenarios. It measures
``scenario_fixed`` (the convex problem: at K = 100 one solve took 6 s on the
development machine against 13 s with adaptive gains) and, at the chosen K, the
robust horizon 1 against the whole horizon.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from cosim.analyses.windows import bootstrap_ci, end_state_valued
from cosim.config import ExperimentConfig
from cosim.studies.campaign import campaign

# windows of 2011: the forecasts train on the 28 days before a start (data from
# 2011-01-01), so the first is 2011-01-29; then the 15th of every month
RULE_STARTS = ["2011-01-29 00:00"] + [f"2011-{m:02d}-15 00:00" for m in range(2, 13)]
RULE_PAIRS = [(0.1, 0.6), (0.2, 0.6), (0.3, 0.6), (0.1, 0.8), (0.2, 0.8), (0.3, 0.8),
              (0.4, 0.8), (0.3, 0.7)]
SCENARIO_STARTS = ["2011-02-15 06:00", "2011-05-15 06:00", "2011-08-15 06:00",
                   "2011-11-15 06:00"]
SCENARIO_K = [5, 10, 20, 100]
SHED_SLACK = 0.01  # pu h per window


def run(out: Path, tables: dict, quiet: bool = True):
    cfg = ExperimentConfig.from_dict(tables)
    return cfg, campaign(cfg, out, resume=(out / "campaign.json").exists(), quiet=quiet)


def metrics_of(outcomes, configuration: str) -> dict:
    return {o.task.start: o.result["metrics"] for o in outcomes
            if o.task.configuration == configuration and o.result["status"] == "complete"}


def tune_rule(out: Path) -> None:
    rows = []
    for on, off in RULE_PAIRS:
        cfg, outcomes = run(out / f"rule_{on:g}_{off:g}", {
            "rule": {"soc_on": on, "soc_off": off},
            "campaign": {"starts": RULE_STARTS, "window_hours": 48.0,
                         "configurations": ["rule"]}})
        valued = end_state_valued(sum(cfg.topology.x0().values()))
        ms = list(metrics_of(outcomes, "rule").values())
        rows.append(dict(soc_on=on, soc_off=off, windows=len(ms),
                         fc_valued=sum(valued(m) for m in ms),
                         shed=sum(m["shed_energy_puh"] for m in ms),
                         violations=sum(m["limit_violations"] for m in ms),
                         band_s=sum(m["frequency_band_violation_s"] for m in ms),
                         pv=sum(m["pv_energy_puh"] for m in ms),
                         starts=sum(m["fc_starts"] for m in ms)))
    n = max(r["windows"] for r in rows)
    least = min(r["shed"] for r in rows)
    ok = [r for r in rows if r["shed"] <= least + SHED_SLACK * n]
    best = min(ok, key=lambda r: r["fc_valued"])
    print(f"rule thresholds on {n} windows of 48 h of 2011 (totals):\n")
    print("| soc_on | soc_off | FC, end state valued (pu h) | PV (pu h) | shed (pu h) | "
          "limit violations | outside the band (s) | FC starts | |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['soc_on']:g} | {r['soc_off']:g} | {r['fc_valued']:.2f} | {r['pv']:.2f} | "
              f"{r['shed']:.3f} | {r['violations']} | {r['band_s']:.0f} | {r['starts']} | "
              f"{'chosen' if r is best else ''} |")


def tune_scenario(out: Path) -> None:
    base = {"campaign": {"starts": SCENARIO_STARTS, "window_hours": 12.0,
                         "configurations": ["scenario_fixed"]}}
    results = {}
    for K in SCENARIO_K:
        cfg, outcomes = run(out / f"K{K}", {**base, "scenario": {"K": K}})
        results[K] = metrics_of(outcomes, "scenario_fixed")
    valued = end_state_valued(sum(cfg.topology.x0().values()))
    ref = results[SCENARIO_K[-1]]
    starts = sorted(ref)
    seed = cfg.campaign.bootstrap_seed
    print(f"scenario_fixed on {len(starts)} windows of 12 h of 2011, per-window "
          f"difference to K = {SCENARIO_K[-1]} (95 % bootstrap interval):\n")
    print("| K | PV (pu h) | FC, end state valued (pu h) | mean solve (s) | |")
    print("|---|---|---|---|---|")
    chosen = None
    for K in SCENARIO_K:
        cells, inside = [], True
        for key in ("pv", "fc"):
            def f(m, key=key):
                return m["pv_energy_puh"] if key == "pv" else valued(m)
            d = np.array([f(results[K][s]) - f(ref[s]) for s in starts])
            lo, hi = bootstrap_ci(d, seed)
            inside &= lo <= 0 <= hi
            cells.append(f"{d.mean():+.3f} [{lo:+.3f}, {hi:+.3f}]")
        solve = np.mean([results[K][s]["solve_time_mean_s"] for s in starts])
        if inside and chosen is None and SCENARIO_K[-1] != K:
            chosen = K
        print(f"| {K} | {cells[0]} | {cells[1]} | {solve:.3f} | "
              f"{'chosen' if chosen == K else ''} |")
    K = chosen or SCENARIO_K[-1]
    cfg, outcomes = run(out / f"K{K}_whole_horizon", {**base, "scenario": {
        "K": K, "robust_horizon": 6}})
    whole = metrics_of(outcomes, "scenario_fixed")
    print(f"\nrobust horizon J = 6 against 1 at K = {K}, per window (95 % interval):\n")
    for key, f in (("PV (pu h)", lambda m: m["pv_energy_puh"]),
                   ("FC, end state valued (pu h)", valued),
                   ("mean solve (s)", lambda m: m["solve_time_mean_s"])):
        d = np.array([f(whole[s]) - f(results[K][s]) for s in starts])
        lo, hi = bootstrap_ci(d, seed)
        print(f"- {key}: {d.mean():+.4f} [{lo:+.4f}, {hi:+.4f}]")
    (out / "chosen.json").write_text(json.dumps({"K": K}))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("rule", "scenario"))
    ap.add_argument("out", type=Path)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    (tune_rule if args.what == "rule" else tune_scenario)(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
