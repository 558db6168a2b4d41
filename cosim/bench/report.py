"""A served run's figure and synchronized-motion check, with the plant's record.

A served run holds the plant only as the controller saw it: at each boundary
(``measurements.csv``). The run's figure and ``validate`` need the plant's
trajectory between boundaries, which only the plant has: the virtual lab keeps
it (``plant-serve --out LAB``: ``LAB/plant.csv.gz``, in the closed loop's
plant-table columns), and a bench's own logger can export the same columns.
Given that table (``--plant``), ``droopmpc plot`` and ``droopmpc validate`` treat
the served run as a run: its steps from the served folder, its plant from the
table.
"""

from __future__ import annotations

import re
import zlib
from pathlib import Path

import pandas as pd

from ..analyses.plots import run_figure, save
from ..analyses.validate import plot_validation, summarise, summary_table, validate_frames
from ..config import ExperimentConfig
from ..engine.schema import RunSchema, TableError, check_plant, check_steps
from ..errors import RunFolderError
from .serve import ServeFolder


def is_served(path: Path) -> bool:
    return (Path(path) / ServeFolder.MARKER).is_file()


def served_tables(path: Path, plant_table: Path | None
                  ) -> tuple[ExperimentConfig, pd.DataFrame, pd.DataFrame]:
    """(configuration, steps, plant) of the served run in ``path`` with the plant's
    record ``plant_table``; one-line RunFolderError if either does not fit."""
    path = Path(path)
    if plant_table is None:
        raise RunFolderError(f"{path} is a served run: it holds the plant only at its "
                             "boundaries; give the plant's own record with --plant "
                             "(the virtual lab's: plant-serve --out LAB, LAB/plant.csv.gz)")
    folder = ServeFolder(path)
    folder.check_not_in_use()
    cfg = ExperimentConfig.from_stored((path / "config.toml").read_text())
    schema = RunSchema.of(cfg.topology)
    try:
        steps = pd.read_csv(path / "steps.csv")
        J = sum(1 for c in steps.columns if re.fullmatch(r"w_PV_low_\d+", str(c)))
        steps = check_steps(steps, J, name=str(path / "steps.csv"), schema=schema)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, TableError) as exc:
        raise RunFolderError(f"{path / 'steps.csv'}: {exc} (a served run that missed "
                             "intervals has gaps in k, and a run's figure and check need "
                             "every interval)") from None
    try:
        plant = pd.read_csv(plant_table)
        plant = check_plant(plant[plant["k"] < len(steps)].reset_index(drop=True),
                            len(steps), name=str(plant_table), schema=schema)
    except (OSError, EOFError, zlib.error, KeyError, pd.errors.ParserError,
            pd.errors.EmptyDataError, TableError) as exc:
        raise RunFolderError(f"--plant {plant_table}: {exc}") from None
    return cfg, steps, plant


def plot_served(path: Path, plant_table: Path | None) -> list[Path]:
    """The served run's figure (the run figure, fig3), into its folder."""
    cfg, steps, plant = served_tables(path, plant_table)
    name = (ServeFolder(path).status() or {}).get("request", {}).get("configuration", "")
    return save(run_figure(steps, plant, cfg, title=f"{name} gains, served"),
                Path(path) / "fig3")


def validate_served(path: Path, plant_table: Path | None) -> str:
    """The synchronized-motion check of the served run against the plant's record:
    ``validation.csv``, ``validation.md`` and the figures, into its folder."""
    cfg, steps, plant = served_tables(path, plant_table)
    frames = validate_frames(steps, plant, RunSchema.of(cfg.topology))
    name = (ServeFolder(path).status() or {}).get("request", {}).get("configuration", "run")
    summary = {name: summarise(frames)}
    table = summary_table(summary)
    folder = ServeFolder(path)
    with folder.locked():
        folder.may_write("validation.csv", "validation.md")
        frames.to_csv(Path(path) / "validation.csv", index=False)
        (Path(path) / "validation.md").write_text(table)
        plot_validation({name: (steps, plant, frames)}, Path(path), cfg.topology,
                        cfg.plant.T_ramp)
        folder.wrote("validation.csv", "validation.md", "validation_zoom.png",
                     "validation_zoom.pdf", "validation_error.png", "validation_error.pdf")
    return table + f"\nwritten: {Path(path) / 'validation.md'}, validation.csv, " \
                   "validation_zoom.png, validation_error.png"
