"""Plant physics against closed-form results and an independent stiff reference."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from microgrid import paper
from plant import FMUPlant, steady_state
from plant.parameters import PlantDynamics
from plant.reference_ode import powers, rhs, steady_start

DYN = PlantDynamics()


def _paper(x0: float):
    """The paper's microgrid with the battery starting at x0."""
    return paper({"microgrid": {"x_0": x0}})


@pytest.mark.parametrize("chi_F, chi_B", [(0.5, 0.5), (3.141, 0.314), (0.314, 3.141),
                                          (1.7, 2.2)])
def test_step_response_settles_to_droop_sharing(fmu_path, chi_F, chi_B, base_inputs):
    """After a step in load, PV and setpoints the plant settles to eq. (8)."""
    new = dict(base_inputs, chi_F=chi_F, chi_B=chi_B, w_L=2.6, w_PV=1.1, u_F=0.9, u_B=0.4, u_PV=2.0)
    ss = steady_state(**new)
    # closed form, eq. (8)-(9): mu = (w_L - p_PV - u_F - u_B) / (1/chi_F + 1/chi_B)
    mu = (2.6 - 1.1 - 0.9 - 0.4) / (1 / chi_F + 1 / chi_B)
    assert ss.mu == pytest.approx(mu, abs=1e-15)
    with FMUPlant(fmu_path, inputs=dict(base_inputs, chi_F=chi_F, chi_B=chi_B)) as p:
        p.set(**new)
        p.advance(60.0, 1.0)
        out = p.get("p_F", "p_B", "p_PV", "mu", "mu_F", "mu_B", "pm_F", "pm_B")
    assert out["p_F"] == pytest.approx(0.9 + mu / chi_F, abs=1e-6)
    assert out["p_B"] == pytest.approx(0.4 + mu / chi_B, abs=1e-6)
    assert out["p_PV"] == pytest.approx(1.1, abs=1e-6)
    for key in ("mu", "mu_F", "mu_B"):
        assert out[key] == pytest.approx(mu, abs=1e-6), key
    assert out["pm_F"] == pytest.approx(out["p_F"], abs=1e-6)


SLOW = pytest.mark.slow


@pytest.mark.parametrize("dt", [pytest.param(0.01, marks=SLOW), 0.37,
                                pytest.param(5.0, marks=SLOW), pytest.param(60.0, marks=SLOW)])
def test_matches_radau_reference_for_any_communication_step(fmu_path, dt, base_inputs):
    T = _paper(0.3)
    start = dict(base_inputs, chi_F=3.141, chi_B=0.314)
    new = dict(start, w_L=2.5, u_PV=1.5, w_PV=1.2, u_B=-0.3)
    ref = solve_ivp(rhs, (0, 60), steady_start(start, T, DYN), args=(new, T, DYN),
                    method="Radau", rtol=1e-10, atol=1e-12, dense_output=True)
    with FMUPlant(fmu_path, inputs=start) as p:
        p.set(**new)
        times, data = p.advance(60.0, dt, ("p_F", "p_B", "pm_F", "pm_B", "x_B"))
    expect = np.array([[*powers(ref.sol(t), new, T, DYN), *ref.sol(t)[[2, 3, 5]]]
                       for t in times])
    assert np.abs(data - expect).max() < 1e-6


@pytest.mark.slow
def test_one_long_communication_step_matches_reference(fmu_path, base_inputs):
    """A single 1800 s step (the MPC interval) lands where Radau does."""
    T = _paper(2.0)
    start = dict(base_inputs, chi_F=3.141, chi_B=0.314)
    new = dict(start, w_L=1.7, u_B=0.5, u_F=0.6)
    ref = solve_ivp(rhs, (0, 1800), steady_start(start, T, DYN), args=(new, T, DYN),
                    method="Radau", rtol=1e-10, atol=1e-12)
    with FMUPlant(fmu_path, parameters={"x_0_B": 2.0}, inputs=start) as p:
        p.set(**new)
        p.step(1800.0)
        out = p.get("p_F", "p_B", "x_B")
    p_F, p_B = powers(ref.y[:, -1], new, T, DYN)
    assert out["p_F"] == pytest.approx(p_F, abs=1e-6)
    assert out["p_B"] == pytest.approx(p_B, abs=1e-6)
    assert out["x_B"] == pytest.approx(ref.y[5, -1], abs=1e-9)


def test_soc_after_one_hour_at_constant_battery_power(fmu_path, base_inputs):
    """FC off, no PV: the battery carries the load alone, x(1 h) = x_0 - p_B * 1 h."""
    inputs = dict(base_inputs, delta_F=False, u_PV=0.0, w_PV=0.0, w_L=0.6, u_B=0.6)
    with FMUPlant(fmu_path, parameters={"x_0_B": 2.0}, inputs=inputs) as p:
        p.advance(3600.0, 60.0)
        out = p.get("x_B", "p_B", "p_F", "E_B", "E_L", "E_F")
    assert out["p_F"] == 0.0
    assert out["p_B"] == pytest.approx(0.6, abs=1e-9)
    assert out["x_B"] == pytest.approx(2.0 - 0.6 * 1.0, abs=1e-9)
    assert out["E_B"] == pytest.approx(0.6, abs=1e-9)
    assert out["E_L"] == pytest.approx(0.6, abs=1e-9)


def test_energy_integrals_equal_integrals_of_the_powers(fmu_path, base_inputs):
    """E_i from the FMU against Simpson's rule over the sampled powers."""
    from scipy.integrate import simpson

    rng = np.random.default_rng(7)
    names = ("p_F", "p_B", "p_PV", "w_L")
    totals = np.zeros(4)
    with FMUPlant(fmu_path, inputs=dict(base_inputs, chi_F=1.2, chi_B=0.8)) as p:
        for _ in range(8):
            p.set(w_L=float(rng.uniform(1.5, 2.5)), w_PV=float(rng.uniform(0, 1.5)),
                  u_F=float(rng.uniform(0.6, 1.4)), u_B=float(rng.uniform(-0.3, 0.3)))
            p.step(1e-7)  # the powers jump with the load (algebraic network): sample 0+
            first = p.get_vector(names)
            _, d = p.advance(20.0, 0.01, names)
            totals += simpson(np.vstack([first, d]), dx=0.01, axis=0) / 3600
        out = p.get("E_F", "E_B", "E_PV", "E_L", "E_shed", "x_B")
    for k, name in enumerate(("E_F", "E_B", "E_PV", "E_L")):
        assert out[name] == pytest.approx(totals[k], abs=1e-8), name
    # balance identity: E_F + E_B + E_PV = E_L - E_shed, and the SoC follows E_B
    assert out["E_F"] + out["E_B"] + out["E_PV"] == pytest.approx(
        out["E_L"] - out["E_shed"], abs=1e-9)
    assert out["x_B"] == pytest.approx(0.3 - out["E_B"], abs=1e-9)


def test_fc_off_battery_carries_the_whole_deviation(fmu_path, base_inputs):
    inputs = dict(base_inputs, delta_F=False, chi_B=0.8, u_B=0.3, w_L=1.0, w_PV=0.5, u_PV=0.5)
    with FMUPlant(fmu_path, inputs=inputs) as p:
        p.set(w_L=1.3)
        p.advance(60.0, 1.0)
        out = p.get("p_F", "p_B", "mu", "mu_F")
    assert out["p_F"] == 0.0 and out["mu_F"] == 0.0
    assert out["p_B"] == pytest.approx(1.3 - 0.5, abs=1e-9)
    # eq. (9a) with the FC off: chi_B (p_B - u_B) = mu
    assert out["mu"] == pytest.approx(0.8 * (0.8 - 0.3), abs=1e-6)


def test_fc_switched_on_mid_run_settles_to_sharing(fmu_path, base_inputs):
    inputs = dict(base_inputs, delta_F=False, chi_F=3.141, chi_B=0.314, u_B=0.5, w_L=1.4)
    with FMUPlant(fmu_path, inputs=inputs) as p:
        p.advance(30.0, 1.0)
        before = p.get("p_B")["p_B"]
        p.set(delta_F=True, u_F=0.8)
        p.step(1e-4)  # the breaker closes at zero angle difference: no power jump
        at_connection = p.get("p_F", "p_B")
        times, d = p.advance(60.0, 0.1, ("p_F", "p_B", "mu"))
        final = dict(inputs, delta_F=True, u_F=0.8)
    ss = steady_state(**final)
    assert abs(at_connection["p_F"]) < 2e-3
    assert at_connection["p_B"] == pytest.approx(before, abs=2e-3)
    assert np.all(np.isfinite(d))
    assert d[-1, 0] == pytest.approx(ss.p_F, abs=1e-6)
    assert d[-1, 1] == pytest.approx(ss.p_B, abs=1e-6)
    assert d[-1, 2] == pytest.approx(ss.mu, abs=1e-6)


def test_battery_at_x_min_stops_discharging_and_fc_picks_up(fmu_path, base_inputs):
    inputs = dict(base_inputs, u_B=0.6, u_F=0.8, w_L=1.4, w_PV=0.0, u_PV=0.0)
    with FMUPlant(fmu_path, parameters={"x_0_B": 0.2 + 0.6 * 60 / 3600}, inputs=inputs) as p:
        _, d = p.advance(600.0, 1.0, ("x_B", "p_B", "p_F"))
        flags = p.get("lim_B", "lim_soc_B")
    assert d[:, 0].min() >= 0.2 - 1e-6
    assert d[-1, 1] == pytest.approx(0.0, abs=1e-6)
    assert d[-1, 2] == pytest.approx(1.4, abs=1e-6)
    assert flags["lim_B"] and flags["lim_soc_B"]


def test_fc_saturates_and_battery_picks_up(fmu_path, base_inputs):
    inputs = dict(base_inputs, u_F=1.8, u_B=0.0, w_L=2.0, w_PV=0.0, u_PV=0.0)
    with FMUPlant(fmu_path, parameters={"x_0_B": 2.0}, inputs=inputs) as p:
        p.set(w_L=2.8)  # sharing would put p_F = 2.2 > p_F_max = 2
        p.advance(60.0, 1.0)
        out = p.get("p_F", "p_B", "p_shed", "lim_F")
    assert out["p_F"] == pytest.approx(2.0, abs=1e-6)
    assert out["p_B"] == pytest.approx(0.8, abs=1e-6)
    assert out["p_shed"] == 0.0 and out["lim_F"]


def test_both_saturated_load_shedding_closes_the_balance(fmu_path, base_inputs):
    inputs = dict(base_inputs, u_F=1.8, u_B=0.8, w_L=2.6, w_PV=0.0, u_PV=0.0)
    with FMUPlant(fmu_path, parameters={"x_0_B": 2.0}, inputs=inputs) as p:
        p.set(w_L=3.5)
        p.advance(60.0, 1.0)
        out = p.get("p_F", "p_B", "p_PV", "p_shed", "w_L", "shedding", "lim_F", "lim_B")
    assert out["p_F"] == pytest.approx(2.0, abs=1e-6)
    assert out["p_B"] == pytest.approx(1.0, abs=1e-6)
    assert out["p_shed"] == pytest.approx(0.5, abs=1e-12)
    assert out["p_F"] + out["p_B"] + out["p_PV"] == pytest.approx(
        out["w_L"] - out["p_shed"], abs=1e-12)
    assert out["shedding"] and out["lim_F"] and out["lim_B"]


def test_surplus_nobody_can_absorb_is_curtailed(fmu_path, base_inputs):
    inputs = dict(base_inputs, delta_F=False, u_B=-0.5, w_L=0.5, w_PV=1.0, u_PV=1.0)
    with FMUPlant(fmu_path, inputs=inputs) as p:
        p.set(w_PV=3.0, u_PV=3.0)  # net surplus 2.5 > charging limit 1
        p.advance(60.0, 1.0)
        out = p.get("p_B", "p_PV", "p_curt", "w_L")
    assert out["p_B"] == pytest.approx(-1.0, abs=1e-6)
    assert out["p_curt"] == pytest.approx(1.5, abs=1e-6)
    assert out["p_B"] + out["p_PV"] == pytest.approx(out["w_L"], abs=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("x0, change, release", [
    (2.99, dict(u_F=2.0, u_B=-1.0, chi_F=3.141, chi_B=0.314, w_L=1.5, w_PV=2.0, u_PV=2.0),
     dict(u_B=1.0, u_F=0.5, w_PV=0.0, u_PV=0.0)),  # surplus fills it, a deficit empties it
    (0.21, dict(u_F=0.2, u_B=1.0, chi_F=0.314, chi_B=3.141, w_L=2.0, w_PV=0.0, u_PV=0.0),
     dict(u_B=-1.0, w_L=1.0)),             # the reverse at x_min
])
def test_soc_never_leaves_its_bounds_and_matches_the_reference(fmu_path, x0, change,
                                                               release, base_inputs):
    """The slow PI limiter alone let x settle at 3.003 > x_max here: inside the band
    the energy limits are hard (the battery is held on them), so x stays within
    [x_min, x_max] to 1e-9 at every sample, and the FMU still matches the reference
    equations (DOP853: Radau's Newton iterations probe states beyond synchronism
    at the limit's kink)."""
    T = _paper(x0)
    prm = T.unit("B")
    start = dict(base_inputs, chi_F=change["chi_F"], chi_B=change["chi_B"])
    new = dict(base_inputs, **change)
    ref = solve_ivp(rhs, (0, 1800), steady_start(start, T, DYN), args=(new, T, DYN),
                    method="DOP853", rtol=1e-11, atol=1e-12, dense_output=True)
    with FMUPlant(fmu_path, parameters={"x_0_B": x0}, inputs=start) as p:
        p.set(**new)
        times, d = p.advance(1800.0, 0.5, ("x_B", "p_B"))
        held = p.get_flags(("lim_B",))[0]
        p.set(**release)  # the MPC turns the battery around: it leaves the limit
        _, d2 = p.advance(600.0, 0.5, ("x_B", "p_B"))
    assert np.all(d[:, 0] <= prm.x_max + 1e-9) and np.all(d[:, 0] >= prm.x_min - 1e-9)
    assert np.all(d2[:, 0] <= prm.x_max + 1e-9) and np.all(d2[:, 0] >= prm.x_min - 1e-9)
    assert abs(d[-1, 1]) < 1e-6 and held == 1  # held on the limit at the end
    assert d2[-1, 1] * release["u_B"] > 0.1  # and released
    x_ref = np.array([ref.sol(t)[5] for t in times])
    assert np.abs(d[:, 0] - x_ref).max() < 1e-7


def test_states_that_decay_to_zero_skip_the_subnormal_doubles(fmu_path, base_inputs):
    """At night the PV filter state decays towards 0. Left alone it passes through
    subnormal doubles (below 2.2e-308), where every operation costs ~100x (weekly
    campaign runs spent 5x longer in the FMU for it); the FMU sets such a state to
    exactly 0 instead. Until then the decay is the filter's closed form
    p(t) = p(0) exp(-t / tau_PV) to the solver's tolerances."""
    tiny = np.finfo(float).tiny
    with FMUPlant(fmu_path, inputs=base_inputs) as p:
        p.set(w_PV=0.0, u_PV=0.0, w_L=1.0)
        p0, tau = p.get("p_PV")["p_PV"], p.get("tau_PV")["tau_PV"]
        t, rows = p.advance(3600.0, 10.0, record=("p_PV", "x_B"))
        pv = rows[:, 0]
        assert np.all((pv == 0.0) | (np.abs(pv) >= tiny)), "p_PV went subnormal"
        assert pv[-1] == 0.0 and pv[0] > 0.0
        assert np.allclose(pv, p0 * np.exp(-t / tau), rtol=1e-4, atol=1e-9)
