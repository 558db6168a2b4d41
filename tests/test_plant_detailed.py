"""The detailed plant (DroopMicrogridEMT): an FMU like the phasor plant, its steady
state and trajectories against the independent complex-phasor statement of its
equations (plant.detailed_reference), the droop law's closed-form steady state,
Q-V sharing, the network's energy balance, small-signal stability over the gain
range, and its convergence to the phasor plant, at order 1, as its fast dynamics
vanish."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from controller import MicrogridParameters
from cosim.config import ExperimentConfig
from microgrid import paper
from plant import FMUPlant, PlantError
from plant.build import build_fmu
from plant.convergence import convergence
from plant.detailed_reference import DetailedModel, Operating
from plant.generate import n_states
from plant.parameters import DetailedDynamics

FOUR_UNITS = Path(__file__).parent.parent / "examples" / "four_units.toml"
INPUTS = dict(u_F=1.0, u_B=0.0, u_PV=0.5, chi_F=0.5, chi_B=0.5, w_PV=0.5, w_L=1.2,
              delta_F=True)
TABLE_II = MicrogridParameters()


def test_the_detailed_fmu_validates(detailed_fmu):
    """(Its committed sources are the generator's: tests/test_fmu_build.py.)"""
    assert validate_fmu(str(detailed_fmu)) == []


def test_it_has_the_phasor_plants_inputs_and_outputs_and_more(detailed_fmu, fmu_path):
    with FMUPlant(detailed_fmu) as d, FMUPlant(fmu_path) as p:
        assert d.inputs == p.inputs
        assert set(p.outputs) < set(d.outputs)
        assert {"V_pcc", "q_F", "q_B", "v_F", "i_B", "E_loss", "W_net"} <= set(d.outputs)


def test_the_four_unit_topology_builds_validates_and_starts(tmp_path):
    T = ExperimentConfig.from_toml(FOUR_UNITS).topology
    path = build_fmu(tmp_path, topology=T, model="DroopMicrogridEMT")
    assert validate_fmu(str(path)) == []
    assert n_states(T, DetailedDynamics()) == 16 * 4 + 2 + 14
    inputs = dict(u_F1=0.5, u_F2=0.5, u_B1=0.0, u_B2=0.0, u_PV=0.0, w_PV=0.0, w_L=1.0,
                  delta_F1=True, delta_F2=True)
    with FMUPlant(path, inputs=inputs) as p:
        p.step_to(5.0)
        out = p.get("p_F1", "p_F2", "p_B1", "p_B2", "E_loss", "mu")
    # droop sharing with equal gains: the deviation from the setpoint is the same
    dev = [out["p_F1"] - 0.5, out["p_F2"] - 0.5, out["p_B1"], out["p_B2"]]
    assert np.ptp(dev) < 1e-6
    assert sum(out[k] for k in ("p_F1", "p_F2", "p_B1", "p_B2")) > 1.0  # plus line losses


def test_a_bad_coupling_reactance_is_refused_in_one_line(detailed_fmu):
    with pytest.raises(PlantError) as err:
        FMUPlant(detailed_fmu, parameters=dict(X_B=0.01), inputs=INPUTS)
    assert "X_B = 0.01 must be at least" in str(err.value)


def _reference_state(model: DetailedModel, inputs=INPUTS) -> np.ndarray:
    return model.steady_state(Operating(u=(inputs["u_F"], inputs["u_B"]),
                                        chi=(inputs["chi_F"], inputs["chi_B"]),
                                        w_L=inputs["w_L"], p_PV=inputs["u_PV"]))


def test_its_start_is_the_reference_models_steady_state(detailed_fmu):
    """Newton in C from the droop law's steady state against scipy's root of the
    complex statement: powers, PCC voltage, reactive powers."""
    model = DetailedModel(paper())
    y = _reference_state(model)
    n = model.n
    with FMUPlant(detailed_fmu, inputs=INPUTS) as p:
        out = p.get("pm_F", "pm_B", "qm_F", "qm_B", "V_pcc", "mu")
    assert [out["pm_F"], out["pm_B"]] == pytest.approx(y[n:2 * n], abs=1e-9)
    assert [out["qm_F"], out["qm_B"]] == pytest.approx(y[2 * n:3 * n], abs=1e-9)
    assert out["V_pcc"] == pytest.approx(abs(y[-3] + 1j * y[-2]), abs=1e-9)
    # the common frequency deviation: the droop law at the filtered power
    assert out["mu"] == pytest.approx(0.5 * (y[n] - 1.0), abs=1e-9)


def test_a_load_step_follows_the_reference_model_and_settles_on_the_droop_law(detailed_fmu):
    model = DetailedModel(paper())
    y0 = _reference_state(model)
    op = Operating(u=(1.0, 0.0), chi=(0.5, 0.5), w_L=1.5, p_PV=0.5)
    times = np.array([0.005, 0.05, 0.5, 2.0])
    ref = solve_ivp(lambda t, y: model.rhs(y, op), (0, times[-1]), y0, method="Radau",
                    t_eval=times, rtol=1e-9, atol=1e-11)
    n = model.n
    with FMUPlant(detailed_fmu, inputs=INPUTS, parameters=dict(rtol=1e-8, atol=1e-10)) as p:
        p.set(w_L=1.5)
        got = []
        for t in times:
            p.step_to(t)
            got.append([p.get("pm_F")["pm_F"], p.get("pm_B")["pm_B"]])
        assert np.abs(np.array(got) - ref.y[n:2 * n].T).max() < 1e-6
        p.step_to(60.0)
        o = p.get("p_F", "p_B", "pm_F", "mu_F", "mu_B", "mu", "p_PV", "p_load", "E_loss")
    # the droop law's steady state: one frequency, p_i = u_i + mu / chi_i, and the
    # units carry the load, less the PV, plus the lines' losses (the loss rate is
    # read off E_loss over the settled last part)
    assert o["mu_F"] == pytest.approx(o["mu_B"], abs=1e-9)
    assert o["mu"] == pytest.approx(o["mu_F"], abs=1e-8)
    assert o["p_F"] - 1.0 == pytest.approx(o["mu"] / 0.5, abs=1e-8)
    assert o["p_B"] == pytest.approx(o["mu"] / 0.5, abs=1e-8)
    assert o["p_load"] == pytest.approx(1.5, abs=1e-9)


def test_q_v_droop_shares_reactive_power_by_its_gains(detailed_fmu):
    """A reactive load step (tan_phi_L 0 -> 0.5) shares as the Q-V droop's gains
    n_i = n_q / s_i (ratings s_F = 2, s_B = 1) in series with the reactance X_i
    behind each unit's droop voltage: dq_F / dq_B = (X_B + n_B) / (X_F + n_F), the
    linearised closed form (V near 1); the steeper the droop, the nearer the gains'
    own ratio n_B / n_F = 2."""
    base = dict(INPUTS, u_PV=0.0, w_PV=0.0)
    ratios = []
    for n_q in (0.05, 0.2, 1.0):
        q = []
        for tan_phi in (0.0, 0.5):
            with FMUPlant(detailed_fmu, inputs=base,
                       parameters=dict(n_q=n_q, tan_phi_L=tan_phi)) as p:
                p.step_to(30.0)
                q.append(p.get("q_F", "q_B"))
        ratios.append((q[1]["q_F"] - q[0]["q_F"]) / (q[1]["q_B"] - q[0]["q_B"]))
        if n_q <= 0.2:
            assert ratios[-1] == pytest.approx((0.1 + n_q) / (0.1 + n_q / 2), rel=0.03)
    assert ratios[0] < ratios[1] < ratios[2] < 2.0


def test_the_network_conserves_energy_to_solver_tolerance(detailed_fmu):
    """sum_i E_i + E_PV = E_load + E_loss + (W_net(t) - W_net(0)) through a load step,
    a gain swap and an FC start-up transient."""
    keys = ("E_F", "E_B", "E_PV", "E_load", "E_loss", "W_net")
    with FMUPlant(detailed_fmu, inputs=dict(INPUTS, delta_F=False, u_F=0.0),
               parameters=dict(rtol=1e-9, atol=1e-12)) as p:
        w0 = p.get("W_net")["W_net"]
        p.step_to(1.0)
        p.set(w_L=1.6, chi_B=3.141, delta_F=True, u_F=1.0)
        p.step_to(3.0)
        p.set(chi_F=0.314)
        p.step_to(20.0)
        o = p.get(*keys)
    supplied = o["E_F"] + o["E_B"] + o["E_PV"]
    balance = supplied - o["E_load"] - o["E_loss"] - (o["W_net"] - w0)
    assert abs(balance) < 1e-9 * max(supplied, 1e-3) + 1e-12
    assert o["E_loss"] > 0


@pytest.mark.parametrize("op", [
    Operating(u=(0.2, 0.1), chi=(1, 1), w_L=0.3),
    Operating(u=(1.0, 0.0), chi=(1, 1), w_L=1.2, p_PV=0.5),
    Operating(u=(2.0, 0.8), chi=(1, 1), w_L=2.8),
    Operating(u=(0.2, -1.0), chi=(1, 1), w_L=0.5, p_PV=3.0),
])
def test_the_default_design_is_small_signal_stable_over_the_gain_range(op):
    """Every mode of the linearised detailed plant in the open left half-plane for
    the corners of [chi_min, chi_max]^2 and the middle, at light, medium and heavy
    load and at full PV charging the battery."""
    model = DetailedModel(paper())
    grid = (TABLE_II.chi_min, 1.0, TABLE_II.chi_max)
    for chi in itertools.product(grid, repeat=2):
        ev = model.modes(Operating(u=op.u, chi=chi, w_L=op.w_L, p_PV=op.p_PV))
        assert ev.real.max() < -0.5, (chi, ev[np.argmax(ev.real)])


def test_the_feed_forward_of_the_source_design_would_be_unstable_here():
    """Why F_ff = 0 by default: Pogaku et al.'s F = 0.75 with the virtual reactance
    that makes up X_i has a mode in the right half-plane near 1.5 krad/s."""
    model = DetailedModel(paper(), DetailedDynamics(F_ff=0.75))
    ev = model.modes(Operating(u=(0.2, 0.1), chi=(0.314, 0.314), w_L=0.3))
    bad = ev[ev.real > 0]
    assert bad.size and 1e3 < abs(bad[0].imag) < 2e3


@pytest.mark.parametrize("model", ["DroopMicrogrid", "DroopMicrogridEMT"])
def test_a_breaker_opening_late_in_a_run_is_the_one_at_its_start(model, fmu_path, detailed_fmu):
    """Both plants are time-invariant: an FC switched off under load, its current
    dropping to zero (microsecond transients in the detailed plant), started at
    t0 = 0, a day and a half into a run or a year into it, follows the same
    trajectory: the solvers neither refuse late in a run the steps such a
    transient needs nor round them to the ulps of t."""
    fmu = detailed_fmu if model == "DroopMicrogridEMT" else fmu_path
    off = dict(u_F=0.0, u_B=0.4, delta_F=False, chi_F=0.0)
    dt = np.r_[np.full(20, 1e-3), np.full(10, 0.1), np.full(5, 1.0)]
    out = []
    for t0 in (0.0, 127_800.0, 3.15e7):
        with FMUPlant(fmu, inputs=INPUTS, start_time=t0) as p:
            p.set(**off)
            rows, _ = p.sweep(t0 + np.r_[0.0, np.cumsum(dt)], {}, ("p_B", "mu"))
        out.append(rows)
    # to the solvers' tolerance; mu of the detailed plant is the PCC voltage's
    # angle rate, which swings by 10 rad/s within a millisecond here, and at a
    # year the sample instants themselves round to 4e-9 s
    for rows in out[1:]:
        np.testing.assert_allclose(rows, out[0], rtol=1e-3, atol=1e-5)


def test_faster_scales_the_fast_time_scales_alone():
    D = DetailedDynamics()
    assert D.faster(1.0) == D
    h = D.faster(0.5)
    assert (h.x_f, h.b_pcc, h.n_q, h.tau_L) == (D.x_f / 2, D.b_pcc / 2, D.n_q / 2, D.tau_L / 2)
    assert (h.K_iv, h.k_p_pll, h.k_i_pll) == (2 * D.K_iv, 2 * D.k_p_pll, 4 * D.k_i_pll)
    assert (h.K_pv, h.K_pc, h.k_lim, h.omega_n) == (D.K_pv, D.K_pc, D.k_lim, D.omega_n)
    with pytest.raises(ValueError, match="eps = 0 must lie in"):
        D.faster(0)


def test_with_its_fast_dynamics_vanishing_the_detailed_plant_tends_to_the_phasor_plant(
        detailed_fmu, fmu_path):
    """A 5-s ramped update (the study's): every quantity converges at order 1 in
    eps (the inner loops' lag and the losses are both O(eps)): the units' powers
    and droop frequencies, the PCC frequency and the PLL's, through the
    transient, and the power sharing that follows it."""
    c = convergence(detailed_fmu, fmu_path, T_ramp=5.0)
    orders = c.orders(c.errors)
    assert np.all((orders > 0.9) & (orders < 1.1)), orders
    end_orders = c.orders(c.ends)
    assert np.all((end_orders > 0.95) & (end_orders < 1.05)), end_orders
    assert c.errors[-1].max() < 1e-3


def test_after_a_stepped_update_the_power_error_floors_at_the_pcc_voltage(
        detailed_fmu, fmu_path):
    """A stepped update: the droop frequencies still converge at order 1, and so
    does the sharing after the transient; the transient powers converge until
    the PCC voltage, which the phasor plant holds at V_0 and the detailed network
    moves by dV with the reactive flows, bounds their error by |p| dV."""
    c = convergence(detailed_fmu, fmu_path, T_ramp=0.0)
    mu_orders = c.orders(c.errors[:, 2:4])
    assert np.all((mu_orders > 0.85) & (mu_orders < 1.15)), mu_orders
    end_orders = c.orders(c.ends)
    assert np.all((end_orders > 0.95) & (end_orders < 1.05)), end_orders
    assert c.dV[-1] > 1e-3  # the floor does not vanish with eps
    assert c.errors[-1, :2].max() < c.p_peak * c.dV[-1]


LIGHT = dict(u_F=0.05, u_B=0.05, u_PV=0.0, chi_F=0.5, chi_B=0.5, w_PV=0.0, w_L=0.1,
             delta_F=True)


@pytest.mark.parametrize("plant", ["phasor", "detailed"])
@pytest.mark.parametrize("X, held", [(0.1, True), (1.0, False)])
def test_a_load_step_beyond_the_synchronism_limit_is_an_fmi_error_in_both_plants(
        fmu_path, detailed_fmu, plant, X, held):
    """w_L 0.1 -> 2.5 with X = 1 pu: the phasor plant's network cannot carry it (R = 2
    pu), the detailed plant's voltages diverge; both end in fmi2Error with the time
    and values, on the first 10-ms step (the detailed plant's step returns: its
    voltages are bounded). With X = 0.1 pu both ride through (docs/plant.md maps
    the limits)."""
    fmu = fmu_path if plant == "phasor" else detailed_fmu
    with FMUPlant(fmu, parameters=dict(X_F=X, X_B=X), inputs=LIGHT) as p:
        p.step_to(1.0)
        p.set(w_L=2.5)
        if held:
            for _ in range(100):
                p.step(0.01)
            out = p.get(*(("V_pcc",) if plant == "detailed" else ()), "p_F", "p_B")
            assert out["p_F"] + out["p_B"] > 2.4
            assert plant == "phasor" or 0.9 < out["V_pcc"] < 1.1
            return
        with pytest.raises(PlantError, match=r"loss of synchronism at t = 1(\.00\d*)? s") as err:
            p.step(0.01)
    text = str(err.value)
    if plant == "detailed":
        assert "bound 2 pu" in text and "w_L = 2.5" in text and "V_pcc = " in text
    else:
        assert "R = " in text and "w_L = 2.5" in text


def test_the_detailed_plant_is_unstable_beyond_its_design_reactance(detailed_fmu):
    """X = 0.5 pu, started in its steady state at light load: the inner loops'
    virtual impedance (X - x_k) is beyond what the design holds, the voltages grow
    and the FMU says so within 0.1 s instead of stepping on."""
    with (FMUPlant(detailed_fmu, parameters=dict(X_F=0.5, X_B=0.5), inputs=LIGHT) as p,
          pytest.raises(PlantError, match="loss of synchronism at t = 0.0")):
        for _ in range(100):
            p.step(0.001)
