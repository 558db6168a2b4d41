"""Ramped references in the FMU (parameter T_ramp): the step model bit for bit at
T_ramp = 0, the ramp's closed form, changes in the middle of a ramp, the FC's
start-up ramp, rollback and serialisation in the middle of a ramp, and a ramp
that ends inside a communication step."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cosim.studies.ramps import MOVES, TAU, case, choose, table
from plant import FMUPlant

sys.path.insert(0, str(Path(__file__).resolve().parent))
from golden_cases import FMU_PARAMETERS, GOLDEN, START, fmu_sequence  # noqa: E402

REFS = ("u_ref_F", "u_ref_B", "u_ref_PV", "chi_ref_F", "chi_ref_B")
RECORD = ("p_F", "p_B", "p_PV", "mu", "x_B", "pm_F", "pm_B", *REFS)


def ramp(from_: float, to: float, t0: float, T: float, t: np.ndarray) -> np.ndarray:
    """The closed form of one ramp, the way the FMU evaluates it."""
    frac = np.clip((t - t0) / T, 0.0, None)
    return np.where(t >= t0 + T, to, from_ + (to - from_) * frac)


def test_T_ramp_0_is_the_step_model_bit_for_bit(fmu_path):
    """The scripted golden sequence (setpoint and gain steps, FC off and on,
    saturation, shedding, curtailment, SoC limit) with T_ramp = 0 given
    explicitly and by default: every output equal to the last bit to the golden
    file, whose plant columns were made before the ramp existed."""
    golden = pd.read_csv(GOLDEN / "fmu_sequence.csv")
    default = fmu_sequence(fmu_path)
    assert list(default.columns) == list(golden.columns)
    for c in golden.columns:
        assert np.array_equal(default[c].to_numpy(dtype=float),
                              golden[c].to_numpy(dtype=float)), c
    with FMUPlant(fmu_path, parameters={**FMU_PARAMETERS, "T_ramp": 0.0}, inputs=START) as p:
        p.set(u_F=1.5, u_B=-0.3, chi_F=3.141, chi_B=0.314)
        _, rows = p.advance(5.0, 1.0, record=RECORD)
    with FMUPlant(fmu_path, parameters=FMU_PARAMETERS, inputs=START) as q:
        q.set(u_F=1.5, u_B=-0.3, chi_F=3.141, chi_B=0.314)
        _, ref = q.advance(5.0, 1.0, record=RECORD)
    assert np.array_equal(rows, ref)


def test_a_ramp_follows_its_closed_form_and_the_plant_follows_the_ramp(fmu_path,
                                                                      base_inputs):
    """u_B and chi_B ramp from input to input. The PV limit ramps between the limits
    in effect, min(u_PV, w_PV) with w_PV = 0.8: 1.0 -> 0.5 ramps 0.8 -> 0.5, so the
    curtailment starts at once, at the ramp's rate; 0.5 -> 1.2 ramps 0.5 -> 0.8 and
    the reference is the input 1.2 once the ramp is over."""
    T = 20.0
    with FMUPlant(fmu_path, parameters={"T_ramp": T}, inputs=base_inputs) as p:
        p.advance(10.0, 1.0)
        p.set(u_B=-0.3, chi_B=2.0, u_PV=0.5)
        t, rows = p.advance(40.0, 0.5, record=RECORD)
        got = dict(zip(RECORD, rows.T, strict=True))
        p.set(u_PV=1.2)
        t2, rows2 = p.advance(40.0, 0.5, record=RECORD)  # from t = 50 s
        up = dict(zip(RECORD, rows2.T, strict=True))
    for name, a, b in (("u_ref_B", 0.2, -0.3), ("chi_ref_B", 0.5, 2.0),
                       ("u_ref_PV", 0.8, 0.5)):
        assert np.allclose(got[name], ramp(a, b, 10.0, T, t), rtol=0, atol=1e-15), name
    assert np.all(got["u_ref_F"] == 1.0) and np.all(got["chi_ref_F"] == 0.5)
    # the PV follows its ramped limit through its lag tau_PV = 1 s: a ramp at rate
    # r = 0.3/20 pu/s is followed tau_PV * r behind once its start has decayed
    mid = (t > 10.0 + 8.0) & (t <= 10.0 + T)
    assert np.allclose(got["p_PV"][mid], got["u_ref_PV"][mid] + 1.0 * 0.3 / T, atol=1e-3)
    assert got["p_PV"][-1] == pytest.approx(0.5, abs=1e-6)
    during = t2 < 50.0 + T
    assert np.allclose(up["u_ref_PV"][during], ramp(0.5, 0.8, 50.0, T, t2[during]),
                       rtol=0, atol=1e-15)
    assert np.all(up["u_ref_PV"][~during] == 1.2)
    assert up["p_PV"][-1] == pytest.approx(0.8, abs=1e-6)  # all the available PV


def test_a_change_in_the_middle_of_a_ramp_ramps_on_from_where_it_is(fmu_path, base_inputs):
    T = 20.0
    with FMUPlant(fmu_path, parameters={"T_ramp": T}, inputs=base_inputs) as p:
        p.advance(10.0, 1.0)
        p.set(u_B=-0.3)
        t1, r1 = p.advance(10.0, 0.5, record=("u_ref_B",))  # to t = 20: half way
        mid = -0.05
        assert r1[-1, 0] == pytest.approx(mid, abs=1e-15)
        p.set(u_B=0.5)
        t2, r2 = p.advance(30.0, 0.5, record=("u_ref_B",))
    assert np.allclose(r2[:, 0], ramp(mid, 0.5, 20.0, T, t2), rtol=0, atol=1e-15)
    assert r2[-1, 0] == 0.5


def test_switching_the_fc_on_ramps_its_setpoint_from_zero(fmu_path, base_inputs):
    """A start-up: u_F_ref rises from 0 to u_F over T_ramp and the gain is used at
    once. The stepped start-up overshoots (p_F to ~3 pu, beyond p_F_max); the
    ramped one does not, and both settle to the same sharing."""
    T = 30.0
    runs = {}
    for t_ramp in (0.0, T):
        with FMUPlant(fmu_path, parameters={"T_ramp": t_ramp},
                   inputs={**base_inputs, "delta_F": False}) as p:
            p.advance(10.0, 1.0)
            p.set(delta_F=True, u_F=1.2, chi_F=2.0)
            t, rows = p.advance(60.0, 0.1, record=RECORD)
            runs[t_ramp] = dict(zip(RECORD, rows.T, strict=True))
    got, step = runs[T], runs[0.0]
    assert np.allclose(got["u_ref_F"], ramp(0.0, 1.2, 10.0, T, t), rtol=0, atol=1e-15)
    assert np.all(step["u_ref_F"] == 1.2)
    assert np.all(got["chi_ref_F"] == 2.0)
    early = t < 15.0
    assert step["p_F"][early].max() > 2.0 > 3 * got["p_F"][early].max()
    assert np.abs(got["mu"]).max() < 0.6 * np.abs(step["mu"]).max()
    assert got["p_F"][-1] == pytest.approx(step["p_F"][-1], abs=1e-6)


def test_rollback_and_serialisation_in_the_middle_of_a_ramp(fmu_path, base_inputs):
    with FMUPlant(fmu_path, parameters={"T_ramp": 40.0}, inputs=base_inputs) as p:
        p.advance(10.0, 1.0)
        p.set(u_B=-0.4, chi_B=3.0)
        p.advance(15.0, 1.0)  # in the middle of both ramps
        state, blob = p.get_state(), p.serialize()
        t_mid = p.time
        _, first = p.advance(45.0, 0.5, record=RECORD)
        p.set_state(state)
        _, again = p.advance(45.0, 0.5, record=RECORD)
        p.free_state(state)
    assert np.array_equal(first, again)
    with FMUPlant(fmu_path, parameters={"T_ramp": 40.0}, inputs=base_inputs) as q:
        q.deserialize(blob, t_mid)
        _, restored = q.advance(45.0, 0.5, record=RECORD)
    assert np.array_equal(first, restored)


def test_a_ramp_that_ends_inside_a_communication_step(fmu_path, base_inputs):
    """The solver stops at the ramp's end (a kink of the right-hand side): one
    100-s step agrees with 0.1-s steps to the solver's tolerance."""
    out = []
    for dt in (100.0, 0.1):
        with FMUPlant(fmu_path, parameters={"T_ramp": 23.7}, inputs=base_inputs) as p:
            p.set(u_B=-0.5, chi_B=2.5, u_F=1.4)
            p.advance(100.0, dt)
            out.append(p.get_vector(("p_F", "p_B", "x_B", "E_F", "E_B", "u_ref_B")))
    assert np.allclose(out[0], out[1], rtol=1e-7, atol=1e-9)
    assert out[0][-1] == -0.5


@pytest.mark.slow
def test_the_ramp_sweep_measures_what_the_step_does_and_the_ramp_avoids(tmp_path):
    """`droopmpc ramps --quick`: the gain swap with the year's worst move (1 pu) and
    the largest the MPC can command (1.8 pu), both ending at p_F_min. Stepped, mu
    leaves the band and the FC falls far below its minimum; a 30-s ramp keeps mu
    inside the band. Along a ramp the FC's power runs ahead of its reference by the
    closed form rate (tau - 1/(K chi_sum)) of the linearised droop (7a)-(7b)
    (:func:`cosim.studies.ramps.lead_closed_form`, to 1e-3 at 30 s, where the ramp's motion
    is steady by its middle), and that lead is why it dips below p_F_min at the end
    of any ramp: by less than tau_F du_F / T_ramp. The missed FC energy is the
    move delivered late by T/2, du x 15 s, less the droop loop's lag behind the
    ramp (< 5 %). The rule picks 5 s: with 3 s the FC's power would reverse."""
    out = tmp_path / "ramps"
    res = subprocess.run([sys.executable, "-m", "cosim.cli", "ramps", "--out", str(out),
                          "--quick", "--workers", "1"], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    rows = json.loads((out / "ramps.json").read_text())
    assert (out / "ramps_update.png").stat().st_size > 10000  # stepped vs ramped
    assert {r["move"] for r in rows} == set(MOVES) and len(rows) == 2 * 3 * 4
    step = [r for r in rows if r["T_ramp"] == 0.0 and r["chi_from"][0] != r["chi_from"][1]]
    assert all(r["mu_peak"] > 0.314 and r["fc_undershoot"] > 1.0 for r in step)
    for r in (r for r in rows if r["T_ramp"] > 0):
        before, after = MOVES[r["move"]]
        du, T = before["u_F"] - after["u_F"], r["T_ramp"]
        assert 0.0 < r["fc_undershoot"] < TAU * du / T
        if T == 30.0:
            assert r["mu_peak"] < 0.05
            assert r["lead"] == pytest.approx(r["lead_closed_form"], rel=1e-3)
            # u_F falls by du over 30 s: the FC delivers du x 15 pu s more
            assert 0.95 * du * 15.0 / 3600 < r["missed_energy"] < du * 15.0 / 3600
    assert choose(rows) == 5.0 and "**T_ramp = 5 s**" in (out / "ramps.md").read_text()
    shorter = case(3.0, 3.141, 3.141, 0.1, "full")  # 3 s: the FC's power reverses
    assert shorter["fc_undershoot"] > 0.2 and choose(rows + [shorter]) == 5.0
    again = subprocess.run([sys.executable, "-m", "cosim.cli", "ramps", "--out", str(out),
                            "--quick"], capture_output=True, text=True, timeout=300)
    assert again.returncode == 2 and "never overwrites results" in again.stderr


def test_a_pv_ramp_under_moving_sunshine_ends_without_a_jump(fmu_path, base_inputs):
    """The PV limit rises from 0.2 pu past the available power while w_PV rises at
    every 0.1-s step, and the ramp ends on a communication point. The limit in
    effect, min(u_PV_ref, w_PV), is continuous there (a first version jumped by
    the change of w_PV over the ramp and stopped the solver with a step-size
    underflow in the year), and p_PV follows the available power afterwards."""
    T = 5.0
    with FMUPlant(fmu_path, parameters={"T_ramp": T},
               inputs={**base_inputs, "u_PV": 0.2}) as p:
        p.set(u_PV=1.2)
        t = np.round(np.arange(0.0, 20.0 + 1e-9, 0.1), 9)
        w = 0.7 + 0.01 * t  # rising through the ramp
        rows, _ = p.sweep(t, {"w_PV": w}, ("u_ref_PV", "p_PV"))
    ref, p_pv = rows.T
    effective = np.minimum(ref, w[:-1])  # each row's w_PV is held over its step
    # the ramp moves (0.75 - 0.2)/5 s x 0.1 s = 0.011 per step, the sun 0.001; no jump
    assert np.max(np.abs(np.diff(effective))) < 0.013
    assert np.all(ref[t[1:] >= T] == 1.2)
    assert np.allclose(p_pv[-20:], w[-21:-1], atol=0.011)  # 1 s (tau_PV) behind


def test_one_ramped_update_leads_its_reference_by_the_closed_form(fmu_path):
    """One case of the ramp sweep, in-process: the gain swap with the 1-pu move over
    30 s. The FC's power runs ahead of its ramping reference by the closed form of
    the linearised droop (7a)-(7b) and dips below p_F_min by less than
    tau_F du_F / T_ramp; stepped, the same update leaves the band. The rule then
    picks the ramp of these two that keeps both."""
    ramped = case(30.0, 3.141, 0.314, 0.1, "1pu", fmu_path=fmu_path)
    stepped = case(0.0, 3.141, 0.314, 0.1, "1pu", fmu_path=fmu_path)
    before, after = MOVES["1pu"]
    du = before["u_F"] - after["u_F"]
    assert ramped["lead"] == pytest.approx(ramped["lead_closed_form"], rel=1e-3)
    assert 0.0 < ramped["fc_undershoot"] < TAU * du / 30.0
    assert ramped["mu_peak"] < 0.05 < 0.314 < stepped["mu_peak"]
    assert choose([stepped, ramped]) == 30.0
    assert "| 1pu | 0.1 | 30 |" in table([stepped, ramped])

