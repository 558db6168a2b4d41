"""FMI 2.0 to the letter, checked by a plain C host (tests/fmi_host.c) against the
paper's FMU and a generated four-unit FMU: outputs in initialization mode, the
stop time, FMU states from instantiation on (fmusim's save-and-restore round
trip), fmi2SetDebugLogging, only FMI symbols exported, and two FMUs in one
process."""

from __future__ import annotations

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
    res = subprocess.run([find_c_compiler(), "-std=c99", "-Wall", "-Wextra", "-Werror",
                          "-rdynamic", "-o", str(exe), str(HOST_SOURCE),
                          f"-I{fmi_headers_dir()}", "-ldl"], capture_output=True, text=True)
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
def fmus(fmu_path, tmp_path_factory) -> dict[str, Binary]:
    four = build_fmu(tmp_path_factory.mktemp("fmu4"), force=True, topology=scaled_topology(2, 2))
    root = tmp_path_factory.mktemp("unzipped")
    return {"paper": Binary(fmu_path, root / "paper"), "four units": Binary(four, root / "four")}


def run(host: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(host), *args], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("which", ["paper", "four units"])
def test_outputs_are_computed_in_initialization_mode(host, fmus, which):
    b = fmus[which]
    res = run(host, "init", str(b.lib), b.guid, b.soc, repr(b.x_0))
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.parametrize("which", ["paper", "four units"])
def test_a_step_past_the_stop_time_is_refused(host, fmus, which):
    b = fmus[which]
    res = run(host, "stop", str(b.lib), b.guid)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "would pass the stop time 10" in res.stderr


@pytest.mark.parametrize("which", ["paper", "four units"])
def test_fmu_states_from_instantiation_on_and_restored_elsewhere(host, fmus, which):
    b = fmus[which]
    res = run(host, "state", str(b.lib), b.guid, b.soc)
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.parametrize("which", ["paper", "four units"])
def test_debug_logging_switches_the_categories(host, fmus, which):
    b = fmus[which]
    res = run(host, "logging", str(b.lib), b.guid)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "unknown log category 'logNoSuchCategory'" in res.stderr


@pytest.mark.parametrize("which", ["paper", "four units"])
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
