"""The FMU as an artefact: it builds, validates, and matches its C variable table."""

from __future__ import annotations

import re
import shutil
import subprocess
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from plant.build import (
    PlantBuildError,
    binary_name,
    build_fmu,
    find_c_compiler,
    fmi_headers_dir,
    platform_dir,
)
from plant.models import MODELS
from plant.resources import FMU_SOURCE_DIR, SOURCES


def test_validate_fmu_reports_nothing(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_fmu_contains_binary_and_sources(fmu_path):
    names = zipfile.ZipFile(fmu_path).namelist()
    assert f"{platform_dir()}/{binary_name()}" in names
    assert {f"sources/{f}" for f in SOURCES} <= set(names)
    md = read_model_description(str(fmu_path))
    listed = set(md.buildConfigurations[0].sourceFileSets[0].sourceFiles)
    assert listed == {f for f in SOURCES if f.endswith(".c")}


@pytest.mark.slow
def test_sources_compile_warning_free_with_plain_gcc(tmp_path):
    """-Wall -Wextra -Wpedantic -Werror, outside CMake, as any FMI tool would."""
    cc = find_c_compiler()
    with zipfile.ZipFile(build_fmu(tmp_path / "b")) as zf:  # the FMU's flat sources/
        zf.extractall(tmp_path / "fmu")
    src = tmp_path / "fmu" / "sources"
    cmd = [cc, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2", "-fPIC",
           "-shared", f"-I{fmi_headers_dir()}", f"-I{src}", "-o", str(tmp_path / "m.so"),
           *(str(src / f) for f in SOURCES if f.endswith(".c")), "-lm"]
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""


def test_model_description_matches_c_variable_table(fmu_path):
    """The FMU's model description against the C variable table it was compiled with
    (config.h's MODEL_VARIABLES): names, value references, types, causalities and
    accepted ranges."""
    src = (FMU_SOURCE_DIR / SOURCES["config.h"]).read_text()
    enum = {k: int(v) for k, v in re.findall(r"(vr_\w+) = (\d+)", src)}
    rows = re.findall(r'ENTRY\((vr_\w+), "(\w+)", T_(\w+), K_(\w+), [\w\[\]]+, ([^,]+), '
                      r'([^)]+)\)', src)
    assert len(rows) == len(enum) > 50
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


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.folder)
def test_the_committed_config_and_model_description_are_the_generators(tmp_path, model):
    """fmu/<model>/config.h and modelDescription.xml are plant.generate's output for
    the paper's topology with the model's default parameters: regenerated, they are
    byte for byte the same."""
    from microgrid import paper
    from plant.generate import write_sources

    write_sources(tmp_path, paper(), model.dynamics())
    for name in ("config.h", "modelDescription.xml"):
        assert (tmp_path / name).read_text() == (
            FMU_SOURCE_DIR / model.folder / name).read_text(), (
            f"{name} is out of date: run python scripts/regenerate_fmu_sources.py")


@pytest.mark.slow
def test_build_is_cached_and_rebuilt_when_a_source_changes(tmp_path):
    src = tmp_path / "fmu"
    shutil.copytree(FMU_SOURCE_DIR, src)
    out = tmp_path / "out"
    first = build_fmu(out, source_dir=src)
    mtime = first.stat().st_mtime_ns
    assert build_fmu(out, source_dir=src).stat().st_mtime_ns == mtime
    model = src / SOURCES["model.c"]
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
    from plant import FMUPlant

    md = read_model_description(str(fmu_path))
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    with FMUPlant(fmu_path) as p:
        values = p.get(*(v.name for v in params))
    for v in params:
        assert values[v.name] == pytest.approx(float(v.start), rel=1e-15), v.name


def test_python_plant_defaults_are_the_fmu_start_values(fmu_path):
    """The paper's unit records and plant.parameters.PlantDynamics are the one
    Python copy of the FMU's defaults and accepted ranges: every parameter of the
    FMU is one of their fields, <field> or <field>_<unit>, with its start value."""
    from dataclasses import asdict

    from microgrid import paper
    from plant.parameters import PlantDynamics, unit_parameters

    md = read_model_description(str(fmu_path)).modelVariables
    starts = {v.name: float(v.start) for v in md if v.causality == "parameter"}
    ranges = {v.name: (float(v.min), float(v.max)) for v in md if v.causality == "parameter"}
    python = dict(asdict(PlantDynamics()))
    declared = {n: (d.lo, d.hi) for n, d in PlantDynamics.declared().items()}
    for u in paper().units:
        for name, d in unit_parameters(u).items():
            python[f"{name}_{u.name}"] = getattr(u, name)
            declared[f"{name}_{u.name}"] = (d.lo, d.hi)
    assert python == starts and declared == ranges


HOST = r"""
/* A minimal FMI 2.0 co-simulation host in plain C, linked WITHOUT libm: it loads
 * the binary with RTLD_NOW, so an undefined symbol (sincos, atan2 ...) fails. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c,
                   fmi2String m, ...) {
    (void)e; (void)n; fprintf(stderr, "[%d %s] %s\n", s, c, m);
}

#define GET(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 3; }

int main(int argc, char **argv) {
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vr[2] = {200, 201};
    fmi2Real v[2];
    void *lib;
    fmi2Component c;
    if (argc != 4) return 2;
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 4; }
    {
        GET(fmi2Instantiate) GET(fmi2SetupExperiment) GET(fmi2EnterInitializationMode)
        GET(fmi2ExitInitializationMode) GET(fmi2DoStep) GET(fmi2GetReal) GET(fmi2Terminate)
        GET(fmi2FreeInstance)
        c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], argv[3], &cb, fmi2False, fmi2False);
        if (!c) return 5;
        if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return 6;
        if (fmi2EnterInitializationMode(c) != fmi2OK) return 7;
        if (fmi2ExitInitializationMode(c) != fmi2OK) return 8;
        if (fmi2DoStep(c, 0.0, 1.0, fmi2True) != fmi2OK) return 9;
        if (fmi2GetReal(c, vr, 2, v) != fmi2OK) return 10;
        printf("%.17g %.17g\n", v[0], v[1]);
        fmi2Terminate(c);
        fmi2FreeInstance(c);
    }
    return 0;
}
"""


def _plain_c_host_powers(fmu, tmp_path) -> tuple[float, float]:
    """p_F, p_B after a 1-s step from the default start, as HOST (compiled without
    libm) reads them from the FMU's binary."""
    cc = find_c_compiler()
    (tmp_path / "host.c").write_text(HOST)
    exe = tmp_path / "host"
    res = subprocess.run([cc, "-std=c99", "-Wall", "-o", str(exe), str(tmp_path / "host.c"),
                          f"-I{fmi_headers_dir()}", "-ldl"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    nm = subprocess.run(["nm", "-u", str(exe)], capture_output=True, text=True).stdout
    assert "sin" not in nm  # the host itself does not pull in libm
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(tmp_path / "fmu")
    md = read_model_description(str(fmu))
    binary = binary_name(md.coSimulation.modelIdentifier)
    res = subprocess.run([str(exe), str(tmp_path / "fmu" / platform_dir() / binary),
                          md.guid, (tmp_path / "fmu").as_uri()], capture_output=True, text=True)
    assert res.returncode == 0, (res.returncode, res.stderr)
    p_F, p_B = map(float, res.stdout.split())
    return p_F, p_B


def test_the_binary_loads_into_a_plain_c_host_without_libm(fmu_path, tmp_path):
    """The Compliance Checker could not load the FMU (undefined symbol: sincos): the
    binary had no DT_NEEDED entry for libm and loaded only into hosts that had it."""
    p_F, p_B = _plain_c_host_powers(fmu_path, tmp_path)
    assert abs(p_F) < 1e-12 and abs(p_B) < 1e-12  # the default start: no load, no setpoints


def test_the_detailed_binary_loads_into_a_plain_c_host_and_agrees_with_fmpy(detailed_fmu,
                                                                         tmp_path):
    """The detailed plant in the same host: what it reads after the 1-s step is what
    fmpy reads (with no load the battery carries the lines' losses of the PCC
    capacitor's reactive current, so p_B is small but not zero)."""
    from plant import FMUPlant

    p_F, p_B = _plain_c_host_powers(detailed_fmu, tmp_path)
    with FMUPlant(detailed_fmu) as p:
        p.step_to(1.0)
        ref = p.get("p_F", "p_B")
    assert (p_F, p_B) == (ref["p_F"], ref["p_B"])
    assert p_F == 0.0 and 0.0 < p_B < 1e-2  # the FC is off by default


@pytest.mark.slow
def test_a_new_c_model_is_a_folder_and_one_declaration(tmp_path, monkeypatch, fmu_path,
                                                        base_inputs):
    """A model folder under another name (here the phasor model's model.c and
    config parts, copied) and one Model declaration: its sources are generated,
    it builds for the paper's and for a generated microgrid, passes fmpy's
    validation and, holding the phasor plant's equations, steps exactly as it."""
    from dataclasses import dataclass

    import numpy as np

    from microgrid import Topology, paper
    from plant import FMUPlant, models
    from plant.generate import write_sources
    from plant.parameters import PlantDynamics

    src = tmp_path / "fmu"
    shutil.copytree(FMU_SOURCE_DIR, src)
    (src / "Copy").mkdir()
    for name in ("model.c", "config.parts.in", "readme.md"):
        shutil.copy(src / "DroopMicrogrid" / name, src / "Copy" / name)

    @dataclass(frozen=True)
    class CopyDynamics(PlantDynamics):
        """The copy's parameters: its own class, by which the generator knows it."""

    monkeypatch.setattr(models, "MODELS", (*models.MODELS, models.Model(
        "copy", "Copy", "solver", CopyDynamics, (5, 1, 5))))

    write_sources(src / "Copy", paper(), CopyDynamics(), source_dir=src)
    fmu = build_fmu(tmp_path / "build", source_dir=src, model="Copy")
    assert validate_fmu(str(fmu)) == []
    assert read_model_description(str(fmu)).coSimulation.modelIdentifier == "Copy"
    outputs = ("p_F", "p_B", "mu", "x_B", "E_PV")
    with FMUPlant(fmu, inputs=base_inputs) as a, FMUPlant(fmu_path, inputs=base_inputs) as b:
        for p in (a, b):
            p.set(u_F=1.6, chi_B=2.0)
            p.step_to(20.0)
        np.testing.assert_array_equal(a.get_vector(outputs), b.get_vector(outputs))
    tables = paper().to_tables()
    tables.append({**tables[-1], "name": "B2"})
    bigger = build_fmu(tmp_path / "build", source_dir=src, model="Copy",
                       topology=Topology.from_tables(tables))
    assert read_model_description(str(bigger)).coSimulation.modelIdentifier.startswith("Copy_")
    assert validate_fmu(str(bigger)) == []


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.folder)
def test_model_c_takes_each_units_role_from_its_data(model):
    """No model.c tells a fuel cell from a battery by its position: no unit index
    compared with or offset by N_FC, no unit loop that starts there; loops over
    the switched units count their own index (0 .. N_FC - 1) and look the unit up
    in the generated role tables."""
    code = re.sub(r"/\*.*?\*/", "", (FMU_SOURCE_DIR / model.folder / "model.c").read_text(),
                  flags=re.S)
    for pattern in (r"-\s*N_FC\b", r"=\s*N_FC\s*;", r"\bis_fc\b",
                    r"return\s+\w+\s*<\s*N_FC"):
        assert not re.search(pattern, code), (model.folder, pattern)
    assert "UNIT_SWITCH" in code and "UNIT_STORE" in code


def test_the_role_tables_are_the_topologys():
    """config.h's role tables for a topology: every unit has one role, the switched
    and storage units' tables invert them, and REF is the first storage unit."""
    from cosim.config import ExperimentConfig
    from plant.generate import config_header

    four_units = FMU_SOURCE_DIR.parent / "examples" / "four_units.toml"
    topology = ExperimentConfig.from_toml(four_units).topology
    text = config_header(topology)

    def table(name):
        found = re.search(rf"#define {name} \{{([^}}]*)\}}", text)
        return [int(v) for v in found.group(1).split(",")]
    switch, store = table("UNIT_SWITCH"), table("UNIT_STORE")
    units = topology.units
    assert [s >= 0 for s in switch] == [u.switched for u in units]
    assert [s >= 0 for s in store] == [u.stores for u in units]
    assert [units[i].name for i in table("SWITCHED_UNITS")] == [u.name for u in topology.switched]
    assert [units[i].name for i in table("STORAGE_UNITS")] == [u.name for u in topology.storage]
    assert all(switch[i] == f for f, i in enumerate(table("SWITCHED_UNITS")))
    assert all(store[i] == b for b, i in enumerate(table("STORAGE_UNITS")))
    ref = int(re.search(r"#define REF (\d+)", text).group(1))
    assert units[ref] is topology.storage[0]
