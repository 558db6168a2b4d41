"""Study speed: the 48 h study (both configurations) with a breakdown.

Runs ``droopmpc study`` into a temporary folder and prints its wall time and,
per configuration, the time spent in set-up, forecasts, MPC solves, FMU
stepping, I/O (appending results, checkpoints) and metrics/plots, from each
run's ``run.json``. The baseline in the same process is the same study with
both configurations run one after the other (one worker).

    python benchmarks/study_speed.py [--hours 48] [--sequential-baseline] [--paper-baseline]
                                     [--dask-baseline]

``--paper-baseline`` also runs the study with the MPC as it was before the MPC
speed work (the paper's bilinear form, no tie-break stage), in the same process,
and prints each run's MPC share of its wall time against it. ``--dask-baseline``
runs the same two runs on a Dask ``LocalCluster`` of two single-threaded worker
processes, the campaign's runner, started and closed for them as a study
would, to compare the two runners on the study.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

from cosim.config import ExperimentConfig
from cosim.studies.campaign import run_task
from cosim.studies.study import study


def one(cfg, workers: int) -> tuple[float, dict]:
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        study(cfg, Path(tmp), quiet=True, workers=workers)
        wall = time.perf_counter() - t
        timing = {g: json.loads((Path(tmp) / g / "run.json").read_text())["timing_s"]
                  for g in ("adaptive", "fixed")}
    return wall, timing


def one_dask(cfg) -> float:
    """Both runs as tasks of a fresh LocalCluster (its start-up included), as the
    campaign runs them; without the study's comparison table and figure (about
    1 s), so the ratio is in Dask's favour."""
    from distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            # the campaign's task: one run from its configuration's TOML
            futures = [client.submit(run_task, cfg.to_toml(), g, str(Path(tmp) / g),
                                     pure=False) for g in ("adaptive", "fixed")]
            assert all(r["status"] == "complete" for r in client.gather(futures))
        return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=48.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sequential-baseline", action="store_true")
    ap.add_argument("--paper-baseline", action="store_true")
    ap.add_argument("--dask-baseline", action="store_true")
    args = ap.parse_args()
    cfg = ExperimentConfig().with_hours(args.hours)
    runs = sorted((one(cfg, workers=2) for _ in range(args.repeats)), key=lambda r: r[0])
    wall, timing = runs[len(runs) // 2]
    print(f"study, {args.hours:g} h, both configurations in parallel: median {wall:.1f} s wall "
          f"of {args.repeats} (all: {', '.join(f'{r[0]:.1f}' for r in runs)}; goal <= 15 s)")
    keys = ("setup", "forecast", "mpc", "fmu", "io", "metrics_plots")
    print("breakdown of the median run, seconds:")
    print(f"{'':10s}" + "".join(f"{k:>14s}" for k in keys))
    for g, t in timing.items():
        print(f"{g:10s}" + "".join(f"{t[k]:13.2f}s" for k in keys))
    def share(t: dict) -> float:
        return t["mpc"] / sum(t[k] for k in keys)

    if args.paper_baseline:
        paper = dataclasses.replace(cfg, solver=dataclasses.replace(
            cfg.solver, formulation="paper", tie_break=False))
        base = sorted((one(paper, workers=2) for _ in range(args.repeats)), key=lambda r: r[0])
        bwall, btiming = base[len(base) // 2]
        print(f"baseline, paper's form without tie-break: median {bwall:.1f} s wall "
              f"({bwall / wall:.2f}x the default)")
        for g in timing:
            print(f"{g:10s} MPC {timing[g]['mpc']:.2f} s = {100 * share(timing[g]):.0f} % of the "
                  f"run (baseline {btiming[g]['mpc']:.2f} s = {100 * share(btiming[g]):.0f} %; "
                  f"share ratio {share(timing[g]) / share(btiming[g]):.2f})")
    if args.dask_baseline:
        dask = sorted(one_dask(cfg) for _ in range(args.repeats))[args.repeats // 2]
        print(f"baseline, the two runs on a Dask LocalCluster (2 worker processes, its start "
              f"included): median {dask:.1f} s wall; the study's own processes are "
              f"{dask / wall:.2f}x faster")
    if args.sequential_baseline:
        seq = sorted(one(cfg, workers=1)[0] for _ in range(args.repeats))[args.repeats // 2]
        print(f"baseline, one worker: median {seq:.1f} s wall; parallel is {seq / wall:.2f}x "
              "faster")


if __name__ == "__main__":
    main()
