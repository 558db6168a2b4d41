"""Build the plant FMU from the C sources in ``fmu/``.

The FMU is assembled in a temporary folder (model description plus sources),
compiled by CMake through :mod:`fmpy.build` (CMake comes from PyPI, so a fresh
machine needs only a C compiler) and zipped. The result is cached next to a
digest of its sources and rebuilt only when a source file changes.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

MODEL_IDENTIFIER = "DroopMicrogrid"
REPO_ROOT = Path(__file__).resolve().parent.parent
FMU_SOURCE_DIR = REPO_ROOT / "fmu"
SOURCE_FILES = ("model.h", "model.c", "solver.h", "solver.c", "fmi2.c")
WARNING_FLAGS = "-Wall -Wextra -Wpedantic -Werror"


class PlantBuildError(RuntimeError):
    """The FMU could not be built; the message says why and what to do."""


def default_build_dir() -> Path:
    """``$DROOPMPC_BUILD_DIR`` or ``build/fmu`` in the repository."""
    return Path(os.environ.get("DROOPMPC_BUILD_DIR", REPO_ROOT / "build" / "fmu"))


def source_digest(source_dir: Path = FMU_SOURCE_DIR) -> str:
    """SHA-256 over the model description and every C source, in a fixed order."""
    h = hashlib.sha256()
    for rel in ["modelDescription.xml", *(f"sources/{f}" for f in SOURCE_FILES)]:
        path = source_dir / rel
        if not path.is_file():
            raise PlantBuildError(f"FMU source {path} is missing; is this a complete checkout?")
        h.update(rel.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def find_c_compiler() -> str:
    """Path of the C compiler CMake will use, or a clear error."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)  # type: ignore[return-value]
    raise PlantBuildError(
        "no C compiler found (tried $CC, cc, gcc, clang): the plant FMU is built from C "
        "source. Install one, e.g. 'apt-get install gcc' on Debian/Ubuntu."
    )


def _cmake() -> str:
    exe = shutil.which("cmake", path=os.pathsep.join([str(Path(sys.executable).parent),
                                                      os.environ.get("PATH", "")]))
    if not exe:
        raise PlantBuildError("cmake not found: install the project ('pip install -e .'), "
                              "which brings cmake from PyPI")
    return exe


def _compile(unzipdir: Path, log: Path) -> None:
    from fmpy.build import create_cmake_settings

    find_c_compiler()
    build_dir = unzipdir.parent / "cmake-build"
    build_dir.mkdir()
    create_cmake_settings(unzipdir, build_dir, configuration="Release", all_warnings=True,
                          cmake_options={"CMAKE_C_FLAGS:STRING": WARNING_FLAGS})
    cmake_src = Path(__import__("fmpy").__file__).parent / "c-code"
    with open(log, "w") as out:
        for cmd in ([_cmake(), "-S", str(cmake_src), "-B", str(build_dir)],
                    [_cmake(), "--build", str(build_dir), "--target", "install",
                     "--config", "Release"]):
            out.write("$ " + " ".join(cmd) + "\n")
            out.flush()
            result = subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT)
            if result.returncode != 0:
                tail = log.read_text()[-3000:]
                raise PlantBuildError(f"building the FMU failed (full log: {log}):\n{tail}")


def build_fmu(build_dir: Path | None = None, force: bool = False,
              source_dir: Path = FMU_SOURCE_DIR) -> Path:
    """Return the path of an up-to-date ``DroopMicrogrid.fmu``, building it if needed.

    Safe to call from several processes at once (a file lock serialises builds).
    """
    build_dir = Path(build_dir) if build_dir else default_build_dir()
    try:
        build_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PlantBuildError(f"cannot create the FMU build folder {build_dir}: {exc}") from None
    fmu_path = build_dir / f"{MODEL_IDENTIFIER}.fmu"
    stamp = build_dir / f"{MODEL_IDENTIFIER}.sha256"
    source_dir = Path(source_dir)
    digest = source_digest(source_dir)
    with open(build_dir / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not force and fmu_path.is_file() and stamp.is_file() and stamp.read_text() == digest:
            return fmu_path
        with tempfile.TemporaryDirectory(prefix="droopmpc-fmu-") as tmp:
            unzipdir = Path(tmp) / "fmu"
            (unzipdir / "sources").mkdir(parents=True)
            shutil.copy(source_dir / "modelDescription.xml", unzipdir)
            for name in SOURCE_FILES:
                shutil.copy(source_dir / "sources" / name, unzipdir / "sources")
            _compile(unzipdir, build_dir / "build.log")
            partial = fmu_path.with_suffix(".fmu.part")
            with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
                for path in sorted(unzipdir.rglob("*")):
                    if path.is_file():
                        zf.write(path, path.relative_to(unzipdir).as_posix())
            os.replace(partial, fmu_path)
        stamp.write_text(digest)
    return fmu_path


def fmu_checksum(fmu_path: Path) -> str:
    """SHA-256 of the FMU file (recorded in the provenance of every run)."""
    return hashlib.sha256(Path(fmu_path).read_bytes()).hexdigest()
