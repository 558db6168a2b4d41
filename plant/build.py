"""Build the plant FMU from the C sources in ``fmu/``.

The FMU is assembled in a temporary folder (model description plus flat
sources/), its binary compiled by ``fmu/CMakeLists.txt`` (CMake comes from PyPI,
the FMI headers from fmpy, so a fresh machine needs only a C compiler; libm is
linked, so the binary loads into any FMI host) and zipped. The result is cached
next to a digest of its sources and rebuilt only when a source file changes.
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

import fmpy

from microgrid import Topology

from . import generate, models
from .parameters import PlantDynamics
from .resources import (
    CMAKE_LISTS,
    FMU_SOURCE_DIR,
    MODEL_IDENTIFIER,
    default_build_dir,
    description,
    sources,
)


class PlantBuildError(RuntimeError):
    """The FMU could not be built; the message says why and what to do."""


def fmi_headers_dir() -> Path:
    """The FMI 2.0 headers (fmi2Functions.h ...) that fmpy ships."""
    return Path(__import__("fmpy").__file__).parent / "c-code"


def platform_dir() -> str:
    """``binaries/<platform>`` of the FMI 2.0 standard for this machine (e.g. linux64)."""
    return f"binaries/{fmpy.platform}"


def binary_name(identifier: str = MODEL_IDENTIFIER) -> str:
    """The file name of an FMU's binary: its modelIdentifier and this platform's suffix."""
    ext = {"windows": ".dll", "darwin": ".dylib"}.get(fmpy.system, ".so")
    return f"{identifier}{ext}"


def _model(model: str) -> str:
    try:
        return models.model(model).folder
    except ValueError as exc:
        raise PlantBuildError(str(exc)) from None


def source_digest(source_dir: Path = FMU_SOURCE_DIR, model: str = MODEL_IDENTIFIER) -> str:
    """SHA-256 over the model description, CMakeLists.txt and every C source, in a
    fixed order: the identity of a build (also stored in its serialized states)."""
    h = hashlib.sha256()
    for rel in [description(_model(model)), CMAKE_LISTS, *sources(model).values()]:
        path = Path(source_dir) / rel
        if not path.is_file():
            raise PlantBuildError(f"FMU source {path} is missing; is this a complete checkout "
                                  "or install?")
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
        raise PlantBuildError("cmake not found: install the project ('pip install .'), "
                              "which brings cmake from PyPI")
    return exe


def _compile(source_dir: Path, unzipdir: Path, log: Path, digest: str,
             identifier: str = MODEL_IDENTIFIER, model: str = MODEL_IDENTIFIER) -> None:
    """fmu/CMakeLists.txt: the binary ``identifier`` of ``model`` into
    unzipdir/binaries/<platform>."""
    cc = find_c_compiler()
    build_dir = unzipdir.parent / "cmake-build"
    configure = [_cmake(), "-S", str(source_dir), "-B", str(build_dir),
                 f"-DCMAKE_C_COMPILER={cc}", "-DCMAKE_BUILD_TYPE=Release",
                 f"-DFMI_HEADERS_DIR={fmi_headers_dir()}",
                 f"-DFMU_BINARIES_DIR={unzipdir / platform_dir()}",
                 f"-DMODEL_BUILD_ID={digest}", f"-DMODEL_IDENTIFIER={identifier}",
                 f"-DMODEL={model}", f"-DSOLVER={models.model(model).solver}"]
    with open(log, "w") as out:
        for cmd in (configure, [_cmake(), "--build", str(build_dir), "--config", "Release"]):
            out.write("$ " + " ".join(cmd) + "\n")
            out.flush()
            result = subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT)
            if result.returncode != 0:
                tail = log.read_text()[-3000:]
                raise PlantBuildError(f"building the FMU failed (full log: {log}):\n{tail}")
    binary = f"{platform_dir()}/{binary_name(identifier)}"
    if not (unzipdir / binary).is_file():
        raise PlantBuildError(f"the build made no {binary} (log: {log})")


def topology_sources(topology: Topology, dynamics: PlantDynamics | None = None,
                     build_dir: Path | None = None, source_dir: Path = FMU_SOURCE_DIR) -> Path:
    """A source tree for the microgrid ``topology`` beside the build cache: the
    generic sources and model.c of ``source_dir`` with the generated config.h and
    modelDescription.xml (the plant's shared values from ``dynamics``, default
    PlantDynamics()). Named by their digest; rewritten only when its content
    would change."""
    dynamics = dynamics or PlantDynamics()
    model = models.of(dynamics).folder
    src = sources(model)
    build_dir = Path(build_dir) if build_dir else default_build_dir()
    tree = build_dir / "topologies" / generate.digest(topology, dynamics)[:16]
    files = {rel: (Path(source_dir) / rel).read_bytes()
             for rel in [CMAKE_LISTS, *src.values()] if not rel.endswith("config.h")}
    files[src["config.h"]] = generate.config_header(topology, dynamics,
                                                    source_dir).encode()
    files[description(model)] = generate.model_description(topology, dynamics).encode()
    for rel, data in files.items():
        path = tree / rel
        if not path.is_file() or path.read_bytes() != data:
            path.parent.mkdir(parents=True, exist_ok=True)
            partial = path.with_suffix(path.suffix + ".part")
            partial.write_bytes(data)
            os.replace(partial, path)
    return tree


def build_fmu(build_dir: Path | None = None, force: bool = False,
              source_dir: Path = FMU_SOURCE_DIR, topology: Topology | None = None,
              model: str = MODEL_IDENTIFIER) -> Path:
    """Return the path of an up-to-date ``DroopMicrogrid.fmu``, building it if needed.

    ``topology``: the microgrid (:class:`microgrid.Topology`) whose FMU to build:
    ``DroopMicrogrid-<digest>.fmu``, from the generated sources
    (:func:`topology_sources`, the plant's default shared values), cached like the
    committed sources' ``DroopMicrogrid.fmu`` that is built without one.
    ``model``: the source folder of one of :data:`plant.models.MODELS`
    (``DroopMicrogrid``, the phasor plant; ``DroopMicrogridEMT``, the detailed
    plant), generated with its default parameters.
    Safe to call from several processes at once (a file lock serialises builds).
    """
    build_dir = Path(build_dir) if build_dir else default_build_dir()
    try:
        build_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PlantBuildError(f"cannot create the FMU build folder {build_dir}: {exc}") from None
    name = identifier = _model(model)
    dynamics = models.model(model).dynamics()
    if topology is not None:
        with open(build_dir / ".lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            source_dir = topology_sources(topology, dynamics, build_dir=build_dir,
                                          source_dir=source_dir)
        name = f"{model}-{generate.digest(topology, dynamics)[:16]}"
        identifier = generate.model_identifier(topology, dynamics)
    fmu_path = build_dir / f"{name}.fmu"
    stamp = build_dir / f"{name}.sha256"
    source_dir = Path(source_dir)
    digest = source_digest(source_dir, model)
    with open(build_dir / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not force and fmu_path.is_file() and stamp.is_file() and stamp.read_text() == digest:
            return fmu_path
        with tempfile.TemporaryDirectory(prefix="droopmpc-fmu-") as tmp:
            unzipdir = Path(tmp) / "fmu"
            (unzipdir / "sources").mkdir(parents=True)
            shutil.copy(source_dir / description(model), unzipdir / "modelDescription.xml")
            for file, rel in sources(model).items():
                shutil.copy(source_dir / rel, unzipdir / "sources" / file)
            _compile(source_dir, unzipdir, build_dir / f"{name}.build.log", digest, identifier,
                     model)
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
