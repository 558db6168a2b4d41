"""The package works outside the checkout: a wheel, a fresh venv, an empty folder.

The wheel is built from a copy of the tracked files and installed (without
dependencies, offline) into a new venv. The dependencies come from the
environment that runs the suite, whatever it is (the system Python, a venv, a
conda environment): its import path, less the checkout, is appended to the new
venv's as plain directories, so the new venv has numpy, fmpy, ... but never this
checkout's package (an editable install's finder lives in a .pth file of the
running environment, and .pth files of appended directories are not run). A 2-h
study then runs from an empty folder with a fresh per-user cache: the FMU
sources and data come from the installed package, the FMU is built into the
cache, and nothing is read from the checkout.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from plant.models import MODELS

REPO = Path(__file__).resolve().parent.parent


def _tracked_files() -> list[str]:
    res = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip("not a git checkout: the tracked files are unknown")
    return [f for f in res.stdout.splitlines() if (REPO / f).is_file()]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("wheel")
    src = base / "src"
    for rel in _tracked_files():
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / rel, src / rel)
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                          str(base / "dist"), str(src)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
    (whl,) = (base / "dist").glob("droopmpc-*.whl")
    return whl


@pytest.mark.slow
def test_the_wheel_carries_the_fmu_sources_and_the_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for rel in ("plant/templates/config.h.in", "plant/_fmu/CMakeLists.txt",
                "plant/_fmu/src/fmi2Functions.c",
                "plant/_fmu/include/model.h", "plant/_fmu/DroopMicrogrid/config.h",
                "plant/_fmu/DroopMicrogrid/modelDescription.xml",
                *(f"plant/_fmu/{m.folder}/{f}" for m in MODELS
                  for f in ("model.c", "config.parts.in")),
                "sitedata/_data/NOTICE.md", "sitedata/_data/nsrdb_golden_ghi_30min.csv.gz",
                "sitedata/_data/simbench_h0_load_15min.csv.gz"):
        assert rel in names, rel


def _dependency_dirs() -> list[str]:
    """The running interpreter's import path without the checkout and the standard
    library (the new venv has its own): where the project's dependencies are."""
    stdlib = {Path(sysconfig.get_paths()[k]).resolve() for k in ("stdlib", "platstdlib")}

    def in_stdlib(path: Path) -> bool:  # site-packages sits inside lib/pythonX.Y too
        return "site-packages" not in path.parts and any(
            path == s or s in path.parents for s in stdlib)

    keep = []
    for entry in sys.path:
        path = Path(entry or ".").resolve()
        if path.is_dir() and path != REPO and REPO not in path.parents and not in_stdlib(path):
            keep.append(str(path))
    return keep


def test_the_dependency_path_leaves_the_checkout_out():
    dirs = _dependency_dirs()
    assert dirs and not any(d == str(REPO) or d.startswith(str(REPO) + os.sep) for d in dirs)
    assert any(Path(d, "numpy").is_dir() for d in dirs)


@pytest.mark.slow
def test_an_installed_wheel_runs_a_study_from_an_empty_folder(wheel, tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py, exe = venv / "bin" / "python", venv / "bin" / "droopmpc"
    purelib = subprocess.run([str(py), "-c", "import sysconfig; "
                              "print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    Path(purelib, "zz_test_dependencies.pth").write_text("\n".join(_dependency_dirs()) + "\n")
    res = subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "--no-index", "-q",
                          str(wheel)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    home, work = tmp_path / "home", tmp_path / "empty"
    home.mkdir()
    work.mkdir()
    env = {k: v for k, v in os.environ.items()
           if k not in ("DROOPMPC_BUILD_DIR", "XDG_CACHE_HOME", "PYTHONPATH")}
    env["HOME"] = str(home)
    where = subprocess.run([str(py), "-c", "import plant, sitedata.data as d, "
                            "plant.build as b; print(plant.__file__); print(d.DATA_DIR); "
                            "print(b.FMU_SOURCE_DIR)"], cwd=work, env=env,
                           capture_output=True, text=True)
    assert where.returncode == 0, where.stderr
    for line in where.stdout.split():
        assert line.startswith(str(venv)), line  # the installed package, not the checkout
    res = subprocess.run([str(exe), "study", "--hours", "2", "--out", "out", "--quiet"],
                         cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    metrics = json.loads((work / "out" / "metrics.json").read_text())
    assert metrics["adaptive"]["hours"] == 2.0 and metrics["fixed"]["hours"] == 2.0
    # the FMU of the run's topology (the paper's), built into the default cache
    assert list((home / ".cache" / "droopmpc" / "fmu").glob("DroopMicrogrid-*.fmu"))
