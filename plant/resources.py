"""Where the FMU sources live: a checkout or an installed wheel.

In a checkout (and an editable install) they are the repository's top-level
``fmu/``. A wheel ships the same folder as package data of ``plant._fmu``
(``pyproject.toml`` maps it), found with :mod:`importlib.util` (the data
extracts likewise, by :func:`sitedata.data.find_data_dir`). The FMU is built
into ``build/fmu`` of a checkout, or into a per-user cache for an installed
package, whose own folder may be read-only; ``$DROOPMPC_BUILD_DIR`` overrides
both.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

from .models import DEFAULT, model

REPO_ROOT = Path(__file__).resolve().parent.parent
MODEL_IDENTIFIER = DEFAULT.folder  # the phasor plant, what a run is built from
# the source tree (fmu/): generic FMI layer and solvers apart from the models
CMAKE_LISTS = "CMakeLists.txt"


def sources(model_folder: str = MODEL_IDENTIFIER) -> dict[str, str]:
    """A model's C sources: the name in the FMU's flat sources/ (so any FMI tool can
    rebuild it) against the path in fmu/."""
    solver, folder = model(model_folder).solver, model_folder
    return {"fmi2Functions.c": "src/fmi2Functions.c", f"{solver}.c": f"src/{solver}.c",
            "solver_common.c": "src/solver_common.c", "ramps.c": "src/ramps.c",
            "uptime.c": "src/uptime.c", "model.c": f"{folder}/model.c",
            "model.h": "include/model.h", "ramps.h": "include/ramps.h",
            "uptime.h": "include/uptime.h", "internal.h": "include/internal.h",
            "solver.h": "include/solver.h", "config.h": f"{folder}/config.h"}


def description(model_folder: str = MODEL_IDENTIFIER) -> str:
    """A model's description in fmu/."""
    return f"{model_folder}/modelDescription.xml"


def config_parts(model_folder: str) -> str:
    """A model's parts of the generated config.h in fmu/ (plant.generate fills them in)."""
    return f"{model_folder}/config.parts.in"


SOURCES = sources()


def in_checkout() -> bool:
    """True when running from the repository (plain or editable install)."""
    return (REPO_ROOT / "pyproject.toml").is_file() and (REPO_ROOT / "fmu").is_dir()


def _resource(folder: str, package: str) -> Path:
    if in_checkout():
        return REPO_ROOT / folder
    return package_folder(package)


def package_folder(package: str) -> Path:
    """The folder of an installed data-only package (a namespace package: no
    __init__.py, so importlib.resources would give a MultiplexedPath)."""
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError(f"the package data {package} is missing: reinstall droopmpc")
    return Path(next(iter(spec.submodule_search_locations)))


def fmu_source_dir() -> Path:
    """The FMU's C sources, CMakeLists.txt and model description."""
    return _resource("fmu", "plant._fmu")


FMU_SOURCE_DIR = fmu_source_dir()


def default_build_dir() -> Path:
    """``$DROOPMPC_BUILD_DIR``, else ``build/fmu`` in a checkout, else the user cache
    (``$XDG_CACHE_HOME/droopmpc/fmu``, by default ``~/.cache/droopmpc/fmu``)."""
    if os.environ.get("DROOPMPC_BUILD_DIR"):
        return Path(os.environ["DROOPMPC_BUILD_DIR"])
    if in_checkout():
        return REPO_ROOT / "build" / "fmu"
    cache = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(cache) / "droopmpc" / "fmu"
