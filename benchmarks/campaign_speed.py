"""Campaign throughput: MPC steps per second on a LocalCluster of 1 and of 2 workers.

Runs the same small campaign (default: 4 weekly windows from 2012-03-05, adaptive
and fixed, so 8 tasks of 336 steps) twice in this process, into fresh temporary
folders: on a LocalCluster with one worker (the baseline) and with two. Prints
the throughput of each (steps over the campaign's wall time, cluster start-up
included), their ratio, the projection of a full year (52 weekly windows x
adaptive and fixed = 34,944 steps) from the 2-worker figure, and where the
time goes: the per-step medians over the tasks of the 2-worker campaign, from
each run's ``run.json``.

    python benchmarks/campaign_speed.py [--windows 4] [--hours 168]
                                        [--configurations adaptive fixed]

Goals: 2 workers >= 1.8 x one worker; the year projected at <= 15 min.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from cosim.config import ExperimentConfig
from cosim.studies.campaign import campaign, tasks

YEAR_STEPS = 52 * 336  # per configuration


def config(windows: int, hours: float, configurations: list[str]) -> ExperimentConfig:
    return ExperimentConfig.from_dict({"campaign": {
        "start": "2012-03-05 00:00", "windows": windows, "window_hours": hours,
        "stride_hours": hours, "configurations": configurations}})


def one(cfg: ExperimentConfig, workers: int) -> tuple[float, list[dict]]:
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        out = campaign(cfg, Path(tmp) / "c", workers=workers, quiet=True)
        wall = time.perf_counter() - t
        bad = [o for o in out if o.result["status"] != "complete"]
        if bad:
            raise SystemExit(f"{len(bad)} tasks failed: {bad[0].result['error']}")
        timing = [dict(json.loads((Path(tmp) / "c" / t.folder / "run.json").read_text())
                       ["timing_s"], configuration=t.configuration) for t in tasks(cfg)]
    return wall, timing


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--windows", type=int, default=4)
    ap.add_argument("--hours", type=float, default=168.0)
    ap.add_argument("--configurations", nargs="+", default=["adaptive", "fixed"])
    args = ap.parse_args()
    cfg = config(args.windows, args.hours, args.configurations)
    steps = len(tasks(cfg)) * cfg.campaign.window_hours / cfg.microgrid.dT
    print(f"campaign: {args.windows} windows of {args.hours:g} h x "
          f"{', '.join(args.configurations)} = {len(tasks(cfg))} tasks, {steps:.0f} MPC steps")
    result = {}
    for n in (1, 2):
        wall, timing = one(cfg, n)
        result[n] = (wall, timing)
        print(f"  {n} worker{'s' if n > 1 else ' '}: {wall:6.1f} s wall, "
              f"{steps / wall:6.1f} steps/s")
    ratio = result[1][0] / result[2][0]
    print(f"speed-up, 2 workers vs 1 (same process): {ratio:.2f}x (goal >= 1.8)")
    year_steps = YEAR_STEPS * len(args.configurations)
    year = year_steps / (steps / result[2][0])
    print(f"a year ({year_steps} steps: 52 weekly windows x {len(args.configurations)} "
          f"configurations) projected on 2 workers: {year / 60:.1f} min (goal <= 15 min for "
          "adaptive + fixed)")
    keys = ("setup", "forecast", "mpc", "fmu", "io", "metrics_plots")
    n_steps = cfg.campaign.window_hours / cfg.microgrid.dT
    print("where the time goes (2 workers): median per task, ms per MPC step")
    print(f"{'':20s}" + "".join(f"{k:>14s}" for k in keys) + f"{'total':>10s}")
    for g in args.configurations:
        rows = [t for t in result[2][1] if t["configuration"] == g]
        med = {k: float(np.median([t[k] for t in rows])) / n_steps * 1e3 for k in keys}
        print(f"{g:20s}" + "".join(f"{med[k]:13.1f} " for k in keys)
              + f"{sum(med.values()):9.1f}")
    busy = sum(sum(t[k] for k in keys) for t in result[2][1])
    print(f"worker busy time / (2 x wall): {busy / (2 * result[2][0]):.0%} (the rest: cluster "
          "start-up, imports, scheduling, load imbalance at the end)")


if __name__ == "__main__":
    main()
