"""Zoom speed: every update of the 48-h study's adaptive run (95 of its 96
intervals), the first 60 s after each, through the detailed plant.

Prints per window the median replay time of the detailed plant and, as the
baseline in the same process, of the phasor plant on the same windows, their
ratio, and the wall time of the whole zoom (both plants, as ``droopmpc zoom``
runs it) on one and on ``--workers`` processes.

    python benchmarks/zoom_speed.py [--run FOLDER] [--workers 2]

Without ``--run`` it first makes the 48-h adaptive run in a temporary folder.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from cosim.config import ExperimentConfig
from cosim.engine.folders import RunFolder
from cosim.studies.closed_loop import run
from cosim.studies.zoom import PLANTS, ZoomSettings, replay, windows, zoom_run
from plant.build import build_fmu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", help="a saved run folder (default: make the 48-h adaptive run)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.run) if args.run else Path(tmp) / "adaptive"
        if not args.run:
            run(ExperimentConfig(), "adaptive", path)
        folder = RunFolder(path)
        cfg = ExperimentConfig.from_run_folder(path)
        steps = folder.read_steps()
        plant = folder.read_plant(len(steps))
        ws = windows(steps, plant, cfg.topology, tuple(range(1, len(steps))), 60.0)
        fmus = {name: build_fmu(topology=cfg.topology, model=m) for name, m in PLANTS.items()}
        per = {name: [] for name in fmus}
        for w in ws:
            for name, fmu in fmus.items():
                t0 = time.perf_counter()
                replay(fmu, w, cfg.plant_parameters(), folder.schema)
                per[name].append(time.perf_counter() - t0)
        walls = {}
        for workers in (1, args.workers):
            t0 = time.perf_counter()
            zoom_run(folder, ZoomSettings(), workers=workers, fmus=fmus)
            walls[workers] = time.perf_counter() - t0
    d, p = statistics.median(per["detailed"]), statistics.median(per["phasor"])
    print(f"{len(ws)} windows of 60 s, {len(ws[0].times) - 1} communication points each")
    print(f"  detailed plant: median {d:.3f} s per window (min {min(per['detailed']):.3f}, "
          f"max {max(per['detailed']):.3f}), {sum(per['detailed']):.1f} s in all")
    print(f"  phasor plant:   median {p:.3f} s per window, {sum(per['phasor']):.1f} s in all;"
          f" detailed / phasor {d / p:.1f}x")
    for workers, wall in walls.items():
        print(f"  zoom, both plants, {workers} worker(s): {wall:.1f} s wall "
              f"({wall / 60:.2f} min; goal: a few minutes on 2 cores)")
    print(f"  {args.workers} workers / 1 worker: {walls[1] / walls[args.workers]:.2f}x")


if __name__ == "__main__":
    main()
