"""The plant FMU generated for larger microgrids (plant.generate, model.c for N units).

Against closed forms (the N-unit synchronized sharing, a saturated unit, a
battery held at its energy limit), against an independent Radau reference
written with absolute angles and phasors (plant.reference_ode.rhs), and
as an FMI artefact (validate_fmu, names, errors)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from controller.instances import scaled_topology
from microgrid import Topology
from plant import FMUPlant, PlantError, droop_sharing
from plant.build import build_fmu
from plant.parameters import PlantDynamics
from plant.reference_ode import powers, rhs, steady_start

PER_UNIT = {"F2": {"X": 0.15, "tau": 0.8}, "B2": {"X": 0.08, "tau": 0.3}}


def with_plant(topology: Topology, per_unit: dict) -> Topology:
    """The topology with some units' plant data (X, tau) changed."""
    return Topology(tuple(replace(u, **per_unit.get(u.name, {})) for u in topology.units))


@pytest.fixture(scope="module")
def four(tmp_path_factory):
    """2 FCs and 2 batteries of different sizes, reactances and filters."""
    T = with_plant(scaled_topology(2, 2), PER_UNIT)
    path = build_fmu(tmp_path_factory.mktemp("fmu4"), force=True, topology=T)
    return path, T, PlantDynamics()


def inputs4(**kw):
    base = dict(u_F1=1.0, u_F2=0.5, u_B1=0.0, u_B2=0.1, u_PV=0.3, w_PV=0.2, w_L=1.6,
                chi_F1=0.5, chi_F2=0.5, chi_B1=0.5, chi_B2=0.5, delta_F1=True, delta_F2=True)
    return {**base, **kw}


def test_generated_fmus_validate_and_name_their_units(four, tmp_path):
    path, T, dyn = four
    assert validate_fmu(str(path)) == []
    three = build_fmu(tmp_path, topology=scaled_topology(2, 1))
    assert validate_fmu(str(three)) == []
    with FMUPlant(path, inputs=inputs4()) as p:
        assert p.inputs == ("u_F1", "u_F2", "u_B1", "u_B2", "u_PV", "chi_F1", "chi_F2",
                            "chi_B1", "chi_B2", "w_PV", "w_L", "delta_F1", "delta_F2")
        for name in ("p_F2", "pm_B2", "mu_F1", "x_B1", "x_B2", "lim_soc_B2", "E_F2",
                     "u_ref_B2", "chi_ref_F2", "lim_F1", "p_min_B2", "x_0_B2", "X_F2"):
            assert name in p.variables, name
        assert p.get("X_F2", "tau_B2", "x_max_B2") == {"X_F2": 0.15, "tau_B2": 0.3,
                                                       "x_max_B2": 3.0 * 1.25}
    with FMUPlant(three, inputs=dict(u_F1=1.0, u_F2=0.5, u_B1=0.0, u_PV=0.0, w_PV=0.0, w_L=1.4,
                                  chi_F1=0.5, chi_F2=0.5, chi_B1=0.5, delta_F1=True,
                                  delta_F2=False)) as p:
        # one battery is named like any other: no special case for the paper's one
        assert "x_B1" in p.variables and "x" not in p.variables and "lim_soc_B1" in p.variables


@pytest.mark.parametrize("gains", [(0.5, 0.5, 0.5, 0.5), (3.141, 0.314, 1.2, 2.0),
                                   (0.314, 3.141, 3.141, 0.314)])
def test_four_units_settle_to_the_synchronized_sharing(four, gains):
    """After a step in load, PV, setpoints and gains: every unit's power is the N-unit
    closed form (8)-(9), and all run at the one frequency mu."""
    path, T, dyn = four
    chi = dict(zip(("chi_F1", "chi_F2", "chi_B1", "chi_B2"), gains, strict=True))
    new = inputs4(w_L=2.9, w_PV=1.1, u_PV=2.0, u_F1=1.2, u_F2=0.7, u_B1=-0.2, u_B2=0.3, **chi)
    p_ss, p_pv, mu = droop_sharing(new, w_PV=1.1, w_L=2.9)
    # the closed form by hand: mu = (w_L - p_PV - sum u_i) / sum 1/chi_i
    assert float(mu) == pytest.approx((2.9 - 1.1 - 1.2 - 0.7 + 0.2 - 0.3) / sum(
        1 / g for g in gains), abs=1e-15)
    with FMUPlant(path, inputs=inputs4()) as p:
        p.set(**new)
        p.advance(120.0, 1.0)
        out = p.get("p_F1", "p_F2", "p_B1", "p_B2", "p_PV", "mu", "mu_F1", "mu_F2", "mu_B1",
                    "mu_B2")
    for n in ("F1", "F2", "B1", "B2"):
        assert out[f"p_{n}"] == pytest.approx(float(p_ss[n]), abs=1e-6), n
        assert out[f"mu_{n}"] == pytest.approx(float(mu), abs=1e-6), n
    assert out["mu"] == pytest.approx(float(mu), abs=1e-6)
    assert out["p_PV"] == pytest.approx(1.1, abs=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("dt", [0.37, 5.0])
def test_four_units_match_an_independent_radau_reference(four, dt):
    """The transient itself, against the reference ODE (absolute angles, phasors, scipy
    Radau), F2 switched off: different gains, reactances and filters per unit."""
    path, T, dyn = four
    start = inputs4(chi_F1=3.141, chi_F2=0.314, chi_B1=0.314, chi_B2=1.5, delta_F2=False)
    new = dict(start, w_L=2.5, u_PV=1.5, w_PV=1.2, u_B1=-0.3, u_B2=0.4, u_F1=0.8)
    ref = solve_ivp(rhs, (0, 60), steady_start(start, T, dyn),
                    args=(new, T, dyn), method="Radau", rtol=1e-10, atol=1e-12,
                    dense_output=True)
    names = ("p_F1", "p_F2", "p_B1", "p_B2", "pm_F1", "pm_B2", "x_B1", "x_B2")
    with FMUPlant(path, inputs=start) as p:
        p.set(**new)
        times, data = p.advance(60.0, dt, names)
    expect = []
    for t in times:
        s = ref.sol(t)
        expect.append([*powers(s, new, T, dyn), s[4], s[7], s[9], s[10]])
    assert np.abs(data - np.array(expect)).max() < 1e-6


def test_a_saturated_fc_sits_on_its_limit_and_the_others_share_the_rest(four):
    """F1 asked for far more than p_max: its limiter holds it at p_max (2 pu), and the
    other three share the remaining load by droop among themselves (closed form)."""
    path, T, dyn = four
    new = inputs4(u_F1=3.5, w_L=3.0, w_PV=0.0, u_PV=0.0)
    with FMUPlant(path, inputs=inputs4()) as p:
        p.set(**new)
        p.advance(400.0, 5.0)
        out = p.get("p_F1", "p_F2", "p_B1", "p_B2", "lim_F1", "mu")
    assert out["p_F1"] == pytest.approx(2.0, abs=1e-5) and out["lim_F1"]
    rest = {k: v for k, v in new.items() if "F1" not in k}
    p_ss, _, mu = droop_sharing(rest, w_PV=0.0, w_L=3.0 - 2.0)
    for n in ("F2", "B1", "B2"):
        assert out[f"p_{n}"] == pytest.approx(float(p_ss[n]), abs=1e-4), n
    assert out["mu"] == pytest.approx(float(mu), abs=1e-4)


def test_a_full_battery_is_held_while_the_other_charges(four):
    """B2 starts full and both batteries are asked to charge from a PV surplus: B2 is
    held at zero charge (its energy limit), never above x_max, while the other three
    units share the rest by droop among themselves (the closed form (8)-(9) over
    F1, F2, B1 with the full load)."""
    path, T, dyn = four
    x_max = 3.0 * 1.25
    start = inputs4(u_B1=-0.3, u_B2=-0.3, u_F2=1.0, w_PV=1.5, u_PV=1.5, w_L=1.6)
    with FMUPlant(path, parameters={"x_0_B2": x_max}, inputs=start) as p:
        times, data = p.advance(120.0, 1.0, ("p_B2", "x_B2"))
        out = p.get("p_F1", "p_F2", "p_B1", "p_B2", "mu", "mu_F1", "mu_B1", "lim_B2",
                    "lim_soc_B2")
    assert data[:, 1].max() <= x_max + 1e-9
    assert out["p_B2"] == pytest.approx(0.0, abs=1e-6)
    assert out["lim_B2"] and out["lim_soc_B2"]
    rest = {k: v for k, v in start.items() if "B2" not in k}
    p_ss, _, mu = droop_sharing(rest, w_PV=1.5, w_L=1.6)
    for n in ("F1", "F2", "B1"):
        assert out[f"p_{n}"] == pytest.approx(float(p_ss[n]), abs=1e-5), n
    assert float(p_ss["B1"]) < -0.05            # B1 does charge
    for key in ("mu", "mu_F1", "mu_B1"):
        assert out[key] == pytest.approx(float(mu), abs=1e-5), key


def test_an_fc_switched_on_starts_from_zero_and_joins_the_sharing(four):
    path, T, dyn = four
    start = inputs4(delta_F2=False)
    with FMUPlant(path, inputs=start) as p:
        p.step_to(10.0)
        p.set(delta_F2=True)
        p.step_to(10.001)
        first = p.get("p_F2")["p_F2"]
        p.advance(120.0, 1.0)
        out = p.get("p_F1", "p_F2", "p_B1", "p_B2")
    assert abs(first) < 0.05   # a synchronizing breaker: no jump at connection
    p_ss, _, _ = droop_sharing(dict(start, delta_F2=True), w_PV=0.2, w_L=1.6)
    for n in ("F1", "F2", "B1", "B2"):
        assert out[f"p_{n}"] == pytest.approx(float(p_ss[n]), abs=1e-6), n


@pytest.mark.slow
def test_loss_of_synchronism_is_detected_for_four_units(tmp_path):
    """Weak coupling (X = 1.5 pu each, at most 4 x 0.67 pu through the network) and a
    load step beyond it: the step fails with a message that says so."""
    weak = {n: {"X": 1.5} for n in ("F1", "F2", "B1", "B2")}
    path = build_fmu(tmp_path, topology=with_plant(scaled_topology(2, 2), weak))
    start = inputs4(w_L=1.0, w_PV=0.0, u_PV=0.0, u_F1=0.3, u_F2=0.3, u_B1=0.2, u_B2=0.2)
    with FMUPlant(path, inputs=start) as p:
        p.set(w_L=3.2)
        with pytest.raises(PlantError, match=r"loss of synchronism.*4 of 4 grid-forming "
                                              r"units connected"):
            p.advance(60.0, 1.0)


def test_a_battery_parameter_out_of_range_is_named(four):
    path, _, _ = four
    with pytest.raises(PlantError, match=r"x_0_B2 = 9 must lie in \[x_min_B2, x_max_B2\]"):
        FMUPlant(path, parameters={"x_0_B2": 9.0}, inputs=inputs4())


@pytest.mark.parametrize("gains", [(0.5, 0.5, 0.5, 0.5), (3.141, 0.314, 0.314, 2.0)])
def test_four_unit_small_signal_model_predicts_the_fmus_transient(four, gains):
    """cosim.analyses.smallsignal for N units: after a small setpoint step the
    FMU's unit powers follow the linear model's response, and its modes (the 2N
    eigenvalues less the common rotation) are stable."""
    from cosim.analyses.smallsignal import coefficients, plant_modes, step_response

    path, T, dyn = four
    chi = dict(zip(("chi_F1", "chi_F2", "chi_B1", "chi_B2"), gains, strict=True))
    start = inputs4(**chi)
    p0, _, _ = droop_sharing(start, w_PV=start["w_PV"], w_L=start["w_L"])
    names = [u.name for u in T.units]
    a = np.array([u.V * dyn.V_0 / u.X for u in T.units])
    k = coefficients(np.array([float(p0[n]) for n in names]), a)
    tau = [u.tau for u in T.units]
    du = np.array([0.01, 0.0, 0.0, -0.005])
    m = plant_modes(gains, tau, k)
    assert len(m.eigenvalues) == 7 and m.sigma_min > 0
    with FMUPlant(path, inputs=start) as p:
        p.set(u_F1=start["u_F1"] + du[0], u_B2=start["u_B2"] + du[3])
        times, data = p.advance(8.0, 0.05, tuple(f"p_{n}" for n in names))
    lin = step_response(gains, tau, k, du, np.asarray(times))
    got = data - np.array([float(p0[n]) for n in names])
    assert np.abs(got - lin).max() < 2e-3 * np.abs(du).max(), np.abs(got - lin).max()
    assert np.abs(got).max() > 0.3 * np.abs(du).max()  # not vacuous: the powers move
