"""FMI 2.0 to the letter, checked by a plain C host (tests/fmi_host.c) against the
paper's FMU, a generated four-unit FMU and the detailed plant: outputs in
initialization mode, the stop time, FMU states from instantiation on (fmusim's
save-and-restore round trip), fmi2SetDebugLogging, only FMI symbols exported, two
FMUs in one process; and the calls a careless host makes: NULL pointers, a double
fmi2FreeInstance, tiny steps, a NaN time, another FMU's state, a worker thread's
small stack. The same binaries rebuilt from their own sources/ by fmpy, and built
with AddressSanitizer and UndefinedBehaviorSanitizer, pass the same modes."""

from __future__ import annotations

import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from controller.instances import scaled_topology
from plant.build import binary_name, build_fmu, find_c_compiler, fmi_headers_dir, platform_dir
from plant.generate import model_identifier

HOST_SOURCE = Path(__file__).parent / "fmi_host.c"


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    """fmi_host.c compiled warning-free; -rdynamic exports its own solver_init, which
    an FMU that exported its internals would call instead of its own."""
    exe = tmp_path_factory.mktemp("host") / "fmi_host"
    return compile_host(exe)


def compile_host(exe: Path, *flags: str) -> Path:
    """No -lm: a binary that needs libm must say so itself."""
    res = subprocess.run([find_c_compiler(), "-std=c99", "-Wall", "-Wextra", "-Werror",
                          *flags, "-rdynamic", "-o", str(exe), str(HOST_SOURCE),
                          f"-I{fmi_headers_dir()}", "-ldl", "-lpthread"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return exe


class Binary:
    """An FMU unzipped: its shared library, GUID, and the battery's SoC output."""

    def __init__(self, fmu: Path, folder: Path):
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(folder)
        md = read_model_description(str(fmu))
        self.identifier = md.coSimulation.modelIdentifier
        self.lib = folder / platform_dir() / binary_name(self.identifier)
        self.guid = md.guid
        var = {v.name: v for v in md.modelVariables}
        battery = next(n[2:] for n in var if n.startswith("x_") and var[n].causality == "output")
        self.soc = str(var[f"x_{battery}"].valueReference)
        self.x_0 = float(var[f"x_0_{battery}"].start)


@pytest.fixture(scope="module")
def fmus(fmu_path, detailed_fmu, tmp_path_factory) -> dict[str, Binary]:
    four = build_fmu(tmp_path_factory.mktemp("fmu4"), force=True, topology=scaled_topology(2, 2))
    root = tmp_path_factory.mktemp("unzipped")
    return {"paper": Binary(fmu_path, root / "paper"), "four units": Binary(four, root / "four"),
            "detailed": Binary(detailed_fmu, root / "detailed")}


WHICH = ["paper", "four units", "detailed"]


def run(host: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(host), *args], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("which", WHICH)
def test_outputs_are_computed_in_initialization_mode(host, fmus, which):
    b = fmus[which]
    res = run(host, "init", str(b.lib), b.guid, b.soc, repr(b.x_0))
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.parametrize("which", WHICH)
def test_a_step_past_the_stop_time_is_refused(host, fmus, which):
    b = fmus[which]
    res = run(host, "stop", str(b.lib), b.guid)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "would pass the stop time 10" in res.stderr


@pytest.mark.parametrize("which", WHICH)
def test_fmu_states_from_instantiation_on_and_restored_elsewhere(host, fmus, which):
    b = fmus[which]
    res = run(host, "state", str(b.lib), b.guid, b.soc)
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.parametrize("which", WHICH)
def test_debug_logging_switches_the_categories(host, fmus, which):
    b = fmus[which]
    res = run(host, "logging", str(b.lib), b.guid)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "unknown log category 'logNoSuchCategory'" in res.stderr


@pytest.mark.parametrize("which", WHICH)
def test_only_fmi_functions_are_exported(fmus, which):
    nm = subprocess.run(["nm", "-D", "--defined-only", str(fmus[which].lib)],
                        capture_output=True, text=True, check=True).stdout
    names = [line.split()[-1] for line in nm.splitlines() if line.strip()]
    assert names and all(n.startswith("fmi2") for n in names), names


def test_two_fmus_in_one_process_step_interleaved(host, fmus):
    a, b = fmus["paper"], fmus["four units"]
    res = run(host, "two", str(a.lib), a.guid, a.soc, str(b.lib), b.guid, b.soc)
    assert res.returncode == 0, res.stdout + res.stderr
    res = run(host, "two", str(b.lib), b.guid, b.soc, str(a.lib), a.guid, a.soc)
    assert res.returncode == 0, res.stdout + res.stderr


def test_each_microgrid_has_its_own_model_identifier(fmus):
    """The paper's FMU keeps DroopMicrogrid; another microgrid gets its own name, so a
    host that tells FMUs apart by modelIdentifier (FMI++ caches them by it) or links
    two source FMUs into one program never mixes them up."""
    assert fmus["paper"].identifier == "DroopMicrogrid"
    four = fmus["four units"].identifier
    assert four.startswith("DroopMicrogrid_") and four.isidentifier()
    assert fmus["four units"].lib.is_file() and fmus["four units"].lib.stem == four
    assert model_identifier(scaled_topology(2, 1)) not in (four, "DroopMicrogrid")
    assert model_identifier(scaled_topology(2, 2)) == four


@pytest.mark.parametrize("which", WHICH)
def test_null_pointers_and_a_freed_instance_are_refused(host, fmus, which):
    b = fmus[which]
    res = run(host, "null", str(b.lib), b.guid)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "1 values but the value reference array is NULL" in res.stderr


@pytest.mark.parametrize("which", WHICH)
def test_tiny_steps_are_taken_and_a_nan_time_is_refused(host, fmus, which):
    b = fmus[which]
    res = run(host, "tiny", str(b.lib), b.guid, b.soc)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "communication point nan does not match" in res.stderr


def test_another_fmus_state_is_refused(host, fmus):
    a, b = fmus["paper"], fmus["detailed"]
    for x, y in ((a, b), (b, a)):
        res = run(host, "foreign", str(x.lib), x.guid, str(y.lib), y.guid)
        assert res.returncode == 0, res.stdout + res.stderr
        assert "not a state of this FMU" in res.stderr


@pytest.mark.parametrize("which", WHICH)
def test_a_run_with_states_fits_a_64_kib_thread_stack(host, fmus, which):
    b = fmus[which]
    res = run(host, "stack", str(b.lib), b.guid, "64")
    assert res.returncode == 0, res.stdout + res.stderr


def _modes(binary: Binary) -> list[tuple[str, ...]]:
    return [("init", binary.guid, binary.soc, repr(binary.x_0)), ("stop", binary.guid),
            ("state", binary.guid, binary.soc), ("logging", binary.guid),
            ("null", binary.guid), ("tiny", binary.guid, binary.soc)]


@pytest.mark.slow
@pytest.mark.parametrize("which", ["paper", "detailed"])
def test_rebuilt_from_its_sources_by_fmpy_it_exports_and_behaves_the_same(
        host, fmus, which, tmp_path):
    """What a host on another platform does: fmpy.build.build_platform_binary on the
    FMU's own sources/. The sources hide everything but the FMI functions; libm is the
    builder's to link on Linux (a C source cannot record it for GNU ld), given here as
    docs/plant.md says."""
    from fmpy.build import build_platform_binary

    b = fmus[which]
    unzipped = tmp_path / "fmu"
    shutil.copytree(b.lib.parents[2], unzipped)
    shutil.rmtree(unzipped / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(unzipped, build_dir=tmp_path / "build",
                          cmake_options={"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm"})
    lib = unzipped / platform_dir() / binary_name(b.identifier)
    nm = subprocess.run(["nm", "-D", "--defined-only", str(lib)],
                        capture_output=True, text=True, check=True).stdout
    names = [line.split()[-1] for line in nm.splitlines() if line.strip()]
    assert names and all(n.startswith("fmi2") for n in names), names
    for mode in _modes(b):
        res = run(host, mode[0], str(lib), *mode[1:])
        assert res.returncode == 0, (mode, res.stdout + res.stderr)


@pytest.mark.slow
@pytest.mark.parametrize("which", ["paper", "detailed"])
def test_every_mode_is_clean_under_address_and_undefined_behaviour_sanitizers(
        fmus, which, tmp_path):
    """Both plants' sources and the host built with -fsanitize=address,undefined (no
    recovery): an out-of-bounds read, a use after free, a leak or undefined behaviour in
    any mode fails it."""
    b = fmus[which]
    flags = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g", "-O1"]
    sources = b.lib.parents[2] / "sources"
    lib = tmp_path / binary_name(b.identifier)
    res = subprocess.run([find_c_compiler(), "-std=c99", "-shared", "-fPIC", *flags,
                          "-DMODEL_BUILD_ID=\"asan\"", f"-I{sources}", f"-I{fmi_headers_dir()}",
                          "-o", str(lib), *map(str, sorted(sources.glob("*.c"))), "-lm"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    exe = compile_host(tmp_path / "fmi_host_asan", *flags)
    env = {**os.environ, "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0",
           "UBSAN_OPTIONS": "print_stacktrace=1"}
    for mode in _modes(b):
        res = subprocess.run([str(exe), mode[0], str(lib), *mode[1:]], capture_output=True,
                             text=True, timeout=300, env=env)
        assert res.returncode == 0, (mode, res.stdout + res.stderr[-3000:])
        assert "runtime error" not in res.stderr and "Sanitizer" not in res.stderr, mode
