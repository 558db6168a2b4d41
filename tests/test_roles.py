"""Unit roles as declarations, shown with a role the paper does not have: a diesel
set's minimum up time, in Problem 1, the scenario problem, both FMUs, the
reference plant, the closed loop and the metrics.

Problem 1's up-time rows are checked against an independent statement of the
rule: every commitment of the horizon enumerated, the ones a plain simulation of
the run timer allows kept, each solved with its commitment fixed on the unit's
FC twin (the same unit without the role), the best of them the optimum.
"""

from __future__ import annotations

import itertools
import subprocess
import sys
from dataclasses import asdict

import numpy as np
import pandas as pd
import pytest
from exact import EXACT, assert_optimal

from controller import MicrogridParameters, MinmaxMPC, ParameterError
from controller.backends import make_backend
from controller.instances import random_instance
from controller.problem import Problem1
from controller.registry import registry
from controller.roles import held_steps, up_steps
from controller.scenario import ScenarioMPC, ScenarioSettings
from microgrid import Battery, Diesel, FuelCell, Topology
from microgrid.roles import ROLES, UP_TIME

P = MicrogridParameters()
D = Diesel("D", p_min=0.2, p_max=2.0, c_Fru=0.13, c_Fru_lin=1.56, c_Fsw=0.2, up_time=1.5)
B = Battery("B", p_min=-1.0, p_max=1.0, x_min=0.2, x_max=3.0, x_0=0.3, c_B=0.1)
T = Topology((D, B))
# the same unit without a minimum up time
TWIN = Topology((FuelCell(**{k: v for k, v in asdict(D).items()
                             if k not in ("up_time", "on_time_0")}), B))


def honours(seq, prev: int, on_time: float, up_time: float, dT: float) -> bool:
    """Whether the on/off bits ``seq`` keep the minimum up time: a plain simulation
    of the run timer (hours on at each stop), independent of the rows."""
    run, last = (on_time if prev else 0.0), prev
    for b in seq:
        if last and not b and run < up_time - 1e-9:
            return False
        run = (run if last else 0.0) + dT if b else 0.0
        last = b
    return True


def test_the_rule_in_steps():
    """ceil(up_time / dT) steps from a start, ceil((up_time - on_time) / dT) left."""
    assert up_steps(1.5, 0.5) == 3 and up_steps(1.2, 0.5) == 3 and up_steps(0.5, 0.5) == 1
    assert held_steps(1.5, 0.0, 0.5) == 3 and held_steps(1.5, 1.0, 0.5) == 1
    assert held_steps(1.5, 1.5, 0.5) == 0 and held_steps(1.5, 4.0, 0.5) == 0
    assert held_steps(1.5, 1.0 - 1e-12, 0.5) == 1   # a timer a rounding short


# a load above what the battery delivers in one step only: the diesel set must start
# for it and, once started, run its up time
PEAK = np.array([0.3, 0.3, 1.8, 0.3, 0.3, 0.3])


@pytest.mark.parametrize("seed, prev, on_time, peak", [
    (1, 1, 0.0, False), (2, 1, 0.5, False), (3, 0, 0.0, False), (4, 1, 1.5, False),
    (5, 0, 0.0, True), (6, 1, 0.5, True)])
def test_problem1_with_an_up_time_equals_the_best_commitment_that_keeps_it(seed, prev,
                                                                          on_time, peak):
    inst = random_instance(np.random.default_rng(seed), P)
    # a surplus that makes stopping the diesel set worth it, or a peak that makes
    # starting it worth it for one step
    inst = dict(inst, w_L_low=0.3 * inst["w_L_low"], w_L_high=0.3 * inst["w_L_high"])
    if peak:
        inst.update(w_L_low=PEAK - 0.02, w_L_high=PEAK + 0.02, w_PV_low=np.zeros(P.J),
                    w_PV_high=np.zeros(P.J), x0=2.0)
    backend = make_backend(EXACT)
    with_role = Problem1(P, "adaptive", topology=T)
    pvec = with_role.parameter_vector(x0=inst["x0"], delta_prev=prev, on_time=on_time,
                                      **{k: inst[k] for k in ("w_PV_low", "w_PV_high",
                                                              "w_L_low", "w_L_high")})
    best = backend.solve(with_role, pvec, None)
    assert best.status == "optimal", best.message
    fixed = Problem1(P, "adaptive", topology=TWIN, fixed_commitment=True)
    base = fixed.parameter_vector(inst["x0"], prev, inst["w_PV_low"], inst["w_PV_high"],
                                  inst["w_L_low"], inst["w_L_high"])
    costs = []
    for seq in itertools.product((0, 1), repeat=P.J):
        if honours(seq, prev, on_time, D.up_time, P.dT):
            r = backend.solve(fixed, np.concatenate([base, seq]), None)
            if r.status == "optimal":
                costs.append(r.objective)
    assert costs
    assert best.objective == pytest.approx(min(costs), rel=1e-6, abs=1e-7)
    # and the rows bind: without them the optimum is lower on these instances
    free = backend.solve(Problem1(P, "adaptive", topology=TWIN), base, None)
    if (prev and on_time < D.up_time) or peak:
        assert free.objective < best.objective - 1e-6


def test_the_mpc_keeps_a_started_diesel_on_and_stops_it_when_it_may():
    """The same expensive instance: held on while the timer is short, off once the
    up time has passed; a bad or missing on_time is refused naming it."""
    inst = random_instance(np.random.default_rng(5), P)
    inst = dict(inst, w_L_low=0.2 * inst["w_L_low"], w_L_high=0.2 * inst["w_L_high"],
                w_PV_low=0 * inst["w_PV_low"], w_PV_high=0 * inst["w_PV_high"], x0=2.0)
    mpc = MinmaxMPC(P, "adaptive", settings=EXACT, topology=T)
    held = mpc.solve(**dict(inst, delta_prev=1), on_time=0.5)
    free = mpc.solve(**dict(inst, delta_prev=1), on_time=1.5)
    assert_optimal(held, free)
    assert list(held.trajectories["delta_D"][:2]) == [1.0, 1.0]
    assert free.delta["D"] == 0
    with pytest.raises(ParameterError, match=r"on_time .*must be given"):
        mpc.solve(**dict(inst, delta_prev=1))
    with pytest.raises(ParameterError, match=r"on_time = -1.0 must be a finite number >= 0"):
        mpc.solve(**dict(inst, delta_prev=1), on_time=-1.0)
    with pytest.raises(ParameterError, match=r"on_time is given, but no unit"):
        MinmaxMPC(P, "adaptive", settings=EXACT).solve(**dict(inst, delta_prev=1),
                                                       on_time=1.0)


def test_the_scenario_mpc_keeps_the_up_time_in_every_scenario():
    rng = np.random.default_rng(7)
    sc = ScenarioSettings(K=3)
    mpc = ScenarioMPC(P, "fixed", settings=EXACT, topology=T, scenario=sc)
    pv = np.zeros((3, P.J))
    load = np.clip(rng.normal(0.25, 0.05, (3, P.J)), 0.05, None)
    held = mpc.solve(x0=2.0, delta_prev=1, w_PV=pv, w_L=load, on_time=0.5)
    free = mpc.solve(x0=2.0, delta_prev=1, w_PV=pv, w_L=load, on_time=1.5)
    assert_optimal(held, free)
    assert held.delta["D"] == 1 and free.delta["D"] == 0
    x = mpc.last_point
    for s in range(3):   # every scenario's own bits beyond the robust horizon
        seq = [int(round(x[mpc.problem.index[f"delta_D[{j}]"] if j < sc.robust_horizon
                         else mpc.problem.index[f"delta_D_s{s}[{j}]"]])) for j in range(P.J)]
        assert honours(seq, 1, 1.5, D.up_time, P.dT)


def test_roles_are_declared_once_and_every_layer_has_each():
    from controller.roles import STATEMENTS
    from cosim.analyses.metrics import ROLE_METRICS
    from plant.parameters import ROLE_PLANT
    names = [r.name for r in ROLES]
    assert list(STATEMENTS) == names and set(ROLE_PLANT) == set(names)
    assert set(ROLE_METRICS) == set(names)
    assert D.has(UP_TIME) and D.switched and not D.stores
    assert T.having(UP_TIME) == (D,) and TWIN.having(UP_TIME) == ()
    with pytest.raises(ParameterError, match=r"unit D up_time = 0.0 is outside"):
        Diesel("D", p_min=0.2, p_max=2.0, c_Fru=0.1, c_Fru_lin=1.0, c_Fsw=0.2, up_time=0.0)
    with pytest.raises(ParameterError, match=r"on_time_0 = 1.0 must be 0 while delta_0 = 0"):
        Diesel("D", p_min=0.2, p_max=2.0, c_Fru=0.1, c_Fru_lin=1.0, c_Fsw=0.2, delta_0=0,
               up_time=1.0, on_time_0=1.0)
    # a controller that does not plan for the role refuses the microgrid in one line
    why = next(t for t in registry().types if t.name == "rule").refuses(T)
    assert why == ("controller 'rule' does not plan for units with the role up_time (D); "
                   "it plans for storage, switched")


def _timers(plant_factory, topology):
    """The run timer of D through start, early stop, restart and a stop in time."""
    plant = plant_factory.open({}, {"delta_D": True, "u_D": 0.5, "chi_D": 0.5,
                                    "u_B": 0.0, "chi_B": 0.5, "w_L": 0.5})
    out = []
    try:
        for t, delta in ((1800.0, False), (3600.0, True), (9000.0, False), (10800.0, None)):
            plant.step_to(t)
            out.append((plant.time, *plant.get_vector(("t_on_D",)),
                        *plant.get_flags(("early_D",))))
            if delta is not None:
                plant.set(delta_D=delta, chi_D=0.5 if delta else 0.0,
                          u_D=0.5 if delta else 0.0)
        state = plant.serialize()
        plant.deserialize(state, plant.time)
        out.append((plant.time, *plant.get_vector(("t_on_D",)), *plant.get_flags(("early_D",))))
    finally:
        plant.close()
    return out


def test_both_plants_time_the_runs_and_flag_an_early_stop():
    from plant.build import build_fmu
    from plant.fmu import FMUFactory
    from plant.reference_plant import ReferenceFactory

    topo = Topology((Diesel("D", p_min=0.2, p_max=2.0, c_Fru=0.1, c_Fru_lin=1.0, c_Fsw=0.2,
                            up_time=1.5, on_time_0=0.25), B))
    fmu = _timers(FMUFactory(build_fmu(topology=topo)), topo)
    ref = _timers(ReferenceFactory(topo), topo)
    # on since -900 s: 2700 s on at 1800 s; stopped there before its 5400 s, flagged;
    # restarted at 3600 s (flag cleared), stopped at 9000 s = 5400 s on, not flagged
    assert [(t, on, early) for t, on, early in fmu] == pytest.approx(
        [(1800.0, 2700.0, 0), (3600.0, 0.0, 1), (9000.0, 5400.0, 0), (10800.0, 0.0, 0),
         (10800.0, 0.0, 0)])
    assert fmu == pytest.approx(ref)


@pytest.mark.parametrize("model", ["DroopMicrogrid", "DroopMicrogridEMT"])
def test_a_diesel_fmu_is_valid_and_declares_its_role(model):
    import fmpy
    from fmpy.validation import validate_fmu

    from plant.build import build_fmu
    path = build_fmu(topology=T, model=model)
    assert validate_fmu(str(path)) == []
    md = {v.name: v for v in fmpy.read_model_description(str(path)).modelVariables}
    assert md["up_time_D"].causality == "parameter" and md["up_time_D"].unit == "h"
    assert md["t_on_D"].unit == "s" and md["early_D"].type == "Boolean"
    assert "Diesel D" in md["p_D"].description


@pytest.mark.slow
def test_a_diesel_runs_its_minimum_up_time_in_the_closed_loop(tmp_path):
    """12 h of the adaptive MPC on examples/diesel.toml: every run of D that ends
    lasts at least its up time, the plant flags no early stop, the steps record the
    measured timer, and the rule controller is refused before anything is written."""
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "cosim.cli", "run", "--config", "examples/diesel.toml",
           "--configuration", "adaptive", "--hours", "12", "--out", str(out)]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    steps = pd.read_csv(out / "steps.csv")
    plant = pd.read_csv(out / "plant.csv.gz")
    seq = steps["delta_D"].astype(int).tolist()
    assert honours(seq, 1, 0.0, 2.0, P.dT)
    assert plant["early_D"].max() == 0
    on = steps["delta_prev_D"].to_numpy() > 0
    assert np.all(steps["on_time_measured_D"].to_numpy()[~on] == 0)
    import json
    units = json.loads((out / "metrics.json").read_text())["units"]
    assert units["D"]["kind"] == "diesel" and units["D"]["short_runs"] == 0
    refused = subprocess.run([*cmd[:7], "rule", "--hours", "1", "--out",
                              str(tmp_path / "rule")], capture_output=True, text=True)
    assert refused.returncode != 0 and not (tmp_path / "rule").exists()
    assert refused.stderr.strip().splitlines()[-1].endswith(
        "controller 'rule' does not plan for units with the role up_time (D); it plans "
        "for storage, switched")
    assert "Traceback" not in refused.stderr


@pytest.mark.slow
def test_a_diesel_run_resumed_is_the_uninterrupted_run_bit_for_bit(tmp_path):
    """1.5 h, then extended to 3 h by --resume: the measured on_time comes from the
    restored plant, and the tables are the 3-h run's."""
    from cosim.config import ExperimentConfig
    from cosim.studies.closed_loop import run

    cfg = ExperimentConfig.from_toml("examples/diesel.toml").with_hours(3.0)
    whole = run(cfg, "adaptive", tmp_path / "whole")
    part = run(cfg.with_hours(1.5), "adaptive", tmp_path / "part")
    part = run(None, None, part.path, resume=True, hours=3.0)
    steps = part.read_steps()
    assert list(steps["on_time_measured_D"]) == pytest.approx(0.5 * np.arange(6))
    cols = [c for c in whole.read_steps().columns if c != "solve_time"]
    pd.testing.assert_frame_equal(steps[cols], whole.read_steps()[cols])
    pd.testing.assert_frame_equal(part.read_plant(), whole.read_plant())
