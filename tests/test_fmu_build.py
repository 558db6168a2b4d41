"""The FMU as an artefact: it builds, validates, and matches its C variable table."""

from __future__ import annotations

import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from plant.build import FMU_SOURCE_DIR, PlantBuildError, build_fmu, find_c_compiler


def test_validate_fmu_reports_nothing(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_fmu_contains_binary_and_sources(fmu_path):
    names = zipfile.ZipFile(fmu_path).namelist()
    assert "binaries/linux64/DroopMicrogrid.so" in names
    assert {"sources/model.c", "sources/fmi2.c", "sources/solver.c"} <= set(names)


def test_sources_compile_warning_free_with_plain_gcc(tmp_path):
    """-Wall -Wextra -Wpedantic -Werror, outside CMake, as any FMI tool would."""
    cc = find_c_compiler()
    inc = Path(__import__("fmpy").__file__).parent / "c-code"
    src = FMU_SOURCE_DIR / "sources"
    cmd = [cc, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2", "-fPIC",
           "-shared", f"-I{inc}", "-o", str(tmp_path / "m.so"),
           *(str(src / f) for f in ("model.c", "solver.c", "fmi2.c")), "-lm"]
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""


def test_model_description_matches_c_variable_table(fmu_path):
    src = (FMU_SOURCE_DIR / "sources" / "model.c").read_text()
    enum = {k: int(v) for k, v in
            re.findall(r"(vr_\w+) = (\d+)", (FMU_SOURCE_DIR / "sources/model.h").read_text())}
    rows = re.findall(r'VAR\((vr_\w+), "(\w+)", T_(\w+), K_(\w+), \w+, ([^,]+), ([^)]+)\)', src)
    kinds = {"INPUT": "input", "PARAMETER": "parameter", "OUTPUT": "output"}
    c_table = {name: (enum[vr], typ.capitalize(), kinds[kind], float(lo), float(hi))
               for vr, name, typ, kind, lo, hi in rows}
    md = read_model_description(str(fmu_path))
    assert set(c_table) == {v.name for v in md.modelVariables}
    for v in md.modelVariables:
        vr, typ, causality, lo, hi = c_table[v.name]
        assert (v.valueReference, v.type, v.causality) == (vr, typ, causality), v.name
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit, f"{v.name} has no unit"
            if causality != "output":
                assert (float(v.min), float(v.max)) == (lo, hi), v.name
    assert md.defaultExperiment is not None


def test_build_is_cached_and_rebuilt_when_a_source_changes(tmp_path):
    src = tmp_path / "fmu"
    shutil.copytree(FMU_SOURCE_DIR, src)
    out = tmp_path / "out"
    first = build_fmu(out, source_dir=src)
    mtime = first.stat().st_mtime_ns
    assert build_fmu(out, source_dir=src).stat().st_mtime_ns == mtime
    model = src / "sources" / "model.c"
    model.write_text(model.read_text() + "\n/* changed */\n")
    assert build_fmu(out, source_dir=src).stat().st_mtime_ns != mtime


def test_missing_compiler_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CC", raising=False)
    with pytest.raises(PlantBuildError, match="no C compiler found"):
        find_c_compiler()


def test_missing_source_is_a_clear_error(tmp_path):
    with pytest.raises(PlantBuildError, match="missing"):
        build_fmu(tmp_path / "out", source_dir=tmp_path / "nowhere")


def test_declared_start_values_are_the_fmu_defaults(fmu_path):
    """What other FMI tools read as defaults is what the C code uses."""
    from plant import Plant

    md = read_model_description(str(fmu_path))
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    with Plant(fmu_path) as p:
        values = p.get(*(v.name for v in params))
    for v in params:
        assert values[v.name] == pytest.approx(float(v.start), rel=1e-15), v.name


def test_python_plant_defaults_are_the_fmu_start_values(fmu_path):
    """plant.parameters.PlantDynamics is the one Python copy of the FMU's defaults."""
    from dataclasses import asdict

    from plant.parameters import PlantDynamics

    starts = {v.name: float(v.start) for v in read_model_description(str(fmu_path)).modelVariables
              if v.causality == "parameter"}
    for name, value in asdict(PlantDynamics()).items():
        assert starts[name] == value, name
