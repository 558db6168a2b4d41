"""Faults a user's setting, data or file system can cause, found from outside: each
is refused before any work in one line naming what is wrong, or, where it arises
while a command runs, ends in one line that keeps what was computed."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from cli_inprocess import droopmpc, one_error_line

ROOT = Path(__file__).parent.parent


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# -- settings that crash a solver ----------------------------------------------------------


@pytest.mark.parametrize("cmd", [("run", "--configuration", "adaptive", "--hours", "1"),
                                 ("campaign",)])
def test_a_scip_setting_known_to_crash_it_is_refused_before_a_folder_exists(tmp_path, cmd):
    cfg = _write(tmp_path / "c.toml", '[solver]\noptions = {"presolving/maxrounds" = 0}\n')
    out = tmp_path / "out"
    line = one_error_line(droopmpc(*cmd, "--config", str(cfg), "--out", str(out)))
    assert "presolving/maxrounds = 0 is refused: SCIP crashes" in line
    assert not out.exists()


def test_other_presolving_rounds_are_taken(tmp_path):
    from controller import MinmaxMPC
    from controller.parameters import SolverSettings

    MinmaxMPC(settings=SolverSettings(options={"presolving/maxrounds": 1}))


# -- the file system -----------------------------------------------------------------------


WRITERS = [("run", "--configuration", "fixed", "--hours", "1"), ("study", "--hours", "1"),
           ("campaign",), ("ramps", "--quick"), ("sensitivity", "--quick")]


@pytest.mark.parametrize("cmd", WRITERS, ids=[c[0] for c in WRITERS])
def test_an_output_name_too_long_for_the_file_system_is_one_line(tmp_path, cmd):
    line = one_error_line(droopmpc(*cmd, "--out", str(tmp_path / ("x" * 300))))
    assert "File name too long" in line


def _immutable(folder: Path) -> bool:
    return shutil.which("chattr") is not None and subprocess.run(
        ["chattr", "+i", str(folder)], capture_output=True).returncode == 0


@pytest.mark.parametrize("cmd", WRITERS, ids=[c[0] for c in WRITERS])
def test_an_immutable_output_folder_is_refused_before_any_work(tmp_path, cmd):
    """Permissions do not tell (root may write anywhere): a file is written to see."""
    parent = tmp_path / "locked"
    parent.mkdir()
    if not _immutable(parent):
        pytest.skip("chattr +i is not available here")
    try:
        line = one_error_line(droopmpc(*cmd, "--out", str(parent / "out")))
        assert "cannot write to the output folder" in line, line
        assert "not permitted" in line or "permission denied" in line, line
    finally:
        subprocess.run(["chattr", "-i", str(parent)])


@pytest.mark.slow
def test_a_sweep_whose_folder_stops_taking_files_keeps_its_results(tmp_path, monkeypatch):
    from cosim.studies import ramps as module

    out = tmp_path / "R"
    real = module.sweep

    def sweep_then_lock(*args, **kwargs):
        results = real(*args, **kwargs)
        if not _immutable(out):
            pytest.skip("chattr +i is not available here")
        return results

    monkeypatch.setattr(module, "sweep", sweep_then_lock)
    try:
        line = one_error_line(droopmpc("ramps", "--quick", "--out", str(out)))
    finally:
        subprocess.run(["chattr", "-i", str(out)])
    assert f"cannot write {out / 'ramps.json'}" in line and "results are kept in" in line
    kept = Path(line.split("results are kept in ")[1].strip())
    assert len(json.loads(kept.read_text())) > 0
    kept.unlink()


def test_droopmpc_data_runs_again_and_writes_no_figure_unasked(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        res = droopmpc("data")
        assert res.returncode == 0, res.stderr
    assert list(tmp_path.iterdir()) == []


def test_droopmpc_data_into_an_immutable_folder_is_one_line(tmp_path):
    folder = tmp_path / "figs"
    folder.mkdir()
    if not _immutable(folder):
        pytest.skip("chattr +i is not available here")
    try:
        line = one_error_line(droopmpc("data", "--figure", str(folder / "w.png")))
    finally:
        subprocess.run(["chattr", "-i", str(folder)])
    assert "--figure" in line and ("not permitted" in line or "permission denied" in line)


# -- microgrids one plant can build and another cannot -------------------------------------


def _toml(topology) -> str:
    from cosim.config import _toml_value

    lines = []
    for unit in topology.to_tables():
        lines.append("[[microgrid.unit]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in unit.items()]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("name", ["pll", "load", "loss", "pcc", "shed"])
def test_a_unit_name_that_collides_in_either_plant_is_refused_before_a_run(tmp_path, name):
    """The detailed plant has mu_pll, p_load, E_loss and V_pcc: a battery named so
    would declare them twice there. Refused when the configuration is read, so that
    every run on the phasor plant can also be zoomed."""
    from microgrid import paper

    T = paper()
    B = T.storage[0]
    from dataclasses import replace

    renamed = type(T)(units=tuple(replace(u, name=name) if u is B else u for u in T.units))
    cfg = _write(tmp_path / "c.toml", _toml(renamed))
    out = tmp_path / "run"
    line = one_error_line(droopmpc("run", "--configuration", "fixed", "--hours", "1",
                                   "--config", str(cfg), "--out", str(out)))
    assert "would be declared twice" in line and "rename the unit" in line
    assert not out.exists()


@pytest.mark.slow
def test_a_run_too_large_for_the_detailed_plant_is_refused_by_zoom_in_one_line(tmp_path):
    """Seven units, three of them batteries: 129 states in the detailed plant, one more
    than its solver holds; the phasor plant runs it."""
    from controller.instances import scaled_topology

    cfg = _write(tmp_path / "c.toml", _toml(scaled_topology(4, 3)))
    run = tmp_path / "run"
    res = droopmpc("run", "--configuration", "fixed", "--hours", "1", "--config", str(cfg),
                   "--out", str(run))
    assert res.returncode == 0, res.stderr
    out = tmp_path / "z"
    line = one_error_line(droopmpc("zoom", str(run), "--out", str(out)))
    assert "the detailed plant of its microgrid cannot be built" in line
    assert "129 states, more than the FMU's solver holds (128" in line
    assert not out.exists()


# -- a finished run's folder, changed or still being written -------------------------------


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("finished") / "run"
    res = droopmpc("run", "--configuration", "fixed", "--hours", "1", "--out", str(out))
    assert res.returncode == 0, res.stderr
    return out


def _copy(run: Path, to: Path) -> Path:
    shutil.copytree(run, to, ignore=shutil.ignore_patterns(".lock"))
    return to


@pytest.mark.parametrize("cmd", ["zoom", "validate", "plot"])
def test_every_reader_refuses_a_run_whose_config_was_edited_after_it(finished, tmp_path, cmd):
    run = _copy(finished, tmp_path / "run")
    cfg = run / "config.toml"
    cfg.write_text(cfg.read_text().replace("T_ramp = 5.0", "T_ramp = 0.0"))
    before = sorted(p.name for p in run.iterdir())
    args = (cmd, str(run), "--out", str(tmp_path / "z")) if cmd == "zoom" else (cmd, str(run))
    line = one_error_line(droopmpc(*args))
    assert "config.toml was changed after the run was made" in line
    assert sorted(p.name for p in run.iterdir()) == before and not (tmp_path / "z").exists()


@pytest.mark.parametrize("cmd", ["zoom", "validate"])
def test_a_run_still_being_written_is_refused_by_every_reader(finished, tmp_path, cmd):
    import fcntl
    import os

    run = _copy(finished, tmp_path / "run")
    with open(run / ".lock", "a+") as fh:  # a writer at work
        fcntl.flock(fh, fcntl.LOCK_EX)
        fh.write(str(os.getpid()))
        fh.flush()
        args = ((cmd, str(run), "--out", str(tmp_path / "z")) if cmd == "zoom"
                else (cmd, str(run)))
        line = one_error_line(droopmpc(*args))
    assert f"is in use by PID {os.getpid()}" in line


# -- a data file that changes while a campaign runs ----------------------------------------


@pytest.mark.slow
def test_a_data_file_rewritten_during_a_campaign_is_never_mixed_into_it(tmp_path):
    """The load file is rewritten once the first task is done: no later task runs on
    the new file (they fail naming it), every complete run records the first file's
    digest, --resume refuses until the file is restored, then finishes."""
    import gzip
    import sys
    import time

    import pandas as pd

    load = tmp_path / "load.csv"
    original = gzip.decompress((ROOT / "data" / "simbench_l0_load_15min.csv.gz").read_bytes())
    load.write_bytes(original)
    cfg = _write(tmp_path / "c.toml", f"""[campaign]
start = "2012-05-16 06:00"
windows = 2
window_hours = 1.5
stride_hours = 30.0
configurations = ["adaptive", "fixed"]

[data.load]
file = "{load}"
time_column = "time"
time_zone = "Europe/Berlin"
value_column = "L0-A"
scale = 2.7
align = "day_of_year"
""")
    out = tmp_path / "camp"
    cmd = [sys.executable, "-m", "cosim.cli", "campaign", "--config", str(cfg), "--out",
           str(out), "--workers", "1", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and not any(
            json.loads(f.read_text()).get("status") == "complete"
            for f in out.glob("runs/*/*/run.json")):
        time.sleep(0.05)
    df = pd.read_csv(load, dtype=str)
    df["L0-A"] = (df["L0-A"].astype(float) * 1.15).map(repr)
    df.to_csv(load, index=False)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 1, err  # tasks failed, named
    first = json.loads((out / "campaign.json").read_text())["request"]["data_sha256"]
    runs = [json.loads(f.read_text()) for f in out.glob("runs/*/*/run.json")]
    complete = [r for r in runs if r.get("status") == "complete"]
    assert complete and all(r["request"]["data_sha256"] == first for r in complete)
    win = pd.read_csv(out / "windows.csv")
    failed = win[win["status"] != "complete"]
    assert len(failed) >= 1
    assert failed["error"].str.contains("changed since the campaign started").all()
    line = one_error_line(droopmpc("campaign", "--out", str(out), "--resume", "--workers", "1",
                                   "--quiet"))
    assert f"the [data.load] file {load} changed since the campaign started" in line
    load.write_bytes(original)
    res = droopmpc("campaign", "--out", str(out), "--resume", "--workers", "1", "--quiet")
    assert res.returncode == 0, res.stderr
    assert (pd.read_csv(out / "windows.csv")["status"] == "complete").all()


# -- data no one would mean ------------------------------------------------------------------

GREENSBORO = ROOT / "examples" / "greensboro.toml"
TMY = ROOT / "data" / "tmy3_greensboro_hourly.csv.gz"


def _site(tmp_path: Path, table: str | None = None, replace: dict | None = None) -> Path:
    """examples/greensboro.toml with its files absolute, ``replace``'s texts swapped
    and the weather ``table`` (a CSV text) in place of the TMY3 file."""
    text = _without_campaign(GREENSBORO.read_text().replace('"../data/', f'"{ROOT / "data"}/'))
    if table is not None:
        (tmp_path / "weather.csv").write_text(table)
        text = text.replace(str(TMY), str(tmp_path / "weather.csv"))
    for a, b in (replace or {}).items():
        assert a in text, a
        text = text.replace(a, b)
    return _write(tmp_path / "site.toml", text)


def _without_campaign(text: str) -> str:
    """The example's [campaign] table dropped: run and data would note it is unused."""
    out, skip = [], False
    for line in text.splitlines(keepends=True):
        if line.startswith("["):
            skip = line.strip() == "[campaign]"
        if not skip:
            out.append(line)
    return "".join(out)


def _weather(edit) -> str:
    import gzip
    import io

    import pandas as pd

    df = pd.read_csv(io.BytesIO(gzip.decompress(TMY.read_bytes())), dtype=str)
    edit(df)
    return df.to_csv(index=False)


def _refused_before_a_run(tmp_path: Path, cfg: Path) -> str:
    out = tmp_path / "run"
    line = one_error_line(droopmpc("run", "--configuration", "fixed", "--hours", "1",
                                   "--config", str(cfg), "--out", str(out)))
    assert not out.exists()
    assert one_error_line(droopmpc("data", "--config", str(cfg))) == line
    return line


def test_the_sites_own_weather_passes_the_sun_check(tmp_path):
    res = droopmpc("data", "--config", str(_site(tmp_path)))
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("hours", [5, 7])
def test_weather_stamped_utc_that_is_local_time_is_refused_naming_the_zone(tmp_path, hours):
    """Local standard time (UTC-5) written as UTC, or shifted by two more hours (a
    UTC-7 site's file): the sun would set while the file has its noon."""
    import pandas as pd

    def restamp(df):
        t = pd.to_datetime(df["time"]).dt.tz_convert("UTC") - pd.Timedelta(hours=hours)
        df["time"] = t.dt.strftime("%Y-%m-%dT%H:%M:%S+00:00")

    line = _refused_before_a_run(tmp_path, _site(tmp_path, _weather(restamp)))
    assert "falls while the sun is below the horizon" in line
    assert f"{hours:.1f} h earlier than the sun's" in line and "another zone" in line


def test_a_longitude_of_the_wrong_sign_is_refused_naming_it(tmp_path):
    cfg = _site(tmp_path, replace={"longitude = -79.95": "longitude = 79.95"})
    line = _refused_before_a_run(tmp_path, cfg)
    assert "the longitude 79.95 has the wrong sign? (-79.95 puts the sun" in line


@pytest.mark.parametrize("column, value, expected", [
    ("temp_air_C", "339", "339 deg C, outside [-90, 70] deg C, the range of an air "
                          "temperature (in tenths of a degree"),
    ("temp_air_C", "1000", "1000 deg C, outside [-90, 70]"),
    ("ghi_W_m2", "2500", "2500 W/m2, outside [-50, 1600] W/m2, the range of a global"),
    ("wind_m_s", "150", "150 m/s, outside [0, 100] m/s, the range of a wind speed"),
])
def test_weather_outside_what_weather_can_be_is_refused_with_its_row(tmp_path, column, value,
                                                                      expected):
    def spoil(df):
        df.loc[4000, column] = value

    line = _refused_before_a_run(tmp_path, _site(tmp_path, _weather(spoil)))
    assert f"weather.csv column {column!r} row 4001 holds {expected}" in line


@pytest.mark.parametrize("table, extra, key", [
    ("data.load", "p_peak = 2.0\n", "p_peak"),
    ("data.pv", "p_peak = 2.0\n", "p_peak"),
])
def test_a_key_the_source_does_not_read_is_refused(tmp_path, table, extra, key):
    """p_peak rates a linear irradiance model: on a load or a pvwatts source nothing
    reads it."""
    text = _without_campaign(GREENSBORO.read_text().replace('"../data/', f'"{ROOT / "data"}/'))
    text = text.replace(f"[{table}]\n", f"[{table}]\n{extra}", 1)
    line = _refused_before_a_run(tmp_path, _write(tmp_path / "c.toml", text))
    assert f"[{table}] {key} = 2.0" in line and ("irradiance" in line or "linear" in line)


def test_a_load_the_plant_cannot_take_is_refused_naming_the_file_and_row(tmp_path):
    import gzip
    import io

    import pandas as pd

    raw = gzip.decompress((ROOT / "data" / "simbench_l0_load_15min.csv.gz").read_bytes())
    df = pd.read_csv(io.BytesIO(raw), dtype=str)
    df.loc[100, "L0-A"] = "1e6"
    df.to_csv(tmp_path / "load.csv", index=False)
    cfg = _write(tmp_path / "c.toml", f"""[data.load]
file = "{tmp_path / 'load.csv'}"
time_column = "time"
time_zone = "Europe/Berlin"
value_column = "L0-A"
scale = 2.7
align = "day_of_year"
""")
    line = _refused_before_a_run(tmp_path, cfg)
    assert "load.csv row 101" in line and "the plant takes the load w_L in [0, 100] pu" in line


def test_a_base_power_that_makes_pv_unrunnable_is_refused(tmp_path):
    cfg = _site(tmp_path, replace={"[data]\n": "[data]\nbase_kW = 0.001\n"})
    line = _refused_before_a_run(tmp_path, cfg)
    assert "base_kW = 0.001" in line and "w_PV in [0, 100] pu" in line


def test_booleans_are_no_numbers_in_the_python_api(fmu_path):
    import numpy as np

    from controller import MinmaxMPC, ParameterError
    from plant import FMUPlant, PlantError

    bounds = dict(w_PV_low=np.zeros(6), w_PV_high=np.ones(6), w_L_low=np.ones(6),
                  w_L_high=np.ones(6))
    with pytest.raises(ParameterError, match="x0 = True must be a finite number"):
        MinmaxMPC().solve(x0=True, delta_prev=1, **bounds)
    with pytest.raises(ParameterError, match="w_L_high must be a sequence of 6 numbers, not"):
        MinmaxMPC().solve(x0=1.0, delta_prev=1, **{**bounds, "w_L_high": [True] * 6})
    with pytest.raises(PlantError, match="w_L = True must be a number"):
        FMUPlant(fmu_path, inputs=dict(w_L=True))
    with pytest.raises(PlantError, match="delta_F = 'off' must be True or False"):
        FMUPlant(fmu_path, inputs=dict(delta_F="off"))
