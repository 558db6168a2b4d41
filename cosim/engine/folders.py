"""Run and study folders: one writer, validate before touching, never another's files.

Layout of a run folder::

    run.json           status (running | interrupted | failed | complete), steps done,
                       the request (gains, hours, config digest, FMU source digest),
                       the files this tool wrote, the steps it was resumed at
    config.toml        the configuration used
    provenance.json    package versions, seed, FMU checksums, git revision
    steps.csv          one row per MPC step (appended after every step)
    plant.csv.gz       plant time series, one gzip member per MPC step
    checkpoint/        FMU state and MPC plan after the last completed step, with
                       the byte counts and SHA-256 digests of both tables at that step
    metrics.json       written when the run is complete
    fig3.png, fig3.pdf plots
    .lock              held (flock) by the one process writing the folder

Guarantees (tested in ``tests/test_reliability.py``):

- **One writer.** A process writing a folder holds an exclusive ``flock`` on its
  ``.lock`` for the whole run. The OS drops it when the process dies, so kill -9
  leaves no stale lock; a second writer is refused with the holder's PID.
- **Ours only.** A folder is written only if it is new, empty, or holds our
  marker (``run.json`` / ``study.json``). A file this tool did not write (listed in
  the marker) is never overwritten.
- **Validate, then touch.** ``--resume`` checks the checkpoint (files present, k
  equal to the complete rows, sizes on row and gzip-member boundaries, SHA-256 of
  the kept bytes) before it cuts anything; on any mismatch nothing is changed.
- ``steps.csv`` and ``plant.csv.gz`` are only appended; ``pandas.read_csv(folder /
  "plant.csv.gz")`` reads the plant series in one call (gzip members concatenate).
"""

from __future__ import annotations

import contextlib
import csv
import errno
import fcntl
import gzip
import hashlib
import io
import json
import os
import re
import tempfile
import zipfile
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..config import ExperimentConfig
from ..errors import ConfigError, RunFolderError
from .schema import RunSchema, TableError, check_plant, check_steps

LOCK = ".lock"
# the layout of every folder this tool writes, in its marker ("format" of run.json,
# study.json, campaign.json). A folder of another format is refused, never
# upgraded in place. 4: steps.csv says what the tie-break stage did (tie_break);
# 3: every per-unit column named <symbol>_<unit> (x_B,
# x_measured_B, delta_prev_F, u_ref_F, ...) for any number of units; 2: a
# checkpoint's MPC plan as named arrays (.npz, no pickled objects), and
# plant.csv.gz records the references the FMU's units follow; 1 (no "format"
# key): a pickled plan, no references recorded
FORMAT = 4


def io_message(exc: OSError, what: str) -> str:
    reason = exc.strerror or str(exc)
    if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        reason += " (free space, then continue with --resume)"
    return f"{what}: {reason}"


def atomic_write(path: Path, data: bytes) -> None:
    """Replace ``path`` atomically; on failure no ``*.tmp`` is left behind. No fsync:
    a killed process (even kill -9) loses nothing the OS has accepted."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def csv_bytes(rows: list[dict[str, Any]], columns: tuple[str, ...], header: bool) -> bytes:
    """CSV of ``rows`` in ``columns`` (a row with another key is refused), with the
    header line if ``header``: an appended table's next part."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n", extrasaction="raise")
    if header:
        w.writeheader()
    w.writerows(rows)
    return buf.getvalue().encode()


def _cell(value: Any) -> str:
    """One CSV cell as pandas writes it: integers and booleans as such, floats as
    the shortest string that reads back to the same double, NaN as empty."""
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    value = float(value)
    return "" if value != value else repr(value)


def csv_text(table: dict[str, Any], n_rows: int, header: bool) -> str:
    """CSV text of columns (arrays of ``n_rows`` or scalars held over all rows),
    byte for byte what ``pandas.DataFrame.to_csv(index=False)`` writes for the
    same columns, at a third of its cost (the plant table is written every step)."""
    cells = []
    for name, col in table.items():
        a = np.asarray(col)
        if a.ndim == 0:
            cells.append([_cell(a.item())] * n_rows)
            continue
        if a.shape != (n_rows,):
            raise ValueError(f"column {name} has shape {a.shape}, expected ({n_rows},)")
        if a.dtype.kind == "f":
            cells.append(["" if v != v else repr(v) for v in a.tolist()])
        elif a.dtype.kind in "iub":
            cells.append([str(v) for v in a.tolist()])
        else:
            raise ValueError(f"column {name} has dtype {a.dtype}, not a number")
    head = ",".join(table) + "\n" if header else ""
    return head + "".join(",".join(row) + "\n" for row in zip(*cells, strict=True))


def plant_member(table: dict[str, Any], n_rows: int, header: bool) -> bytes:
    """One interval of a plant table (:func:`csv_text`) as one gzip member, the unit
    ``plant.csv.gz`` grows by and is cut back to."""
    return gzip.compress(csv_text(table, n_rows, header).encode(), compresslevel=1, mtime=0)


def _gzip_members_end(data: bytes) -> list[int]:
    """End offsets of the complete gzip members in ``data`` (raises on a broken one)."""
    ends, pos = [], 0
    while pos < len(data):
        d = zlib.decompressobj(wbits=31)
        d.decompress(data[pos:])
        if not d.eof:
            raise ValueError(f"a gzip member starting at byte {pos} is incomplete")
        pos = len(data) - len(d.unused_data)
        ends.append(pos)
    return ends


def new_output_folder(path: str | Path, what: str) -> Path:
    """The new or empty folder ``--out`` of a sweep (``what``), made before the sweep
    runs: one line, and nothing computed, if it exists and is not an empty folder
    (results are never overwritten) or cannot be made or written."""
    path = Path(path)
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        raise RunFolderError(f"--out {path} exists and is not an empty folder; the {what} "
                             "never overwrites results: choose a new --out")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunFolderError(io_message(exc, f"cannot write to the output folder {path}")
                             ) from None
    probe_writable(path)
    return path


def probe_writable(folder: Path) -> None:
    """Refuse a folder no file can be written in, by writing one: permissions do
    not tell for root, an immutable folder or a read-only mount."""
    probe = folder / f".droopmpc-probe-{os.getpid()}"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise RunFolderError(io_message(exc, f"cannot write to the output folder {folder}")
                             ) from None


def save_results(out: Path, name: str, data: bytes) -> None:
    """Write the result file ``out/name`` of a sweep. If the folder stopped taking
    files while the sweep ran, the results are kept in a new file of the system's
    temporary folder, which the one-line error names, instead of being lost."""
    try:
        atomic_write(out / name, data)
    except OSError as exc:
        fd, kept = tempfile.mkstemp(prefix="droopmpc-", suffix=f"-{name}")
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        raise RunFolderError(io_message(exc, f"cannot write {out / name}") +
                             f"; the results are kept in {kept}") from None


class OwnedFolder:
    """A folder this tool writes: its marker file, manifest of files and lock."""

    MARKER = "run.json"
    WHAT = "run"

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._lock_fh = None
        self._created = False

    # -- state ---------------------------------------------------------------------
    def status(self) -> dict | None:
        f = self.path / self.MARKER
        if not f.is_file():
            return None
        try:
            return json.loads(f.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise RunFolderError(f"{f} is damaged (not JSON)") from None
        except OSError as exc:
            raise RunFolderError(io_message(exc, f"cannot read {f}")) from None

    def set_status(self, **fields: Any) -> None:
        current = self.status() or {"format": FORMAT}
        current.update(fields)
        atomic_write(self.path / self.MARKER, json.dumps(current, indent=1).encode())

    def check_format(self, st: dict | None = None) -> None:
        """Refuse a folder written in another folder format (``st``: its marker, if
        already read), naming both formats, before anything is read or written."""
        st = self.status() if st is None else st
        if st is None:
            return
        found = st.get("format", 1)
        if found != FORMAT:
            raise RunFolderError(
                f"{self.path / self.MARKER} is of folder format {found!r}; this droopmpc "
                f"reads format {FORMAT} only, so the {self.WHAT} there can be neither "
                "resumed nor read: use the droopmpc that wrote it, or run it again into "
                "another --out")

    def check_ours(self) -> None:
        """Refuse a folder that exists, is not empty and holds no marker of ours, and
        one that could not be made (under a file, or where we may not write): before
        any work is done for it."""
        if not self.path.exists():
            parent = next(p for p in self.path.absolute().parents if p.exists())
            if not parent.is_dir():
                raise RunFolderError(f"cannot write to the output folder {self.path}: "
                                     f"{parent} is a file, not a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise RunFolderError(f"cannot write to the output folder {self.path}: "
                                     f"permission denied in {parent}")
            probe_writable(parent)
            return
        if not self.path.is_dir():
            raise RunFolderError(f"cannot write to the output folder {self.path}: "
                                 "it is a file, not a folder")
        if (self.path / self.MARKER).is_file():
            return
        others = sorted(p.name for p in self.path.iterdir() if p.name != LOCK)
        if others:
            raise RunFolderError(
                f"{self.path} is not empty and holds no droopmpc {self.WHAT} ({self.MARKER} "
                f"is missing; it has {', '.join(others[:3])}{' ...' if len(others) > 3 else ''})"
                "; choose a new or empty --out")

    def may_write(self, *names: str) -> None:
        """Refuse if one of ``names`` exists but was not written by this tool."""
        owned = set((self.status() or {}).get("files", []))
        for name in names:
            if (self.path / name).exists() and name not in owned:
                raise RunFolderError(f"{self.path / name} was not written by droopmpc; it is "
                                     "never overwritten: move it away first")

    def wrote(self, *names: str) -> None:
        owned = (self.status() or {}).get("files", [])
        new = [n for n in names if n not in owned]
        if new:
            self.set_status(files=[*owned, *new])

    def remove_own_files(self) -> None:
        """Delete the files this tool wrote here (for --restart), the marker last."""
        st = self.status() or {}
        for name in st.get("files", []):
            p = self.path / name
            if p.is_dir():
                for q in sorted(p.rglob("*"), reverse=True):
                    q.unlink() if q.is_file() else q.rmdir()
                p.rmdir()
            else:
                p.unlink(missing_ok=True)
        (self.path / self.MARKER).unlink(missing_ok=True)

    # -- the lock --------------------------------------------------------------------
    def check_not_in_use(self) -> None:
        """Refuse to read a folder a droopmpc process is writing (it holds the lock),
        as a writer is refused: a reader would see a run half made. Takes the lock
        shared for a moment; creates nothing."""
        try:
            fh = open(self.path / LOCK)  # noqa: SIM115 (closed below)
        except FileNotFoundError:
            return
        except OSError as exc:
            raise RunFolderError(io_message(exc, f"cannot read {self.path / LOCK}")) from None
        with fh:
            try:
                fcntl.flock(fh, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                pid = fh.read().strip() or "?"
                raise RunFolderError(f"{self.path} is in use by PID {pid} (another droopmpc "
                                     "process is writing it); wait for it or stop it"
                                     ) from None
            fcntl.flock(fh, fcntl.LOCK_UN)

    @contextlib.contextmanager
    def locked(self) -> Iterator[OwnedFolder]:
        """Hold the folder's exclusive lock (creating the folder if needed)."""
        self.check_ours()
        try:
            self._created = not self.path.exists()
            self.path.mkdir(parents=True, exist_ok=True)
            fh = open(self.path / LOCK, "a+")  # noqa: SIM115 (held for the whole run)
        except OSError as exc:
            raise RunFolderError(io_message(exc, f"cannot write to the output folder "
                                                 f"{self.path}")) from None
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            pid = fh.read().strip() or "?"
            fh.close()
            raise RunFolderError(f"{self.path} is in use by PID {pid} (another droopmpc "
                                 "process is writing it); wait for it or stop it") from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        self._lock_fh = fh
        try:
            self.check_ours()  # again, now that nobody else can change it
            yield self
        finally:
            self._lock_fh = None
            if self._created and self.status() is None:  # nothing of ours was written
                with contextlib.suppress(OSError):
                    (self.path / LOCK).unlink()
                    self.path.rmdir()
            fh.close()


class RunFolder(OwnedFolder):
    MARKER = "run.json"
    WHAT = "run"
    TABLES = ("steps.csv", "plant.csv.gz")

    def __init__(self, path: str | Path, schema: RunSchema | None = None):
        super().__init__(path)
        self._hash = {n: hashlib.sha256() for n in self.TABLES}
        self._schema = schema

    @property
    def schema(self) -> RunSchema:
        """The columns of this run's tables: those of the topology in its own
        config.toml (written before the first step)."""
        if self._schema is None:
            if not (self.path / "config.toml").is_file():
                raise RunFolderError(f"{self.path} has no config.toml: not a complete run "
                                     "folder")
            try:
                cfg = ExperimentConfig.from_run_folder(self.path)
            except ConfigError as exc:
                raise RunFolderError(f"{self.path / 'config.toml'}: {exc}") from None
            self._schema = RunSchema.of(cfg.topology)
        return self._schema

    @property
    def steps_file(self) -> Path:
        return self.path / "steps.csv"

    @property
    def plant_file(self) -> Path:
        return self.path / "plant.csv.gz"

    @property
    def checkpoint_dir(self) -> Path:
        return self.path / "checkpoint"

    def write_json(self, name: str, data: Any) -> None:
        atomic_write(self.path / name, json.dumps(data, indent=1, default=float).encode())

    # -- appending -----------------------------------------------------------------
    def _append(self, name: str, data: bytes) -> None:
        with open(self.path / name, "ab") as fh:
            fh.write(data)
        self._hash[name].update(data)

    def append_step(self, row: dict[str, Any], columns: tuple[str, ...]) -> None:
        new = not self.steps_file.exists() or self.steps_file.stat().st_size == 0
        self._append("steps.csv", csv_bytes([row], columns, header=new))

    def append_plant(self, table: dict[str, Any], n_rows: int) -> None:
        """Append one interval's plant rows: ``table`` maps every column of the run's
        :attr:`schema` (``plant_columns``), in order, to ``n_rows`` values or to one
        value held over the interval. Written as one gzip member."""
        if tuple(table) != self.schema.plant_columns:
            raise ValueError("plant table columns differ from the run's schema")
        new = not self.plant_file.exists() or self.plant_file.stat().st_size == 0
        self._append("plant.csv.gz", plant_member(table, n_rows, header=new))

    # -- checkpoint ----------------------------------------------------------------
    def save_checkpoint(self, k_done: int, fmu_state: bytes, fmu_time: float,
                        mpc_state: Any, extra: dict[str, Any]) -> None:
        d = self.checkpoint_dir
        d.mkdir(exist_ok=True)
        atomic_write(d / f"fmu_{k_done}.bin", fmu_state)
        buf = io.BytesIO()
        np.savez(buf, **mpc_state)  # named arrays only: read back with allow_pickle=False
        atomic_write(d / f"mpc_{k_done}.npz", buf.getvalue())
        meta = dict(k_done=k_done, fmu_time=fmu_time,
                    steps_bytes=self.steps_file.stat().st_size,
                    plant_bytes=self.plant_file.stat().st_size,
                    steps_sha256=self._hash["steps.csv"].hexdigest(),
                    plant_sha256=self._hash["plant.csv.gz"].hexdigest(), **extra)
        atomic_write(d / "checkpoint.json", json.dumps(meta).encode())
        for old in d.iterdir():
            if old.name != "checkpoint.json" and old.stem.split("_")[-1] != str(k_done):
                old.unlink(missing_ok=True)

    def steps_recorded(self) -> int:
        """The rows of steps.csv (0 if it is missing): the steps the tables hold."""
        try:
            with open(self.steps_file, "rb") as fh:
                return max(sum(1 for _ in fh) - 1, 0)
        except FileNotFoundError:
            return 0
        except OSError as exc:
            raise RunFolderError(io_message(exc, f"cannot read {self.steps_file}")) from None

    def verify_checkpoint(self) -> tuple[dict, bytes, Any] | None:
        """Check the checkpoint against the tables without changing anything.

        Returns (meta, FMU state, MPC plan state), or None when the run stopped before
        its first checkpoint (then it restarts from step 0). Raises RunFolderError
        naming what does not match."""
        d = self.checkpoint_dir
        meta_file = d / "checkpoint.json"
        fail = f"the checkpoint of {self.path} does not match its tables; nothing was changed"
        if not meta_file.is_file():
            return None
        try:
            meta = json.loads(meta_file.read_text())
            k = int(meta["k_done"])
            fmu_state = (d / f"fmu_{k}.bin").read_bytes()
            with np.load(io.BytesIO((d / f"mpc_{k}.npz").read_bytes()),
                         allow_pickle=False) as npz:
                mpc_state = {name: npz[name] for name in npz.files}
            sizes = {n: int(meta[f"{n.split('.')[0]}_bytes"]) for n in self.TABLES}
            digests = {n: meta[f"{n.split('.')[0]}_sha256"] for n in self.TABLES}
        except (OSError, KeyError, TypeError, ValueError, json.JSONDecodeError,
                EOFError, zipfile.BadZipFile) as exc:
            raise RunFolderError(f"the checkpoint in {d} is missing or damaged ({exc}); "
                                 "nothing was changed") from None
        kept: dict[str, bytes] = {}
        for name in self.TABLES:
            f = self.path / name
            try:
                with open(f, "rb") as fh:
                    data = fh.read(sizes[name])
            except OSError as exc:
                raise RunFolderError(f"{fail}: {name}: {exc.strerror}") from None
            if len(data) < sizes[name]:
                raise RunFolderError(f"{fail}: {name} has {len(data)} bytes, the checkpoint "
                                     f"claims {sizes[name]}")
            h = hashlib.sha256(data)
            if h.hexdigest() != digests[name]:
                raise RunFolderError(f"{fail}: the first {sizes[name]} bytes of {name} were "
                                     "changed since the checkpoint (SHA-256 differs)")
            kept[name] = data
            self._hash[name] = h
        # the digests match what was written, so the rows parse; still count them
        steps_text = kept["steps.csv"].decode()
        rows = max(steps_text.count("\n") - 1, 0)
        if k > 0 and (not steps_text.endswith("\n") or rows != k):
            raise RunFolderError(f"{fail}: steps.csv holds {rows} complete rows up to the "
                                 f"checkpoint, which claims k_done = {k}")
        try:
            members = _gzip_members_end(kept["plant.csv.gz"])
        except (ValueError, zlib.error) as exc:
            raise RunFolderError(f"{fail}: plant.csv.gz: {exc}") from None
        if len(members) != k:
            raise RunFolderError(f"{fail}: plant.csv.gz holds {len(members)} complete "
                                 f"intervals up to the checkpoint, which claims k_done = {k}")
        return meta, fmu_state, mpc_state

    def verify_complete(self, steps: int) -> None:
        """Check a complete run's tables: its last checkpoint is of step ``steps`` and
        the tables are exactly what it recorded, not a byte more or less (what
        validate and plot will read). RunFolderError naming what does not match."""
        verified = self.verify_checkpoint()
        k = int(verified[0]["k_done"]) if verified else 0
        if k != steps:
            raise RunFolderError(f"the complete run in {self.path} has its last checkpoint "
                                 f"at step {k} of {steps}; its tables cannot be trusted")
        for name in self.TABLES:
            size = int(verified[0][f"{name.split('.')[0]}_bytes"])
            actual = (self.path / name).stat().st_size
            if actual != size:
                raise RunFolderError(f"{self.path / name} has {actual} bytes where the "
                                     f"complete run recorded {size}; it was changed "
                                     "after the run ended")

    def cut_to_checkpoint(self, meta: dict | None) -> None:
        """Drop what a kill left beyond the (verified) checkpoint."""
        for name in self.TABLES:
            size = 0 if meta is None else int(meta[f"{name.split('.')[0]}_bytes"])
            f = self.path / name
            if meta is None:
                self._hash[name] = hashlib.sha256()
            if f.exists():
                with open(f, "r+b") as fh:
                    fh.truncate(size)
        for stray in list(self.path.glob("*.tmp")) + list(self.checkpoint_dir.glob("*.tmp")):
            stray.unlink(missing_ok=True)

    # -- reading -------------------------------------------------------------------
    def read_steps(self) -> pd.DataFrame:
        """``steps.csv``, checked against the schema (RunFolderError if damaged)."""
        if not self.steps_file.is_file():
            raise RunFolderError(f"{self.path} has no steps.csv: not a run folder")
        self.check_format()
        try:
            with open(self.steps_file, "rb") as fh:
                fh.seek(max(self.steps_file.stat().st_size - 1, 0))
                if fh.read(1) != b"\n":
                    raise TableError("its last row is cut (no line end)")
            df = pd.read_csv(self.steps_file)
            J = sum(1 for c in df.columns if re.fullmatch(r"w_PV_low_\d+", str(c)))
            return check_steps(df, J, name=str(self.steps_file), schema=self.schema)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError,
                TableError) as exc:
            raise RunFolderError(f"{self.steps_file} is damaged: {exc}") from None

    def read_plant(self, n_steps: int | None = None) -> pd.DataFrame:
        """``plant.csv.gz``, checked against the schema and the step count."""
        if not self.plant_file.is_file():
            raise RunFolderError(f"{self.path} has no plant.csv.gz: not a run folder")
        if n_steps is None:
            n_steps = len(self.read_steps())
        try:
            df = pd.read_csv(self.plant_file)
            return check_plant(df, n_steps, name=str(self.plant_file), schema=self.schema)
        except (OSError, EOFError, zlib.error, pd.errors.ParserError,
                pd.errors.EmptyDataError, UnicodeDecodeError, TableError) as exc:
            raise RunFolderError(f"{self.plant_file} is damaged or incomplete: {exc}") from None


class StudyFolder(OwnedFolder):
    MARKER = "study.json"
    WHAT = "study"


__all__ = ["OwnedFolder", "RunFolder", "StudyFolder",
           "atomic_write", "io_message"]
