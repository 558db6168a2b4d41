"""The closed loop for a larger microgrid: [[microgrid.unit]] tables in the
experiment configuration, the generated FMU, the run tables per unit, metrics,
resume and validate."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy.validation import validate_fmu

from cosim.config import ConfigError, ExperimentConfig
from cosim.studies.closed_loop import run
from microgrid import paper
from plant.parameters import PlantDynamics

EXAMPLE = Path(__file__).parent.parent / "examples" / "four_units.toml"
FC = dict(name="F1", kind="fc", p_min=0.2, p_max=2.0, c_Fru=0.13, c_Fru_lin=1.56, c_Fsw=0.9)
BAT = dict(name="B1", kind="battery", p_min=-1.0, p_max=1.0, x_min=0.2, x_max=3.0, x_0=0.3,
           c_B=0.1)


def test_the_example_describes_four_units_once_for_mpc_and_plant():
    cfg = ExperimentConfig.from_toml(EXAMPLE)
    T = cfg.topology
    assert [u.name for u in T.switched] == ["F1", "F2"]
    assert [u.name for u in T.storage] == ["B1", "B2"]
    b2, f1 = T.unit("B2"), T.unit("F1")
    assert (b2.X, b2.tau, b2.x_max, b2.p_min) == (0.15, 0.3, 1.5, -0.5)
    assert (f1.X, f1.tau, f1.V) == (0.1, 0.5, 1.0)   # the record's defaults: the paper's plant
    again = ExperimentConfig.from_stored(cfg.to_toml())
    assert again == cfg and again.topology == T
    assert "[[microgrid.unit]]" in cfg.to_toml() and "p_F_max" not in cfg.to_toml()
    # without unit tables the microgrid is the paper's, written out as its two units
    default = ExperimentConfig()
    assert default.topology == paper() and ExperimentConfig.from_stored(
        default.to_toml()).topology == paper()
    # the plant's parameters a run sets are the microgrid-wide ones only: every unit's
    # are start values of the FMU generated from the topology
    assert set(cfg.plant_parameters()) == set(PlantDynamics.declared())


@pytest.mark.parametrize("microgrid, match", [
    ({"p_F_max": 3.0, "unit": [FC, BAT]},
     r"\[microgrid\] p_F_max describe the paper's FC and battery; with \[\[microgrid.unit\]\]"),
    ({"unit": [dict(FC, x_0=0.3), BAT]}, r"unit F1: unknown key\(s\) x_0"),
    ({"unit": [dict(FC, X=True), BAT]}, r"unit F1 X must be a number, got True"),
    ({"unit": [dict(FC, X=50.0), BAT]},
     r"unit F1 X = 50.0 \(the FMU.s X_F1\) is outside the FMU.s allowed range \[0.001, 10\]"),
    ({"unit": [FC, dict(BAT, tau=5.0)]}, r"unit B1: k_lim \* tau = 2.5 must be < 1"),
    ({"unit": [FC, dict(BAT, p_max=500.0)]}, r"unit B1 p_max = 500.0 \(the FMU's p_max_B1\) is "
     r"outside the FMU's allowed range \[0, 100\]"),
    ({"unit": [dict(FC, p_min=-1.0), BAT]}, r"unit F1 p_min = -1.0 is outside the allowed"),
    ({"unit": [FC]}, r"at least one of each"),
    ({"unit": "F1"}, r"\[\[microgrid.unit\]\] must be a list of tables"),
])
def test_bad_unit_tables_are_refused_in_one_line(microgrid, match):
    with pytest.raises(ConfigError, match=match):
        ExperimentConfig.from_dict({"microgrid": microgrid})


@pytest.fixture(scope="module")
def four_run(tmp_path_factory):
    cfg = ExperimentConfig.from_toml(EXAMPLE).with_hours(3.0)
    out = tmp_path_factory.mktemp("four") / "adaptive"
    return cfg, run(cfg, "adaptive", out)


@pytest.mark.slow
def test_a_four_unit_run_records_every_unit_and_balances(four_run):
    cfg, folder = four_run
    steps, plant = folder.read_steps(), folder.read_plant()
    assert len(steps) == 6 and (steps["path"] == "optimal").all()
    for col in ("u_F1", "u_F2", "u_B1", "u_B2", "delta_F1", "delta_F2", "chi_B2",
                "x_measured_B1", "x_measured_B2", "delta_prev_F2", "pred_x_B2_low"):
        assert col in steps.columns, col
    for col in ("p_F1", "p_F2", "p_B1", "p_B2", "x_B1", "x_B2", "lim_soc_B2", "mu_F2"):
        assert col in plant.columns, col
    # the SoC each step started from is the plant's at the interval's end
    ends = plant.groupby("k").tail(1)
    assert steps["x_measured_B2"].iloc[1:].to_numpy() == pytest.approx(
        ends["x_B2"].iloc[:-1].to_numpy(), abs=0)
    import json

    m = json.loads((folder.path / "metrics.json").read_text())
    assert set(m["units"]) == {"F1", "F2", "B1", "B2"}
    assert abs(m["energy_balance_error_puh"]) < 1e-6
    assert m["fc_energy_puh"] == pytest.approx(m["units"]["F1"]["energy_puh"]
                                               + m["units"]["F2"]["energy_puh"])
    assert (folder.path / "fig3.png").is_file()


@pytest.mark.slow
def test_a_four_unit_run_resumed_is_the_uninterrupted_run_bit_for_bit(four_run, tmp_path):
    """1.5 h, then extended to 3 h by --resume: the same tables as the 3-h run."""
    cfg, whole = four_run
    part = run(cfg.with_hours(1.5), "adaptive", tmp_path / "part")
    part = run(None, None, part.path, resume=True, hours=3.0)
    cols = [c for c in whole.read_steps().columns if c != "solve_time"]
    pd.testing.assert_frame_equal(part.read_steps()[cols], whole.read_steps()[cols])
    pd.testing.assert_frame_equal(part.read_plant(), whole.read_plant())


@pytest.mark.slow
def test_validate_checks_every_unit_against_the_synchronized_sharing(four_run):
    """droopmpc validate on a 4-unit run: per-unit errors against the N-unit steady
    state (8)-(9); where the assumption can hold, every unit settles onto it."""
    from cosim.analyses.validate import validate

    _, folder = four_run
    text = validate(folder.path)
    assert "median / max settling time" in text
    v = pd.read_csv(folder.path / "validation.csv")
    for n in ("F1", "F2", "B1", "B2"):
        assert {f"err_mean_{n}", f"err_max_{n}", f"energy_err_{n}"} <= set(v.columns)
    ok = v[v["assumption_can_hold"]]
    assert len(ok) >= 3
    assert ok[[f"err_max_{n}" for n in ("F1", "F2", "B1", "B2")]].to_numpy().max() < 1e-2
    assert (folder.path / "validation_zoom.png").is_file()


@pytest.mark.slow
def test_build_fmu_for_a_config_builds_that_topology(tmp_path):
    import os

    env = {**os.environ, "DROOPMPC_BUILD_DIR": str(tmp_path)}
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "build-fmu", "--config",
                        str(EXAMPLE)], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    path = Path(r.stdout.strip().splitlines()[-1])
    assert path.name.startswith("DroopMicrogrid-") and path.is_file()
    assert validate_fmu(str(path)) == []
    from plant import FMUPlant

    with FMUPlant(path, inputs={"delta_F1": True, "w_L": 0.5, "u_B1": 0.5}) as p:
        assert {"u_F2", "chi_B2", "x_B1", "x_B2"} <= set(p.variables)
        assert np.isclose(p.get("X_B2")["X_B2"], 0.15)


@pytest.mark.slow
@pytest.mark.parametrize("plant, name", [("phasor", "DroopMicrogrid.fmu"),
                                         ("detailed", "DroopMicrogridEMT.fmu")])
def test_build_fmu_builds_either_plant_of_the_papers_microgrid(tmp_path, plant, name):
    import os

    env = {**os.environ, "DROOPMPC_BUILD_DIR": str(tmp_path)}
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "build-fmu", "--plant", plant],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    path = Path(r.stdout.strip().splitlines()[-1])
    assert path == tmp_path / name and path.is_file()
    assert validate_fmu(str(path)) == []
