"""The virtual lab and the served controller as separate processes on 127.0.0.1,
on an accelerated clock:

- over a clean link a 12-h served run makes the decisions of ``droopmpc run`` on
  the same configuration: bit for bit over OPC UA (Doubles), and over the paper's
  integer Modbus map to what its register steps allow;
- a kill -9 of either process and a restart continue the run, bit for bit;
- every fault the lab is told to commit gives its event, and no interval of the
  plant goes without setpoints.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cli_inprocess import droopmpc

from cosim.config import ExperimentConfig
from cosim.studies.closed_loop import run
from plant.signalmap import needs

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "cosim.cli"]
HOURS = 12
SPEED = 3600        # one 30-min interval per half wall second
# where the lab holds every boundary for the controller, its clock need not keep
# the controller's pace: it steps an interval as fast as it computes it, and the
# controller (at SPEED, its deadline 0.9 of an interval) takes the jump from
# boundary to boundary as the plant's clock (clock_tolerance_s)
HELD = 1e5
DECISIONS = ["u_F", "u_B", "u_PV", "delta_F", "chi_F", "chi_B"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bench_file(tmp: Path, **serve) -> Path:
    """The shipped paper map with a [serve] table for a loaded test machine: most
    of the (accelerated) interval for reading, solving and writing."""
    table = {"deadline": 0.9, "max_age_s": 0.5, "clock_tolerance_s": 60.0, **serve}
    f = tmp / "bench.toml"
    f.write_text("[serve]\n" + "".join(f"{k} = {v}\n" for k, v in table.items()) +
                 (ROOT / "examples" / "bench" / "paper.toml").read_text())
    return f


def lab(bench: Path, protocol: str, port: int, out: Path | None = None, hold: float = 20.0,
        faults: Path | None = None, hours: float = HOURS, model: str = "phasor",
        speed: float = SPEED) -> subprocess.Popen:
    args = [*CLI, "plant-serve", "--bench", str(bench), "--protocol", protocol, "--port",
            str(port), "--hours", str(hours), "--speed", str(speed), "--hold", str(hold),
            "--model", model, "--quiet"]
    if out is not None:
        args += ["--out", str(out)]
    if faults is not None:
        args += ["--faults", str(faults)]
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 60
    while time.monotonic() < end:   # up when its port answers
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return p
        if p.poll() is not None:
            raise AssertionError(f"plant-serve ended: {p.communicate()}")
        time.sleep(0.05)
    p.kill()
    raise AssertionError("plant-serve did not start listening")


def serve(bench: Path, protocol: str, port: int, out: Path, hours: float = HOURS
          ) -> subprocess.Popen:
    return subprocess.Popen([*CLI, "serve", "--bench", str(bench), "--protocol", protocol,
                             "--port", str(port), "--hours", str(hours), "--speed",
                             str(SPEED), "--configuration", "adaptive", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(*procs: subprocess.Popen, timeout: float = 180) -> list[tuple[int, str, str]]:
    out = []
    for p in procs:
        o, e = p.communicate(timeout=timeout)
        out.append((p.returncode, o, e))
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """``droopmpc run`` of the same configuration: what the served runs must equal."""
    out = tmp_path_factory.mktemp("run") / "adaptive"
    run(ExperimentConfig().with_hours(HOURS), "adaptive", out)
    return out


def test_served_runs_make_the_decisions_of_run(tmp_path, reference):
    bench = bench_file(tmp_path, clock_tolerance_s=3600.0)
    ports = {"opcua": free_port(), "modbus": free_port()}
    labs = {p: lab(bench, p, ports[p], tmp_path / f"lab-{p}", speed=HELD) for p in ports}
    served = {p: serve(bench, p, ports[p], tmp_path / f"served-{p}") for p in ports}
    for p in ports:
        for code, o, e in finish(served[p], labs[p]):
            assert code == 0 and "Traceback" not in e, (p, o, e)
    want = pd.read_csv(reference / "steps.csv")
    plant = pd.read_csv(reference / "plant.csv.gz")
    # OPC UA carries doubles: the same decisions, measurements and plant, bit for bit
    got = pd.read_csv(tmp_path / "served-opcua" / "steps.csv")
    for c in [*DECISIONS, "x_measured_B", "objective", "path"]:
        assert (got[c].values == want[c].values).all(), c
    lab_plant = pd.read_csv(tmp_path / "lab-opcua" / "plant.csv.gz")
    assert list(lab_plant.columns) == list(plant.columns)
    for c in plant.columns:
        assert np.array_equal(lab_plant[c].values, plant[c].values), c
    # Modbus: the SoC arrives rounded to 1e-4 pu h, setpoints leave rounded to 1e-3 pu
    # and gains to 2e-3. Each rounding moves the next state a little (a setpoint off by
    # 5e-4 pu for 0.5 h moves the SoC by 2.5e-4 pu h, and the MPC answers the moved
    # state), so the continuous decisions drift by a few steps of the registers while
    # the on/off decisions stay. Measured over the 24 steps (2026-12-22): u 9.2e-4 pu,
    # chi 1.1e-2, SoC 1.0e-3 pu h, end energies 4.3e-4 pu h; the bounds are 5x that
    got = pd.read_csv(tmp_path / "served-modbus" / "steps.csv")
    assert (got["delta_F"].values == want["delta_F"].values).all()
    assert np.max(np.abs(got["x_measured_B"] - want["x_measured_B"])) <= 5e-3
    for c, tol in (("u_F", 5e-3), ("u_B", 5e-3), ("u_PV", 5e-3), ("chi_F", 0.06),
                   ("chi_B", 0.06)):
        assert np.max(np.abs(got[c] - want[c])) <= tol, c
    lab_plant = pd.read_csv(tmp_path / "lab-modbus" / "plant.csv.gz")
    for e in ("E_F", "E_PV", "E_B", "E_shed"):
        assert abs(lab_plant[e].iloc[-1] - plant[e].iloc[-1]) <= 2.5e-3, e
    sv = json.loads((tmp_path / "served-modbus" / "metrics.json").read_text())
    assert sv["faults"] == {}
    # with the lab's record, the served run is a run: its figure, and the
    # synchronized-motion check, which over OPC UA equals the simulated run's
    served = tmp_path / "served-opcua"
    lab_table = str(tmp_path / "lab-opcua" / "plant.csv.gz")
    assert droopmpc("plot", str(served), "--plant", lab_table).returncode == 0
    assert (served / "fig3.png").is_file()
    assert droopmpc("validate", str(served), "--plant", lab_table).returncode == 0
    assert droopmpc("validate", str(reference)).returncode == 0
    assert (served / "validation.md").read_text() == (reference / "validation.md").read_text()
    bare = droopmpc("validate", str(served))
    assert bare.returncode == 2 and "give the plant's own record with --plant" in bare.stderr


def _steps_done(folder: Path) -> int:
    try:
        return int(json.loads((folder / "serve.json").read_text()).get("steps_done", 0))
    except (OSError, ValueError):
        return 0


def _wait(cond, timeout=120.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError("timed out")


def test_kill_9_of_either_process_and_a_restart_continue_bit_for_bit(tmp_path, reference):
    bench, port = bench_file(tmp_path, clock_tolerance_s=3600.0), free_port()
    lab_dir, out = tmp_path / "lab", tmp_path / "served"
    the_lab = lab(bench, "opcua", port, lab_dir, hold=60.0, speed=HELD)
    s = serve(bench, "opcua", port, out)
    _wait(lambda: _steps_done(out) >= 5)
    os.kill(s.pid, signal.SIGKILL)          # the controller, between two steps or in one
    s.wait()
    s = serve(bench, "opcua", port, out)
    _wait(lambda: _steps_done(out) >= 12)
    os.kill(the_lab.pid, signal.SIGKILL)    # the plant, holding a boundary or in an interval
    the_lab.wait()
    the_lab = lab(bench, "opcua", port, lab_dir, hold=60.0, speed=HELD)
    for code, o, e in finish(s, the_lab):
        assert code == 0 and "Traceback" not in e, (o, e)
    got, want = pd.read_csv(out / "steps.csv"), pd.read_csv(reference / "steps.csv")
    assert list(got["k"]) == list(range(2 * HOURS))
    for c in [*DECISIONS, "x_measured_B", "objective"]:
        assert (got[c].values == want[c].values).all(), c
    plant = pd.read_csv(reference / "plant.csv.gz")
    lab_plant = pd.read_csv(lab_dir / "plant.csv.gz")
    for c in plant.columns:
        assert np.array_equal(lab_plant[c].values, plant[c].values), c
    events = pd.read_csv(out / "events.csv")
    # whether the controller sees the restarted plant re-run its interval depends on
    # the timing; that it then writes the lost step again is tests/test_bench.py's
    assert {"resumed", "link_lost", "link_restored"} <= set(events["kind"])


FAULTS = """
[[fault]]
kind = "nan"
signals = ["x_B"]
from_s = 3500.0
to_s = 3700.0

[[fault]]
kind = "out_of_range"
signals = ["p_F"]
from_s = 5300.0
to_s = 5500.0
value = 50.0

[[fault]]
kind = "garbled"
signals = ["x_B"]
from_s = 7100.0
to_s = 7300.0

[[fault]]
kind = "ignore_write"
signals = ["chi_B"]
from_s = 8900.0
to_s = 9100.0

[[fault]]
kind = "drop"
from_s = 10700.0
to_s = 11000.0
value = 1.0

[[fault]]
kind = "clock_jump"
from_s = 19700.0
to_s = 21000.0
value = 5000.0

[[fault]]
kind = "disconnect"
from_s = 23300.0
to_s = 25300.0

[[fault]]
kind = "stale"
signals = ["t"]
from_s = 27000.0
to_s = 30700.0
"""


def test_each_fault_gives_its_behaviour_and_no_unit_is_left_without_a_setpoint(tmp_path):
    bench, port = bench_file(tmp_path), free_port()
    faults = tmp_path / "faults.toml"
    faults.write_text(FAULTS)
    the_lab = lab(bench, "modbus", port, tmp_path / "lab", hold=1.0, faults=faults)
    s = serve(bench, "modbus", port, tmp_path / "served")
    (code, o, e), (lcode, lo, le) = finish(s, the_lab)
    assert code == 0 and lcode == 0 and "Traceback" not in e + le, (o, e, le)
    events = pd.read_csv(tmp_path / "served" / "events.csv")
    kinds = events.groupby("kind")["k"].apply(list).to_dict()
    assert 2 in kinds["no_value"] and 3 in kinds["out_of_range"]
    assert 4 in kinds.get("out_of_range", []) + kinds.get("implausible", [])  # garbled
    assert 5 in kinds["readback"]
    assert "link_lost" in kinds and "link_restored" in kinds
    assert "clock_jump" in kinds and "stale_clock" in kinds
    # a step without a usable decision took the plan's next step
    steps = pd.read_csv(tmp_path / "served" / "steps.csv")
    fell = steps[steps["path"].isin(["shifted", "heuristic"])]
    assert {2, 3, 4} <= set(fell["k"])
    m = json.loads((tmp_path / "served" / "metrics.json").read_text())
    assert m["faults"]["fallback"] == len(fell)
    # the plant always held a setpoint in range for every unit
    plant = pd.read_csv(tmp_path / "lab" / "plant.csv.gz")
    topo = ExperimentConfig().topology
    for name, w in needs(topo).items():
        if w.access == "write" and w.required:
            assert plant[name].notna().all() and plant[name].between(w.lo, w.hi).all(), name


def test_the_detailed_plant_as_the_lab_slower_than_its_clock(tmp_path):
    """The detailed plant cannot keep 3600x: the lab runs slow, never fast to catch
    up, and the served controller follows its clock without a fault (the clock
    moves between the lab's publications by more than half a second of wall time:
    a longer max_age_s)."""
    bench, port = bench_file(tmp_path, max_age_s=30.0), free_port()
    the_lab = lab(bench, "opcua", port, tmp_path / "lab", hold=60.0, hours=0.5,
                  model="detailed")
    s = serve(bench, "opcua", port, tmp_path / "served", hours=0.5)
    (code, o, e), (lcode, lo, le) = finish(s, the_lab)
    assert code == 0 and lcode == 0 and "Traceback" not in e + le, (o, e, le)
    m = json.loads((tmp_path / "served" / "metrics.json").read_text())
    assert m["faults"] == {}
    steps = pd.read_csv(tmp_path / "served" / "steps.csv")
    assert list(steps["path"]) == ["optimal"]
    plant = pd.read_csv(tmp_path / "lab" / "plant.csv.gz")
    assert plant["t"].iloc[-1] == 1800.0 and plant[["p_F", "p_B", "mu"]].notna().all().all()
