"""One closed-loop run with its analyses: the engine's run, then its metrics and
figure (what ``droopmpc run`` does, and every run of a study or campaign)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..analyses.report import write_run_outputs
from ..config import ExperimentConfig
from ..engine import loop
from ..engine.folders import RunFolder


def run(cfg: ExperimentConfig | None, configuration: str | None, out: str | Path,
        resume: bool = False, restart: bool = False,
        progress: Callable[[loop.Progress], None] | None = None, hours: float | None = None,
        reuse_complete: bool = False) -> RunFolder:
    """:func:`cosim.engine.loop.run` (the arguments are its own) that writes
    ``metrics.json`` and ``fig3.png`` / ``.pdf`` before the run is complete."""
    return loop.run(cfg, configuration, out, resume=resume, restart=restart, progress=progress,
                    hours=hours, reuse_complete=reuse_complete, finish=write_run_outputs)
