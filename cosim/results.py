"""The run folder: what a run writes, crash-safe, and how to read it back.

Layout of a run folder::

    config.toml        the configuration used
    provenance.json    package versions, seed, FMU checksum, git revision
    run.json           status: running | complete | failed, steps done
    steps.csv          one row per MPC step (appended after every step)
    plant.csv.gz       plant time series, one gzip member per MPC step
    checkpoint/        FMU state and MPC plan after the last completed step
    metrics.json       written when the run is complete
    fig3.png, fig3.pdf plots

``steps.csv`` and ``plant.csv.gz`` are only ever appended. The checkpoint records
their sizes after each completed step; a resumed run cuts off whatever a kill
left half-written beyond them. ``pandas.read_csv(folder / "plant.csv.gz")``
reads the plant series in one call (gzip members concatenate).
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import os
import pickle
from pathlib import Path
from typing import Any

import pandas as pd


class RunFolderError(RuntimeError):
    """The run folder cannot be used as asked; the message says why."""


def atomic_write(path: Path, data: bytes) -> None:
    """Replace ``path`` atomically. No fsync: a killed process (even kill -9) loses
    nothing the OS has accepted; only a power cut could, and then --resume finds
    the previous checkpoint or none."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
    os.replace(tmp, path)


def _csv_bytes(rows: list[dict[str, Any]], columns: list[str], header: bool) -> bytes:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n", extrasaction="raise")
    if header:
        w.writeheader()
    w.writerows(rows)
    return buf.getvalue().encode()


class RunFolder:
    def __init__(self, path: str | Path):
        self.path = Path(path)

    # -- files -------------------------------------------------------------------
    @property
    def steps_file(self) -> Path:
        return self.path / "steps.csv"

    @property
    def plant_file(self) -> Path:
        return self.path / "plant.csv.gz"

    @property
    def checkpoint_dir(self) -> Path:
        return self.path / "checkpoint"

    def prepare(self, resume: bool) -> None:
        """Create the folder, or check it can be resumed."""
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            probe = self.path / ".write-test"
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as exc:
            raise RunFolderError(f"cannot write to the output folder {self.path}: "
                                 f"{exc.strerror or exc}") from None
        status = self.status()
        if resume:
            if status is None:
                raise RunFolderError(f"{self.path} holds no run to resume")
            if status.get("status") == "complete":
                raise RunFolderError(f"the run in {self.path} is already complete")
        elif status is not None:
            raise RunFolderError(f"{self.path} already holds a run (status "
                                 f"{status.get('status')}); use --resume or another --out")
        self.checkpoint_dir.mkdir(exist_ok=True)

    def status(self) -> dict | None:
        f = self.path / "run.json"
        if not f.is_file():
            return None
        try:
            return json.loads(f.read_text())
        except json.JSONDecodeError:
            raise RunFolderError(f"{f} is damaged (not JSON)") from None

    def set_status(self, **fields: Any) -> None:
        current = self.status() or {}
        current.update(fields)
        atomic_write(self.path / "run.json", json.dumps(current, indent=1).encode())

    def write_json(self, name: str, data: Any) -> None:
        atomic_write(self.path / name, json.dumps(data, indent=1, default=float).encode())

    # -- appending -----------------------------------------------------------------
    def append_step(self, row: dict[str, Any], columns: list[str]) -> None:
        new = not self.steps_file.exists() or self.steps_file.stat().st_size == 0
        with open(self.steps_file, "ab") as fh:
            fh.write(_csv_bytes([row], columns, header=new))

    def append_plant(self, frame: pd.DataFrame) -> None:
        new = not self.plant_file.exists() or self.plant_file.stat().st_size == 0
        text = frame.to_csv(index=False, header=new)  # shortest round-trip floats: exact
        with open(self.plant_file, "ab") as fh:
            fh.write(gzip.compress(text.encode(), compresslevel=1, mtime=0))

    # -- checkpoint ----------------------------------------------------------------
    def save_checkpoint(self, k_done: int, fmu_state: bytes, fmu_time: float,
                        mpc_state: Any, extra: dict[str, Any]) -> None:
        d = self.checkpoint_dir
        atomic_write(d / f"fmu_{k_done}.bin", fmu_state)
        atomic_write(d / f"mpc_{k_done}.pkl", pickle.dumps(mpc_state))
        meta = dict(k_done=k_done, fmu_time=fmu_time,
                    steps_bytes=self.steps_file.stat().st_size,
                    plant_bytes=self.plant_file.stat().st_size, **extra)
        atomic_write(d / "checkpoint.json", json.dumps(meta).encode())
        for old in d.glob("*_*.*"):
            if old.stem.split("_")[-1] != str(k_done):
                old.unlink(missing_ok=True)

    def load_checkpoint(self) -> tuple[dict, bytes, Any]:
        d = self.checkpoint_dir
        try:
            meta = json.loads((d / "checkpoint.json").read_text())
            k = meta["k_done"]
            fmu_state = (d / f"fmu_{k}.bin").read_bytes()
            mpc_state = pickle.loads((d / f"mpc_{k}.pkl").read_bytes())
        except (OSError, KeyError, json.JSONDecodeError, pickle.UnpicklingError) as exc:
            raise RunFolderError(f"the checkpoint in {d} is missing or damaged ({exc}); "
                                 "the run cannot be resumed") from None
        for f, size in ((self.steps_file, meta["steps_bytes"]),
                        (self.plant_file, meta["plant_bytes"])):
            if not f.exists() or f.stat().st_size < size:
                raise RunFolderError(f"{f} is shorter than the checkpoint says; "
                                     "the run cannot be resumed")
            with open(f, "r+b") as fh:  # drop what a kill left half-written
                fh.truncate(size)
        return meta, fmu_state, mpc_state

    # -- reading -------------------------------------------------------------------
    def read_steps(self) -> pd.DataFrame:
        if not self.steps_file.is_file():
            raise RunFolderError(f"{self.path} has no steps.csv: not a run folder")
        try:
            return pd.read_csv(self.steps_file)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise RunFolderError(f"{self.steps_file} is damaged: {exc}") from None

    def read_plant(self) -> pd.DataFrame:
        if not self.plant_file.is_file():
            raise RunFolderError(f"{self.path} has no plant.csv.gz: not a run folder")
        try:
            return pd.read_csv(self.plant_file)
        except (OSError, EOFError, pd.errors.ParserError, pd.errors.EmptyDataError,
                UnicodeDecodeError) as exc:
            raise RunFolderError(f"{self.plant_file} is damaged or incomplete: {exc}") from None
