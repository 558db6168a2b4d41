"""Closed loop end to end: energy balance, metrics, resume after kill -9, clear errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cli_inprocess import droopmpc, one_error_line

from cosim.config import ConfigError, ExperimentConfig
from cosim.studies.study import study

CLI = [sys.executable, "-m", "cosim.cli"]


@pytest.fixture(scope="module")
def study3(tmp_path_factory):
    out = tmp_path_factory.mktemp("study3")
    study(ExperimentConfig().with_hours(3), out, quiet=True)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("gains", ["adaptive", "fixed"])
def test_energy_balance_closes_from_the_plant_integrals(study3, gains):
    plant = pd.read_csv(study3 / gains / "plant.csv.gz")  # one pandas call
    last = plant.iloc[-1]
    assert last["E_F"] + last["E_B"] + last["E_PV"] == pytest.approx(
        last["E_L"] - last["E_shed"], abs=1e-6)
    assert last["x_B"] == pytest.approx(0.3 - last["E_B"], abs=1e-6)
    assert plant["t"].iloc[-1] == pytest.approx(3 * 3600)


@pytest.mark.slow
@pytest.mark.parametrize("gains", ["adaptive", "fixed"])
def test_metrics_agree_with_the_step_table(study3, gains):
    """Metrics recomputed here from the saved series, independently of metrics.py."""
    steps = pd.read_csv(study3 / gains / "steps.csv")
    plant = pd.read_csv(study3 / gains / "plant.csv.gz")
    m = json.loads((study3 / gains / "metrics.json").read_text())
    top = json.loads((study3 / "metrics.json").read_text())
    mg = ExperimentConfig().microgrid
    F, B = ExperimentConfig().topology.units
    assert top[gains] == m
    assert len(steps) == 6 and list(steps["k"]) == list(range(6))
    t = plant["t"].to_numpy()
    held = np.diff(np.concatenate([[0.0], t]))  # each sample holds over its own step
    # FC energy: the FMU's integral against the trapezoid of the sampled power
    on = plant["delta_F"].to_numpy() > 0.5
    p_F = plant["p_F"].to_numpy()
    trapz = float(np.sum(0.5 * (p_F[1:] + p_F[:-1]) * np.diff(t)) / 3600)
    assert m["fc_energy_puh"] == pytest.approx(trapz, abs=5e-3)
    # FC starts: 0 -> 1 transitions of the decisions, the first against delta_F(0)
    seq = [int(steps["delta_prev_F"].iloc[0]), *steps["delta_F"].astype(int)]
    assert m["fc_starts"] == sum(1 for a, b in zip(seq, seq[1:], strict=False) if (a, b) == (0, 1))
    assert m["fc_on_hours"] == pytest.approx(mg.dT * steps["delta_F"].sum())
    # FC start-ups: in an interval whose FC was off in the interval before, the
    # samples until its power first reaches p_F_min
    tol = 1e-6
    startup = np.zeros(len(plant), dtype=bool)
    on_k = plant.groupby("k")["delta_F"].first().to_numpy() > 0.5
    for k in range(1, len(on_k)):
        if on_k[k] and not on_k[k - 1]:
            idx = np.flatnonzero(plant["k"].to_numpy() == k)
            hit = [i for i in idx if p_F[i] >= F.p_min - tol]
            startup[idx[:list(idx).index(hit[0])] if hit else idx] = True
    assert m["fc_startup_s"] == pytest.approx(float(held[startup].sum()))
    # the worst frequency excursion and where: the sample of largest |mu|, its step
    i = int(np.abs(plant["mu"]).idxmax())
    assert m["frequency_extreme_rad_s"] == abs(plant["mu"].iloc[i])
    assert (m["frequency_extreme_t_s"], m["frequency_extreme_k"]) == (t[i], plant["k"].iloc[i])
    assert m["frequency_extreme_path"] == steps["path"].iloc[plant["k"].iloc[i]]
    # limit violations: samples beyond a limit by more than 1e-6, start-ups aside
    out_F = np.where(on, ((p_F < F.p_min - tol) & ~startup) | (p_F > F.p_max + tol),
                     np.abs(p_F) > tol)
    out_B = (plant["p_B"] < B.p_min - tol) | (plant["p_B"] > B.p_max + tol)
    out_x = (plant["x_B"] < B.x_min - tol) | (plant["x_B"] > B.x_max + tol)
    assert m["limit_violations"] == int(out_F.sum() + out_B.sum() + out_x.sum())
    # time outside the frequency band, each sample held over its step
    mu = plant["mu"].to_numpy()
    outside = (mu < mg.mu_min - 1e-9) | (mu > mg.mu_max + 1e-9)
    assert m["frequency_band_violation_s"] == pytest.approx(float(held[outside].sum()))
    # split: the first 60 s after each update, less an excursion under way at the
    # update (outside on the same side since the sample before it), and the rest
    first_minute = (t - plant["k"].to_numpy() * 1800.0) <= 60.0
    side = np.where(mu > mg.mu_max + 1e-9, 1, np.where(mu < mg.mu_min - 1e-9, -1, 0))
    for kk in range(1, int(plant["k"].max()) + 1):
        idx = np.flatnonzero(plant["k"].to_numpy() == kk)
        for i in idx:
            if side[idx[0] - 1] == 0 or side[i] != side[idx[0] - 1]:
                break
            first_minute[i] = False
    assert m["frequency_band_violation_transient_s"] == pytest.approx(
        float(held[outside & first_minute].sum()))
    assert m["frequency_band_violation_steady_s"] == pytest.approx(
        float(held[outside & ~first_minute].sum()))
    assert m["frequency_band_violation_s"] == pytest.approx(
        m["frequency_band_violation_transient_s"] + m["frequency_band_violation_steady_s"])
    assert m["solve_time_mean_s"] == pytest.approx(steps["solve_time"].mean())
    assert m["solve_time_max_s"] == pytest.approx(steps["solve_time"].max())
    assert m["fallback_steps"] == int((steps["path"] != "optimal").sum())
    # the measured SoC fed back at step k is the plant's SoC at the end of step k-1
    ends = plant.groupby("k")["x_B"].last().to_numpy()
    assert steps["x_measured_B"].to_numpy()[1:] == pytest.approx(ends[:-1], abs=1e-12)
    assert "| Cumulative FC energy (pu h) |" in (study3 / "table.md").read_text()
    assert (study3 / gains / "fig3.png").stat().st_size > 10000


@pytest.mark.slow
def test_applied_inputs_are_the_mpc_first_step(study3):
    steps = pd.read_csv(study3 / "adaptive" / "steps.csv")
    plant = pd.read_csv(study3 / "adaptive" / "plant.csv.gz")
    first = plant.groupby("k").first()
    for name in ("u_F", "u_B", "u_PV", "chi_F", "chi_B", "delta_F"):
        assert first[name].to_numpy() == pytest.approx(steps[name].to_numpy()), name


def _run_cli(*args, env=None, timeout=300):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout,
                          env=env)


@pytest.mark.slow
def test_resume_after_kill_reproduces_the_uninterrupted_run(tmp_path):
    ref, killed = tmp_path / "ref", tmp_path / "killed"
    args = ["run", "--configuration", "fixed", "--hours", "6", "--quiet"]
    assert _run_cli(*args, "--out", str(ref)).returncode == 0
    proc = subprocess.Popen([*CLI, *args, "--out", str(killed)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    status = {}
    while time.time() < deadline:
        try:
            status = json.loads((killed / "run.json").read_text())
        except (OSError, json.JSONDecodeError):
            status = {}
        if status.get("steps_done", 0) >= 3:
            break
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    status = json.loads((killed / "run.json").read_text())
    assert status["status"] == "running" and 3 <= status["steps_done"] < 12
    assert not (killed / "metrics.json").exists()  # nothing presented as complete
    res = _run_cli("run", "--configuration", "fixed", "--out", str(killed), "--resume", "--quiet")
    assert res.returncode == 0, res.stderr
    a = pd.read_csv(ref / "steps.csv").drop(columns=["solve_time"])
    b = pd.read_csv(killed / "steps.csv").drop(columns=["solve_time"])
    pd.testing.assert_frame_equal(a, b)
    pa, pb = pd.read_csv(ref / "plant.csv.gz"), pd.read_csv(killed / "plant.csv.gz")
    pd.testing.assert_frame_equal(pa, pb, check_exact=True)


def test_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    res = droopmpc("run", "--configuration", "fixed", "--hours", "1", "--out", str(blocker / "x_B"))
    assert "cannot write to the output folder" in one_error_line(res)


@pytest.mark.slow
def test_missing_compiler_is_one_clear_message(tmp_path):
    env = {**os.environ, "PATH": str(Path(sys.executable).parent),
           "DROOPMPC_BUILD_DIR": str(tmp_path / "fmu"), "CC": ""}
    res = _run_cli("run", "--configuration", "fixed", "--hours", "1", "--out", str(tmp_path / "o"),
                   env=env)
    assert res.returncode == 2
    assert "no C compiler found" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "o" / "metrics.json").exists()


@pytest.mark.slow
def test_existing_run_is_not_overwritten(study3):
    res = _run_cli("run", "--configuration", "fixed", "--out", str(study3 / "fixed"))
    assert res.returncode == 2 and "already holds a run" in res.stderr


def test_default_config_round_trips_through_toml(tmp_path):
    res = droopmpc("config")
    assert res.returncode == 0
    f = tmp_path / "c.toml"
    f.write_text(res.stdout)
    assert ExperimentConfig.from_toml(f) == ExperimentConfig()


@pytest.mark.slow
def test_plot_redraws_from_saved_results(study3):
    (study3 / "study.png").unlink()
    res = _run_cli("plot", str(study3))
    assert res.returncode == 0 and (study3 / "study.png").exists()


def test_config_errors_in_python_api():
    with pytest.raises(ConfigError, match="must divide the 1800 s MPC interval"):
        ExperimentConfig.from_dict({"run": {"comm_step": 7.0}})


@pytest.mark.parametrize("configuration, mode", [
    pytest.param("adaptive_ce", "median", marks=pytest.mark.slow),
    ("adaptive_prescient", "prescient")])
def test_baseline_configurations_run_like_any_run(tmp_path, configuration, mode):
    """The baselines are normal runs: the bounds recorded in steps.csv are the
    forecaster's degenerate ones, adaptive gains, a complete run folder that resumes."""
    from cosim.engine.loop import prepare
    from cosim.studies.closed_loop import run
    from sitedata.forecast import Forecaster

    cfg = ExperimentConfig().with_hours(1.5)
    folder = run(cfg, configuration, tmp_path / configuration)
    assert folder.status()["status"] == "complete"
    assert folder.status()["gains"] == configuration
    steps = pd.read_csv(tmp_path / configuration / "steps.csv")
    fc: Forecaster = prepare(cfg, configuration).forecaster
    for k in range(3):
        b = fc.bounds(k, mode)
        for key in ("w_PV_low", "w_PV_high", "w_L_low", "w_L_high"):
            assert steps[f"{key}_0"][k] == pytest.approx(b[key][0], abs=1e-12)
    assert np.array_equal(steps["w_L_low_0"], steps["w_L_high_0"])
    if mode == "prescient":
        assert np.allclose(steps["w_L_low_0"], steps["w_L_real"])
    extended = run(None, None, tmp_path / configuration, resume=True, hours=2.0)
    assert len(pd.read_csv(extended.path / "steps.csv")) == 4


def test_unknown_configuration_is_one_line_naming_the_allowed_ones():
    from cosim.engine.loop import prepare
    from cosim.errors import RunFolderError

    with pytest.raises(RunFolderError, match="--configuration must be one of adaptive, fixed, "
                                             "adaptive_ce, adaptive_prescient, rule, "
                                             "scenario, scenario_fixed, got 'ce'"):
        prepare(ExperimentConfig(), "ce")


def test_the_eta_of_a_resumed_run_counts_from_where_it_resumed():
    """A run resumed at step 40 of 100 that took 10 s for 10 steps has 50 steps left:
    50 s at its own rate (counting from step 0 said 10 / 50 * 50 = 10 s)."""
    from cosim.engine.loop import Progress

    assert Progress(50, 100, 0.1, "optimal", 10.0, k0=40).eta() == pytest.approx(50.0)
    assert Progress(50, 100, 0.1, "optimal", 10.0).eta() == pytest.approx(10.0)
    assert Progress(40, 100, 0.1, "optimal", 0.5, k0=40).eta() is None


def test_steps_cut_short_by_the_time_limit_are_named(tmp_path, capsys):
    """A run's steps that ended on the time limit depend on the machine's speed: the
    CLI's warning names them, so a user knows where a re-run may differ."""
    from cosim.cli import warn_unsolved

    (tmp_path / "steps.csv").write_text("k,path\n0,optimal\n1,time_limit\n2,optimal\n"
                                        "3,time_limit\n")
    warn_unsolved("fixed run", {"paths": {"optimal": 2, "time_limit": 2}}, tmp_path)
    err = capsys.readouterr().err
    assert "2 of 4 steps were not solved to optimality (time_limit: 2)" in err
    assert "steps k = 1, 3 ended on the [solver] time_limit" in err
    warn_unsolved("fixed run", {"paths": {"optimal": 4}}, tmp_path)
    assert capsys.readouterr().err == ""
