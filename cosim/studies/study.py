"""The reference study: fixed (0.5) vs adaptive gains, then the comparison.

Both configurations run as separate processes (each holds its own FMU instance
and solver); the parent shows their progress from the run folders' status files.
The workers die with the parent: each asks the kernel for SIGTERM when its parent
goes (``prctl(PR_SET_PDEATHSIG)`` on Linux) and also watches its parent PID, so a
``kill -9`` of the study leaves no worker writing; each run folder's lock makes a
leftover worker and a ``--resume`` mutually exclusive all the same.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
import tomllib
from pathlib import Path

from microgrid import paper

from ..analyses.metrics import comparison_table
from ..analyses.plots import plot_study
from ..config import DataSettings, ExperimentConfig
from ..engine.folders import RunFolder, StudyFolder, atomic_write
from ..engine.loop import prepare
from ..engine.policy import check_request
from ..engine.signals import stop_on_signals
from ..errors import USER_ERRORS, Interrupted, RunFolderError
from .closed_loop import run

CONFIGURATIONS = ("adaptive", "fixed")
STUDY_FILES = ("adaptive", "fixed", "metrics.json", "timing.json", "table.md", "study.png",
               "study.pdf")


def _die_with_parent(parent: int) -> None:
    """SIGTERM to this process when ``parent`` exits (kernel-side where possible)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM, 0, 0, 0)  # PDEATHSIG

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, daemon=True).start()
    if os.getppid() != parent:  # the parent died before the request took effect
        os.kill(os.getpid(), signal.SIGTERM)


def _worker(cfg_toml: str, configuration: str, out: str, resume: bool, restart: bool, parent: int,
            conn) -> None:
    code = 0
    # until run() installs its own: the parent's handler (inherited through fork)
    # records signals in the parent's copy, which nobody here would check
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _die_with_parent(parent)
        run(ExperimentConfig.from_dict(tomllib.loads(cfg_toml)), configuration, out, resume=resume,
            restart=restart, reuse_complete=True)
        conn.send(("ok", ""))
    except Interrupted as exc:
        conn.send(("interrupted", f"signal {exc.signum}"))
        code = exc.exit_code
    except BaseException as exc:  # noqa: BLE001 (reported to the parent, which raises)
        conn.send(("error", str(exc) if isinstance(exc, USER_ERRORS) else
                   f"{type(exc).__name__}: {exc}"))
        code = 1
    finally:
        conn.close()
    os._exit(code)


def study(cfg: ExperimentConfig, out: str | Path, resume: bool = False,
          quiet: bool = False, restart: bool = False, workers: int | None = None) -> dict:
    """Run both configurations into ``out/adaptive`` and ``out/fixed`` and compare.

    A complete run for the same request is reused; one for another request is
    refused (naming what differs). Incomplete runs need ``resume`` or ``restart``.
    ``workers`` runs at most that many configurations at once (default: both)."""
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise RunFolderError(f"workers = {workers!r} must be an integer >= 1")
    folder = StudyFolder(out)
    folder.check_ours()
    folder.check_format()
    for g in CONFIGURATIONS:
        RunFolder(folder.path / g).check_ours()
        RunFolder(folder.path / g).check_format()
    prepare(cfg, "adaptive")  # validate everything before the folder is touched
    for g in CONFIGURATIONS:  # and what each run would refuse, so a refusal changes nothing
        check_request(RunFolder(folder.path / g), cfg, g, resume, restart)
    t0 = time.perf_counter()
    with stop_on_signals() as stop, folder.locked():
        folder.may_write(*STUDY_FILES)
        folder.set_status(status="running", hours=cfg.run.hours, files=list(STUDY_FILES))
        runs = {g: RunFolder(folder.path / g) for g in CONFIGURATIONS}
        try:
            for batch in _batches(list(runs.items()), workers or len(runs)):
                _run_workers(cfg, dict(batch), resume, restart, quiet, t0, stop)
        except Interrupted:
            folder.set_status(status="interrupted")
            raise
        except BaseException:
            folder.set_status(status="failed")
            raise
        metrics = {g: json.loads((f.path / "metrics.json").read_text())
                   for g, f in runs.items()}
        write = {
            "metrics.json": json.dumps(metrics, indent=1),
            "timing.json": json.dumps({"study_wall_time_s": time.perf_counter() - t0,
                                       **{g: (f.status() or {}).get("timing_s")
                                          for g, f in runs.items()}}, indent=1),
            # the paper's columns belong to the paper's case: its units and its data
            "table.md": comparison_table(metrics, paper=cfg.topology == paper()
                                         and cfg.data == DataSettings())}
        for name, text in write.items():
            atomic_write(folder.path / name, text.encode())
        plot_study(runs, cfg, folder.path)
        folder.set_status(status="complete")
    return metrics


def _batches(items: list, size: int) -> list[list]:
    return [items[i:i + size] for i in range(0, len(items), size)]


def _run_workers(cfg, runs: dict[str, RunFolder], resume: bool, restart: bool, quiet: bool,
                 t0: float, stop) -> None:
    # fork where the platform has it: the workers inherit the imported stack
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    procs = {}
    for g, f in runs.items():
        recv, send = ctx.Pipe(duplex=False)
        p = ctx.Process(target=_worker, args=(cfg.to_toml(), g, str(f.path), resume, restart,
                                              os.getpid(), send), name=f"droopmpc-{g}")
        p.start()
        send.close()
        procs[g] = (p, recv)
    results: dict[str, tuple[str, str]] = {}
    first: dict[str, int] = {}
    try:
        while len(results) < len(procs):
            for g, (p, recv) in procs.items():
                if g in results:
                    continue
                if recv.poll():
                    with contextlib.suppress(EOFError):
                        results[g] = recv.recv()
                elif not p.is_alive():
                    results[g] = ("error", f"the worker died (exit code {p.exitcode})")
            if not quiet:
                _show(runs, time.perf_counter() - t0, first)
            stop.check()  # Ctrl-C or SIGTERM to the parent: stop the workers too
            time.sleep(0.2)
    except BaseException:  # Ctrl-C or SIGTERM in the parent: stop the workers too
        for p, _ in procs.values():
            if p.is_alive():
                p.terminate()
        raise
    finally:
        for p, recv in procs.values():
            p.join()
            recv.close()
        if not quiet:
            _show(runs, time.perf_counter() - t0, first)
            print(file=sys.stderr)
    bad = {g: r for g, r in results.items() if r[0] != "ok"}
    if any(r[0] == "interrupted" for r in bad.values()):
        raise Interrupted(signal.SIGTERM)
    if bad:
        raise RunFolderError("; ".join(f"the {g} run failed: {msg}" for g, (_, msg) in
                                       bad.items()))


def _show(folders: dict[str, RunFolder], elapsed: float, first: dict[str, int]) -> None:
    """The progress line; ``first``: each run's steps when the study started (filled
    on the first call), so a resumed study's ETA is at this process's own rate."""
    statuses = {}
    for g, f in folders.items():  # one read each; a folder may not exist yet
        try:
            statuses[g] = f.status() or {}
        except RunFolderError:
            statuses[g] = {}
    parts = []
    for g, st in statuses.items():
        done, total = st.get("steps_done", 0), st.get("steps", 0) or 1
        last = f" (last solve {st['last_solve_s']:.3f} s)" if "last_solve_s" in st else ""
        parts.append(f"{g} {done}/{total}{last}")
    for g, st in statuses.items():
        first.setdefault(g, st.get("steps_done", 0))
    done = sum(st.get("steps_done", 0) for st in statuses.values())
    total = sum(st.get("steps", 1) for st in statuses.values())
    new = done - sum(first.values())
    eta = f"{elapsed / new * max(total - done, 0):5.1f} s" if new > 0 else "   --  "
    print(f"\r{' | '.join(parts)}  elapsed {elapsed:5.1f} s  ETA {eta}   ", end="",
          file=sys.stderr, flush=True)
