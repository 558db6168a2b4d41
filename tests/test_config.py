"""The experiment configuration: every bad value is refused in one line naming the key and
its allowed range, before any folder exists; the [run] keys give the communication grid.

The refusals are checked in-process for `droopmpc run` and `droopmpc study` (the exit
status of a real process: test_reliability.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from cli_inprocess import assert_refused_before_any_folder, droopmpc, one_error_line

from cosim.config import ConfigError, ExperimentConfig
from cosim.engine.loop import comm_grid


@pytest.mark.parametrize("toml, message", [
    ("[run]\nhourz = 3\n", "unknown key(s) in [run]: hourz"),
    ("[microgrid]\nchi_max = \"big\"\n", "[microgrid] chi_max must be of type float"),
    ("[microgrid]\ngamma = 2.0\n", "[microgrid] gamma = 2.0 is outside the allowed range"),
    ("[run]\nhours = -1\n", "[run] hours = -1 is outside the allowed range"),
    ("[solverz]\n", "unknown section(s) [solverz]"),
    ("[data]\nstart = \"2015-06-01 00:00\"\n", "outside the irradiance data"),
    ("[microgrid]\nJ = 6.0\n", "[microgrid] J must be of type int"),
    ("[forecast]\nseed = -5\n", "seed = -5 must be an integer in [0, 2^63)"),
    ('[data]\nstart = ""\n', "[data] start = '' is not a date and time"),
    ("[solver]\noptions = {bogus_option = 1}\n", "bogus_option = 1 is not a valid SCIP"),
    ("[microgrid]\nchi_fixed = 150.0\n", "chi_fixed = 150.0 is outside the allowed range"),
    ("[plant]\nk_lim = 3.0\n", "unit F: k_lim * tau = 1.5 must be < 1"),
    ("[plant]\nX_F = 30.0\n", "unit F X = 30.0 (the FMU's X_F) is outside the FMU's allowed "
                              "range [0.001, 10]"),
    ("[plant]\nX_F = 0.0\n", "[plant] X_F = 0.0: unit F X = 0.0 is outside the allowed range"),
    ("[microgrid]\nx_0 = 9.0\n", "[microgrid] x_0 = 9.0: unit B x_0 = 9.0 is outside"),
    ("[plant]\nT_ramp = -1.0\n", "[plant] T_ramp = -1.0 is outside the FMU's allowed range "
                                 "[0, 1800]"),
    ("[plant]\nT_ramp = 2000.0\n", "[plant] T_ramp = 2000.0 is outside the FMU's allowed "
                                   "range [0, 1800]"),
    ("[microgrid]\np_F_max = 20.0\n", "unit F p_max = 20.0 exceeds the FMU's input range of u_F"),
    ("[microgrid]\np_B_min = -20.0\n", "unit B p_min = -20.0 is below the FMU's input range "
                                      "of u_B (at least -10)"),
    ("[run]\nhours = 4.2\n", "[run] hours = 4.2 must be a whole number of MPC intervals"),
    ("[run]\nhours = 1e9\n", "[run] hours = 1000000000.0 is outside the allowed range"),
    ("[run]\ncomm_step = 7.0\n", "must divide the 1800 s MPC interval"),
    ("[microgrid]\ndT = 0.7\n", "dT = 0.7 h must divide 24 h"),
    ("[microgrid]\ndT = 0.25\n[plant]\nT_ramp = 1000.0\n",
     "[plant] T_ramp = 1000.0 must not exceed the 900 s MPC interval"),
    ("[microgrid]\nJ = 60\n", "J = 60 is outside the allowed range"),
])
def test_bad_configuration_is_refused_before_any_folder_exists(tmp_path, toml, message):
    assert_refused_before_any_folder(droopmpc, tmp_path, toml, message)


def test_config_that_is_a_folder_or_binary_is_one_line(tmp_path):
    binary = tmp_path / "b.toml"
    binary.write_bytes(bytes(range(256)))
    for path, msg in ((tmp_path, "is a folder"), (binary, "is not valid TOML")):
        line = one_error_line(droopmpc("run", "--configuration", "fixed", "--out",
                                       str(tmp_path / "o"), "--config", str(path)))
        assert msg in line
        assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("run, interval", [
    (dict(fine_window=25.0), 1800.0), (dict(fine_window=0.0), 1800.0),
    (dict(fine_window=1800.0, fine_step=0.5), 1800.0), (dict(comm_step=60.0), 900.0),
    (dict(fine_window=33.3, fine_step=0.1, comm_step=30.0), 3600.0),
])
def test_the_communication_grid_ends_exactly_on_the_interval(run, interval):
    rs = ExperimentConfig.from_dict({"run": run}).run
    g = comm_grid(rs, interval)
    assert g[0] == 0.0 and g[-1] == interval and np.all(np.diff(g) > 0)
    assert np.diff(g).max() <= rs.comm_step + 1e-9
    fine = g[g <= rs.fine_window + 1e-9]
    assert np.allclose(np.diff(fine), rs.fine_step) or len(fine) <= 1 or rs.fine_window == 0


def _unit_tables(names_fc: list[str], names_bat: list[str]) -> dict:
    fc = dict(kind="fc", p_min=0.2, p_max=2.0, c_Fru=0.13, c_Fru_lin=1.56, c_Fsw=0.9)
    bat = dict(kind="battery", p_min=-1.0, p_max=1.0, x_min=0.2, x_max=3.0, x_0=0.3, c_B=0.1)
    return {"microgrid": {"unit": [dict(fc, name=n) for n in names_fc]
                          + [dict(bat, name=n) for n in names_bat]}}


@pytest.mark.parametrize("name", ["shed", "curt"])
def test_a_unit_name_that_collides_with_a_plant_signal_is_refused(name):
    """p_shed and E_shed are the load shed, p_curt and E_curt the extra curtailment:
    a battery of that name would declare them twice (the C build failed)."""
    with pytest.raises(ConfigError, match=f"the FMU variable [pE]_{name} would be declared "
                                          "twice .*rename the unit"):
        ExperimentConfig.from_dict(_unit_tables(["F"], [name]))


def test_more_units_than_the_fmus_solver_holds_are_refused_naming_the_limit():
    fcs = [f"F{i}" for i in range(1, 13)]
    bats = [f"B{i}" for i in range(1, 14)]
    with pytest.raises(ConfigError, match="a plant of 25 units .* has 143 states, more than "
                                          "the FMU's solver holds"):
        ExperimentConfig.from_dict(_unit_tables(fcs, bats))
    ExperimentConfig.from_dict(_unit_tables(fcs[:12], bats[:8]))  # 20 units: 113 states


def test_campaign_windows_at_chosen_starts():
    """[campaign] starts: one window at each, in time order, in place of the stride."""
    from cosim.analyses.windows import summary_markdown
    from cosim.studies.campaign import tasks

    cfg = ExperimentConfig.from_dict({"campaign": {
        "starts": ["2012-07-01 00:00", "2012-01-01 00:00", "2012-04-01 06:30"],
        "window_hours": 24.0, "configurations": ["adaptive", "fixed"]}})
    assert [str(s) for s in cfg.campaign.window_starts()] == [
        "2012-01-01 00:00:00", "2012-04-01 06:30:00", "2012-07-01 00:00:00"]
    made = tasks(cfg)
    assert len(made) == 6 and {t.folder for t in made} >= {"runs/adaptive/20120401T0630",
                                                           "runs/fixed/20120701T0000"}
    assert summary_markdown([], cfg).startswith(
        "# Campaign: 3 windows of 24 h at chosen starts, 2012-01-01 00:00 to 2012-07-01 00:00")
    assert ExperimentConfig.from_stored(cfg.to_toml()) == cfg


@pytest.mark.parametrize("campaign, message", [
    ({"starts": ["2012-01-01 00:00", "2012-01-01 00:00"]}, "starts[1] = '2012-01-01 00:00' "
                                                          "is starts[0] again"),
    ({"starts": ["2012-13-01 00:00"]}, "starts[0] = '2012-13-01 00:00' is not a date"),
    ({"starts": ["2012-01-01 00:00:30"]}, "must be a whole minute"),
    ({"starts": ["2012-01-01 00:00"], "windows": 4}, "starts replaces start, windows and "
                                                     "stride_hours; windows set beside it"),
    ({"starts": "2012-01-01 00:00"}, "[campaign] starts must be a list of strings"),
])
def test_bad_campaign_starts_are_refused_naming_the_entry(campaign, message):
    with pytest.raises(ConfigError) as info:
        ExperimentConfig.from_dict({"campaign": campaign})
    assert message in str(info.value)
