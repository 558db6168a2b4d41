"""The controllers compared with the paper's MPC: the rule-based energy management
(its rules on constructed cases) and the multi-scenario MPC (against Problem 1,
the plant's steady state and its own fixed-gain variant), and both as runs."""

from __future__ import annotations

import functools

import numpy as np
import pandas as pd
import pytest
from cli_inprocess import droopmpc, one_error_line

from controller import MicrogridParameters, MinmaxMPC, ParameterError
from controller.rule import RuleController, RuleSettings
from controller.scenario import ScenarioMPC, ScenarioProblem, ScenarioSettings
from cosim.config import ExperimentConfig
from microgrid import paper
from plant.steady_state import droop_sharing

P = MicrogridParameters()
T = paper()
FC, BAT = T.unit("F"), T.unit("B")


def rule_step(x0: float, on_before: int, pv: float, load: float, **rule) -> dict:
    """One decision of the rules with thresholds 0.3 / 0.7 unless ``rule`` sets them
    (the tests are of the rules, not of the defaults)."""
    ctl = RuleController(P, T, RuleSettings(**{"soc_on": 0.3, "soc_off": 0.7, **rule}))
    w_pv, w_l = np.full(P.J, pv), np.full(P.J, load)
    d = ctl.solve(x0, on_before, w_pv, w_pv, w_l, w_l)
    assert d.path == "rule" and np.isnan(d.objective)
    return d


def share_to_soc(share: float) -> float:
    return BAT.x_min + share * (BAT.x_max - BAT.x_min)


# -- rule-based control -------------------------------------------------------------


def test_the_fc_goes_on_below_soc_on_and_stays_on_until_soc_off():
    """Hysteresis: off and below soc_on -> on; on and between the thresholds -> on;
    off and between them -> off; on and at soc_off -> off (a net load the battery
    carries in every case)."""
    load, pv = 0.5, 0.3
    assert rule_step(share_to_soc(0.29), 0, pv, load).delta == {"F": 1}
    assert rule_step(share_to_soc(0.5), 1, pv, load).delta == {"F": 1}
    assert rule_step(share_to_soc(0.5), 0, pv, load).delta == {"F": 0}
    assert rule_step(share_to_soc(0.7), 1, pv, load).delta == {"F": 0}
    # other thresholds move the switching points with them
    assert rule_step(share_to_soc(0.45), 0, pv, load, soc_on=0.5, soc_off=0.9).delta == {
        "F": 1}
    assert rule_step(share_to_soc(0.85), 1, pv, load, soc_on=0.5, soc_off=0.9).delta == {
        "F": 1}


def test_the_fc_goes_on_when_the_battery_cannot_carry_the_net_load():
    """A full battery (share 0.9) and a net load above its 1 pu limit: on; below it
    the battery alone takes it, FC off with gain 0 (as the paper reports it)."""
    d = rule_step(share_to_soc(0.9), 0, 0.0, 1.4)
    assert d.delta == {"F": 1} and d.u["F"] > 0
    d = rule_step(share_to_soc(0.9), 0, 0.0, 0.9)
    assert d.delta == {"F": 0} and d.u["F"] == 0.0 and d.chi["F"] == 0.0
    assert d.u["B"] == pytest.approx(0.9)
    # a nearly empty battery delivers its charge above x_min over the interval only
    low = BAT.x_min + 0.1  # 0.2 pu over 30 min
    assert rule_step(low, 0, 0.0, 0.25, soc_on=0.0, soc_off=0.5).delta == {"F": 1}


def test_the_fc_charges_the_battery_towards_soc_off_within_its_limits():
    """Cycle charging: on, the FC covers the net load plus what brings the battery to
    soc_off within the interval (at most the battery's charging limit), capped at
    p_max; the battery takes the rest; gains fixed."""
    x = share_to_soc(0.6)
    d = rule_step(x, 1, 0.2, 0.8)
    want = 0.6 + (share_to_soc(0.7) - x) / P.dT
    assert d.u["F"] == pytest.approx(want) and d.u["B"] == pytest.approx(0.6 - want)
    assert d.chi == {"F": P.chi_fixed, "B": P.chi_fixed}
    d = rule_step(share_to_soc(0.1), 0, 0.0, 1.5)   # far below: the FC at its maximum
    assert d.u["F"] == pytest.approx(FC.p_max) and d.u["B"] == pytest.approx(1.5 - FC.p_max)
    # balance: u_F + u_B + PV = load whenever the limits allow it
    for x0, pv, load in ((0.5, 1.0, 0.8), (2.0, 0.0, 0.7), (1.2, 0.4, 1.9)):
        for before in (0, 1):
            d = rule_step(x0, before, pv, load)
            assert d.u["F"] + d.u["B"] + min(d.u_PV, pv) == pytest.approx(load)


def test_pv_is_curtailed_only_when_the_battery_cannot_take_the_surplus():
    """Room for the surplus: no curtailment. A full battery: PV limited to the load;
    nearly full: to the load plus the room left over the interval; a surplus beyond
    the charging limit: to the load plus that limit."""
    d = rule_step(share_to_soc(0.5), 0, 1.5, 0.8)
    assert d.u_PV == P.p_PV_max and d.u["B"] == pytest.approx(-0.7)
    d = rule_step(share_to_soc(0.5), 0, 3.0, 0.8)
    assert d.u_PV == pytest.approx(0.8 - BAT.p_min) and d.u["B"] == pytest.approx(BAT.p_min)
    d = rule_step(BAT.x_max, 0, 3.0, 0.8)
    assert d.u_PV == pytest.approx(0.8) and d.u["B"] == pytest.approx(0.0)
    d = rule_step(BAT.x_max - 0.1, 0, 3.0, 0.8)
    assert d.u_PV == pytest.approx(0.8 + 0.1 / P.dT)
    # the FC on at p_min with a surplus: the PV makes room for it
    d = rule_step(share_to_soc(0.5), 1, 3.0, 0.8, soc_off=0.99)
    assert d.u["F"] == pytest.approx(FC.p_min)


@pytest.mark.parametrize("table, message", [
    ("soc_on = 0.8\nsoc_off = 0.7", "[rule] soc_on = 0.8 must be below soc_off = 0.7"),
    ("soc_on = -0.1", "[rule] soc_on = -0.1 is outside the allowed range [0, 1]"),
    ("soc_off = 1.5", "[rule] soc_off = 1.5 is outside the allowed range [0, 1]"),
    ("soc = 0.5", "unknown key(s) in [rule]: soc"),
])
def test_bad_rule_thresholds_are_one_line(tmp_path, table, message):
    cfg = tmp_path / "c.toml"
    cfg.write_text(f"[rule]\n{table}\n")
    line = one_error_line(droopmpc("run", "--configuration", "rule", "--out", str(tmp_path / "o"),
                                   "--config", str(cfg)))
    assert message in line and not (tmp_path / "o").exists()


# -- the scenario MPC ---------------------------------------------------------------


@pytest.fixture(scope="module")
def forecaster():
    from cosim.config import open_data
    from sitedata.forecast import Forecaster

    cfg = ExperimentConfig()
    return Forecaster(open_data(cfg.data), cfg.microgrid, hours=48, settings=cfg.forecast)


def instances(forecaster, n: int = 5):
    """(x0, delta_prev, step k) over the 48 h: day and night, empty and full."""
    for i, k in enumerate(np.linspace(0, 90, n).astype(int)):
        yield 0.25 + 2.5 * ((7 * i) % n) / n, int(i % 3 != 0), int(k)


@pytest.mark.parametrize("gains", ["adaptive", "fixed"])
def test_two_corners_and_the_worst_case_reproduce_problem_1(forecaster, gains):
    """Given the interval's corners as its two scenarios, the worst case in place of
    the mean and the inputs shared over the horizon, the scenario MPC is Problem 1:
    the same optimum (to the gap)."""
    sc = ScenarioMPC(P, gains, scenario=ScenarioSettings(K=2, robust_horizon=P.J),
                     risk="worst")
    p1 = MinmaxMPC(P, gains)
    for x0, dp, k in instances(forecaster):
        b = forecaster.bounds(k)
        d1 = p1.solve(x0, dp, **b)
        d2 = sc.solve(x0, dp, np.array([b["w_PV_high"], b["w_PV_low"]]),
                      np.array([b["w_L_low"], b["w_L_high"]]))
        assert d1.path == d2.path == "optimal"
        assert d2.objective == pytest.approx(d1.objective, rel=2e-6, abs=1e-9)


@pytest.mark.parametrize("gains", ["adaptive", "fixed"])
def test_softened_the_two_corners_reproduce_problem_1s_softened_optimum(gains):
    """The softened forms agree as the nominal ones do, on infeasible instances: the
    battery near x_min under a night load above the FC's p_max (the SoC slacks
    act), and a load above every unit together (load is shed as well)."""
    sc = ScenarioMPC(P, gains, scenario=ScenarioSettings(K=2, robust_horizon=P.J),
                     risk="worst")
    p1 = MinmaxMPC(P, gains)
    rng = np.random.default_rng(3)
    shed = 0
    for i in range(4):
        x0 = BAT.x_min + (0.05 if i < 2 else 2.5) * rng.random()
        lo = (1.5 if i < 2 else 2.8) + 0.3 * rng.random(P.J)
        hi = lo + 0.2 + 0.8 * rng.random(P.J)
        pv_hi = np.zeros(P.J) if i % 2 == 0 else 0.5 * rng.random(P.J)
        d1 = p1.solve(x0, 1, 0.5 * pv_hi, pv_hi, lo, hi)
        d2 = sc.solve(x0, 1, np.array([pv_hi, 0.5 * pv_hi]), np.array([lo, hi]))
        assert d1.path == d2.path == "soft"
        assert d2.objective == pytest.approx(d1.objective, rel=2e-6)
        assert d2.relaxation["x"] == pytest.approx(d1.relaxation["x"], rel=1e-6, abs=1e-9)
        shed += d1.relaxation["shed"] > 0.1
    assert shed == 2


@pytest.mark.parametrize("gains", ["adaptive", "fixed"])
def test_every_scenarios_first_step_sharing_is_the_plants_steady_state(forecaster, gains):
    """The first-step inputs applied to each scenario's PV and load give, in
    synchronized motion (droop_sharing, the plant's steady state), the powers the
    scenario planned, inside the units' limits and the band; mu is centred."""
    K = 6
    mpc = ScenarioMPC(P, gains, scenario=ScenarioSettings(K=K))
    for x0, dp, k in instances(forecaster, 4):
        pv, load = (a[:K] for a in forecaster.scenarios(k))
        d = mpc.solve(x0, dp, pv, load)
        assert d.path == "optimal"
        p, p_pv, mu = droop_sharing(d.inputs(), pv[:, 0], load[:, 0])
        prob: ScenarioProblem = mpc.problem
        x = mpc.last_point
        for U in T.units:
            planned = prob.scenario_series(x, f"p_{U.name}")[:, 0]
            assert np.allclose(p[U.name], planned, atol=1e-6)
            on = d.delta.get(U.name, 1)
            lo = (U.p_min if U.switched else U.p_lo) if on else 0.0
            assert np.all(p[U.name] >= lo - 1e-6) and np.all(p[U.name] <= U.p_max + 1e-6)
        assert np.all(mu >= P.mu_min - 1e-6) and np.all(mu <= P.mu_max + 1e-6)
        assert np.allclose(p_pv, prob.scenario_series(x, "p_PV")[:, 0], atol=1e-6)
        assert mu.max() + mu.min() == pytest.approx(0.0, abs=1e-6) or (
            np.isclose(mu.max(), P.mu_max) or np.isclose(mu.min(), P.mu_min))


def test_adaptive_costs_no_more_than_fixed_on_the_same_instances(forecaster):
    """chi_fixed lies in the gain range, so fixed gains are one choice of the adaptive
    problem: its optimum is at most fixed's (to the gap), and below it somewhere."""
    K = 6
    a = ScenarioMPC(P, "adaptive", scenario=ScenarioSettings(K=K))
    f = ScenarioMPC(P, "fixed", scenario=ScenarioSettings(K=K))
    lower = 0
    for x0, dp, k in instances(forecaster):
        pv, load = (v[:K] for v in forecaster.scenarios(k))
        da, df = a.solve(x0, dp, pv, load), f.solve(x0, dp, pv, load)
        assert da.objective <= df.objective * (1 + 2e-6) + 1e-9
        lower += da.objective < df.objective - 1e-6
    assert lower >= 1


@pytest.mark.parametrize("gains", ["fixed", "adaptive"])
def test_a_solve_is_what_a_fresh_model_gives(forecaster, gains):
    """With fixed gains (convex) SCIP's model is changed in place between instances,
    with adaptive gains rebuilt (Program.persistent); either way every point is bit
    for bit a fresh model's, so a resumed run plans as an uninterrupted one."""
    K = 4
    mpc = ScenarioMPC(P, gains, scenario=ScenarioSettings(K=K))
    for x0, dp, k in instances(forecaster, 6):
        pv, load = (v[:K] for v in forecaster.scenarios(k))
        mpc.solve(x0, dp, pv, load)
        fresh = ScenarioMPC(P, gains, scenario=ScenarioSettings(K=K))
        fresh.solve(x0, dp, pv, load)
        assert np.array_equal(mpc.last_point, fresh.last_point)
    if gains == "fixed":
        assert mpc.backend.builds == 1 and mpc.backend.updates == 5
    else:
        assert mpc.backend.updates == 0


def test_an_infeasible_instance_is_softened_and_says_what_it_shed():
    """A load beyond every unit and the battery at x_min: the nominal problem is
    infeasible, the softened one sheds, and the decision says how much."""
    mpc = ScenarioMPC(P, "adaptive", scenario=ScenarioSettings(K=3))
    load = np.full((3, P.J), 5.0)
    d = mpc.solve(BAT.x_min, 1, np.zeros((3, P.J)), load)
    assert d.path == "soft" and d.relaxation["shed"] > 1.0


def test_the_scenario_mpc_refuses_bad_arguments_naming_them():
    mpc = ScenarioMPC(P, "fixed", scenario=ScenarioSettings(K=3))
    with pytest.raises(ParameterError, match=r"w_PV must have shape K x J = \(3, 6\)"):
        mpc.solve(0.3, 1, np.zeros((2, P.J)), np.ones((3, P.J)))
    with pytest.raises(ParameterError, match="w_L must be finite and >= 0"):
        mpc.solve(0.3, 1, np.zeros((3, P.J)), np.full((3, P.J), np.nan))
    with pytest.raises(ParameterError, match="x0 = -1"):
        mpc.solve(-1.0, 1, np.zeros((3, P.J)), np.ones((3, P.J)))
    with pytest.raises(ValueError, match="soft_sharing = 'beta' must be one of shed, delta"):
        ScenarioProblem(P, "adaptive", K=3, soft=True, soft_sharing="beta")


def test_the_softened_forms_agree():
    """The form the fallback uses (z = beta shed) and the lever (d = beta Delta) are
    the same problem: the same softened optimum on an instance that sheds."""
    load = np.full((3, P.J), 3.5)
    pv = np.zeros((3, P.J))
    objs = []
    for form in ("shed", "delta"):
        mpc = ScenarioMPC(P, "adaptive", scenario=ScenarioSettings(K=3),
                          problem_class=functools.partial(ScenarioProblem, soft_sharing=form))
        d = mpc.solve(1.5, 1, pv, load)
        assert d.path == "soft" and d.relaxation["shed"] > 0.1
        objs.append(d.objective)
    assert objs[1] == pytest.approx(objs[0], rel=2e-6)


@pytest.mark.parametrize("toml, message", [
    ("[scenario]\nK = 101", "[scenario] K = 101 must not exceed the scenarios drawn, "
                            "[forecast] n_scenarios = 100"),
    ("[scenario]\nK = 0", "[scenario] K = 0 is outside the allowed range [1, 1000]"),
    ("[scenario]\nrobust_horizon = 7", "[scenario] robust_horizon = 7 must not exceed the "
                                       "horizon [microgrid] J = 6"),
    ("[scenario]\nK = 2.5", "[scenario] K must be of type int"),
])
def test_bad_scenario_settings_are_one_line(tmp_path, toml, message):
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml + "\n")
    line = one_error_line(droopmpc("run", "--configuration", "scenario", "--out",
                                   str(tmp_path / "o"), "--config", str(cfg)))
    assert message in line and not (tmp_path / "o").exists()


# -- as runs ------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("configuration", ["rule", "scenario"])
def test_the_new_controllers_make_normal_runs_that_resume_bit_for_bit(tmp_path,
                                                                      configuration):
    """A run of 1 h resumed to 2 h equals a 2-h run (steps but the solve time, and the
    plant table); the recorded bounds are what the controller planned with (the
    median for the rules, the first K scenarios' envelope for the scenario MPC);
    validate and plot read the folder."""
    from cosim.engine.loop import prepare
    from cosim.studies.closed_loop import run

    cfg = ExperimentConfig.from_dict({"scenario": {"K": 4}}).with_hours(2.0)
    straight = run(cfg, configuration, tmp_path / "straight")
    run(cfg.with_hours(1.0), configuration, tmp_path / "resumed")
    resumed = run(None, None, tmp_path / "resumed", resume=True, hours=2.0)
    for f in (straight, resumed):
        assert f.status()["status"] == "complete" and f.status()["gains"] == configuration
    a = pd.read_csv(straight.path / "steps.csv").drop(columns=["solve_time"])
    b = pd.read_csv(resumed.path / "steps.csv").drop(columns=["solve_time"])
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert ((straight.path / "plant.csv.gz").read_bytes()
            == (resumed.path / "plant.csv.gz").read_bytes())
    fc = prepare(cfg, configuration).forecaster
    for k in range(4):
        if configuration == "rule":
            want = fc.bounds(k, "median")
        else:
            pv, load = (v[:4] for v in fc.scenarios(k))
            want = {"w_PV_low": pv.min(0), "w_PV_high": pv.max(0), "w_L_low": load.min(0),
                    "w_L_high": load.max(0)}
        for key, v in want.items():
            assert a[f"{key}_0"][k] == v[0]
    assert set(a["path"]) == ({"rule"} if configuration == "rule" else {"optimal"})
    for cmd in ("validate", "plot"):
        res = droopmpc(cmd, str(straight.path))
        assert res.returncode == 0, res.stderr


@pytest.mark.slow
def test_a_campaign_task_of_the_new_controllers_is_the_run_droopmpc_run_makes(tmp_path):
    """rule and scenario in one campaign window: each task equals `droopmpc run
    --configuration NAME` at the window's start, bit for bit (steps but the solve time, and
    the plant table), and the summary compares them against fixed."""
    import subprocess
    import sys

    cfg = tmp_path / "c.toml"
    cfg.write_text('[campaign]\nstarts = ["2012-05-16 06:00"]\nwindow_hours = 2.0\n'
                   'configurations = ["fixed", "rule", "scenario"]\n')
    out = tmp_path / "camp"
    cli = [sys.executable, "-m", "cosim.cli"]
    res = subprocess.run([*cli, "campaign", "--config", str(cfg), "--out", str(out),
                          "--workers", "2", "--quiet"], capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    summary = (out / "summary.md").read_text()
    assert "| rule | 1 |" in summary and "| scenario | 1 |" in summary
    assert (out / "reliability.png").stat().st_size > 0
    # the forecast box: the summary's share is the runs' own, its figure drawn, and
    # windows.csv holds every horizon step's coverage in a column of its own
    assert (out / "box.png").stat().st_size > 0
    import json

    for name in ("fixed", "rule", "scenario"):
        share = json.loads((out / "runs" / name / "20120516T0600" / "metrics.json"
                            ).read_text())["box"]["outside_share"]
        row = next(r for r in summary.splitlines()
                   if r.startswith("| Time outside the box"))
        assert f"{share:.1%}" in row
    head = (out / "windows.csv").read_text().splitlines()[0].split(",")
    assert "box.sample_coverage.load.0" in head and "box.outside_share" in head
    run_cfg = tmp_path / "run.toml"
    run_cfg.write_text('[data]\nstart = "2012-05-16 06:00"\n')
    for name in ("rule", "scenario"):
        single = tmp_path / name
        res = droopmpc("run", "--configuration", name, "--hours", "2", "--config", str(run_cfg),
                       "--out", str(single), "--quiet")
        assert res.returncode == 0, res.stderr
        task = out / "runs" / name / "20120516T0600"
        a = pd.read_csv(single / "steps.csv").drop(columns=["solve_time"])
        b = pd.read_csv(task / "steps.csv").drop(columns=["solve_time"])
        pd.testing.assert_frame_equal(a, b, check_exact=True)
        assert (single / "plant.csv.gz").read_bytes() == (task / "plant.csv.gz").read_bytes()
