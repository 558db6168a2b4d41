"""The reference study: fixed (0.5) vs adaptive gains, then the comparison.

Both configurations run as separate processes when the machine has two cores
(each holds its own FMU instance and solver); the parent shows their progress
from the run folders' status files.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

from .config import ExperimentConfig
from .metrics import comparison_table
from .plots import plot_study
from .results import RunFolder, RunFolderError

CONFIGURATIONS = ("adaptive", "fixed")


def _run_one(cfg_toml: str, gains: str, out: str, resume: bool) -> str:
    import tomllib

    from .config import ExperimentConfig as Cfg
    from .master import run

    run(Cfg.from_dict(tomllib.loads(cfg_toml)), gains, out, resume=resume)
    return gains


def study(cfg: ExperimentConfig, out: str | Path, resume: bool = False,
          quiet: bool = False, workers: int | None = None) -> dict:
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunFolderError(f"cannot write to the output folder {out}: "
                             f"{exc.strerror or exc}") from None
    folders = {g: RunFolder(out / g) for g in CONFIGURATIONS}
    todo = []
    for g, f in folders.items():
        st = f.status() if f.path.exists() else None
        if st and st.get("status") == "complete":
            continue
        if st and not resume:
            raise RunFolderError(f"{f.path} already holds a run; use --resume or another --out")
        todo.append((g, bool(st)))
    from plant.build import build_fmu

    build_fmu()  # once, before the workers start
    workers = workers or min(len(todo), os.cpu_count() or 1) or 1
    t0 = time.perf_counter()
    if todo:
        # fork where the platform has it: the workers inherit the imported stack
        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(_run_one, cfg.to_toml(), g, str(folders[g].path), res): g
                       for g, res in todo}
            pending = set(futures)
            while pending:
                done, pending = cf.wait(pending, timeout=0.5)
                for fut in done:
                    fut.result()  # re-raise a worker's error here
                if not quiet:
                    _show(folders, time.perf_counter() - t0)
        if not quiet:
            _show(folders, time.perf_counter() - t0)
            print(file=sys.stderr)
    import json

    metrics = {g: json.loads((f.path / "metrics.json").read_text()) for g, f in folders.items()}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    (out / "timing.json").write_text(json.dumps(
        {"study_wall_time_s": time.perf_counter() - t0,
         **{g: (f.status() or {}).get("timing_s") for g, f in folders.items()}}, indent=1))
    (out / "table.md").write_text(comparison_table(metrics))
    plot_study(folders, cfg, out)
    return metrics


def _show(folders: dict[str, RunFolder], elapsed: float) -> None:
    statuses = {g: f.status() or {} for g, f in folders.items()}  # one read each
    parts = []
    for g, st in statuses.items():
        done, total = st.get("steps_done", 0), st.get("steps", 0) or 1
        last = f" (last solve {st['last_solve_s']:.3f} s)" if "last_solve_s" in st else ""
        parts.append(f"{g} {done}/{total}{last}")
    done = sum(st.get("steps_done", 0) for st in statuses.values())
    total = sum(st.get("steps", 1) for st in statuses.values())
    frac = min(done / max(total, 1), 1)
    eta = f"{elapsed / frac - elapsed:5.1f} s" if frac > 0 else "   --  "
    print(f"\r{' | '.join(parts)}  elapsed {elapsed:5.1f} s  ETA {eta}   ", end="",
          file=sys.stderr, flush=True)
