"""Study speed: the 48 h study (both configurations) with a breakdown.

Runs ``droopmpc study`` into a temporary folder and prints its wall time and,
per configuration, the time spent in set-up, forecasts, MPC solves, FMU
stepping, I/O (appending results, checkpoints) and metrics/plots, from each
run's ``run.json``. The baseline in the same process is the same study with
both configurations run one after the other (one worker).

    python benchmarks/study_speed.py [--hours 48] [--sequential-baseline]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from cosim.config import ExperimentConfig
from cosim.study import study


def one(cfg, workers: int) -> tuple[float, dict]:
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        study(cfg, Path(tmp), quiet=True, workers=workers)
        wall = time.perf_counter() - t
        timing = {g: json.loads((Path(tmp) / g / "run.json").read_text())["timing_s"]
                  for g in ("adaptive", "fixed")}
    return wall, timing


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=48.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sequential-baseline", action="store_true")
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
    if args.sequential_baseline:
        seq = sorted(one(cfg, workers=1)[0] for _ in range(args.repeats))[args.repeats // 2]
        print(f"baseline, one worker: median {seq:.1f} s wall; parallel is {seq / wall:.2f}x "
              "faster")


if __name__ == "__main__":
    main()
