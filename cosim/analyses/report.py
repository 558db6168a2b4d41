"""What a finished run's analyses write into its folder: ``metrics.json`` and the
paper's Fig. 3 (``fig3.png``, ``fig3.pdf``), from its tables alone (a campaign's
task: ``metrics.json`` only)."""

from __future__ import annotations

from ..config import ExperimentConfig
from ..engine.folders import RunFolder
from .metrics import compute_metrics
from .plots import plot_run


def write_metrics(folder: RunFolder, cfg: ExperimentConfig) -> None:
    """``metrics.json`` alone: what a campaign's task writes (its figure is drawn on
    demand by ``droopmpc plot``, so a year of runs spends its time running)."""
    folder.write_json("metrics.json", compute_metrics(folder, cfg))


def write_run_outputs(folder: RunFolder, cfg: ExperimentConfig) -> None:
    write_metrics(folder, cfg)
    plot_run(folder, cfg)
