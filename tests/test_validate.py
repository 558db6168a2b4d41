"""The synchronized-motion validation: interval checks against the steady-state sharing, the
ramped references' closed form, and clear refusals of bad folders."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from cli_inprocess import droopmpc, one_error_line

from cosim.analyses.validate import references, steady_frame, validate, validate_frames
from cosim.engine.schema import PAPER, RunSchema, interval_hours, reference
from cosim.errors import RunFolderError
from plant import FMUPlant


def _hand_run(fmu_path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Interval 0: nothing changes (steady start). Interval 1: the load exceeds what
    the FC may take at its share, so its limiter saturates."""
    inputs = dict(u_F=1.0, u_B=0.2, u_PV=0.0, chi_F=0.5, chi_B=0.5, delta_F=True,
                  w_PV=0.0, w_L=1.2)
    cols = ("p_F", "p_B", "mu", "p_shed", *PAPER.references)
    flags = ("lim_F", "lim_B", "lim_soc_B", "shedding")
    steps, frames = [], []
    with FMUPlant(fmu_path, parameters={"x_0_B": 1.5}, inputs=inputs) as p:
        for k, change in enumerate([{}, {"u_F": 1.9, "u_B": 0.0, "w_L": 2.6}]):
            inputs.update(change)
            p.set(**{n: v for n, v in inputs.items()})
            t, d = p.advance(1800.0, 10.0, cols)
            fl = p.get_flags(flags)
            f = pd.DataFrame(d, columns=list(cols))
            f.insert(0, "t", t)
            f.insert(1, "k", k)
            f["w_PV"], f["w_L"] = inputs["w_PV"], inputs["w_L"]
            for j, n in enumerate(flags):
                f[n] = int(fl[j])
            frames.append(f)
            steps.append(dict(k=k, **{n: inputs[n] for n in ("u_F", "u_B", "u_PV", "chi_F",
                                                              "chi_B")},
                              delta_F=1, delta_prev_F=1))
    return pd.DataFrame(steps), pd.concat(frames, ignore_index=True)


def test_no_change_interval_is_exact_and_saturation_is_flagged(fmu_path):
    steps, plant = _hand_run(fmu_path)
    v = validate_frames(steps, plant, PAPER)
    quiet, sat = v.iloc[0], v.iloc[1]
    assert max(quiet["err_max_F"], quiet["err_max_B"]) < 1e-9
    assert abs(quiet["energy_err_F"]) < 1e-9 and quiet["assumption_can_hold"]
    assert sat["saturated"] and not sat["assumption_can_hold"]
    assert sat["err_max_F"] > 0.01  # the steady-state model ignores the FC limit


def test_damaged_or_incomplete_folder_gives_a_clear_message(tmp_path, fmu_path):
    with pytest.raises(RunFolderError, match="not a run or study folder"):
        validate(tmp_path)
    (tmp_path / "run.json").write_text(json.dumps({"status": "running", "gains": "fixed"}))
    with pytest.raises(RunFolderError, match="no steps.csv"):
        validate(tmp_path)
    steps, plant = _hand_run(fmu_path)
    with pytest.raises(RunFolderError, match="lacks column"):
        validate_frames(steps.drop(columns=["chi_B"]), plant, PAPER)
    assert "not a run or study folder" in one_error_line(droopmpc("validate",
                                                                  str(tmp_path / "nope")))


def test_the_frequency_deviation_splits_into_the_update_minute_and_the_rest(fmu_path):
    """Interval 1 of the hand run: the update's swing is in its first 60 s; after
    it, the FC's limit holds mu off the steady state (8)-(9) of the inputs.
    Recomputed here from the plant rows and plant.steady_state."""
    from plant import steady_state

    steps, plant = _hand_run(fmu_path)
    v = validate_frames(steps, plant, PAPER)
    for _, row in v.iterrows():
        assert row["mu_dev_max"] == max(row["mu_dev_transient"], row["mu_dev_steady"])
    assert v.iloc[0]["mu_dev_transient"] < 1e-9 and v.iloc[0]["mu_dev_steady"] < 1e-9
    one = plant[plant["k"] == 1]
    st = steps.iloc[1]
    ss = steady_state(u_F=st["u_F"], u_B=st["u_B"], u_PV=st["u_PV"], chi_F=st["chi_F"],
                      chi_B=st["chi_B"], w_PV=0.0, w_L=2.6)
    dev = np.abs(one["mu"].to_numpy() - ss.mu)
    minute = (one["t"].to_numpy() - 1800.0) <= 60.0
    assert v.iloc[1]["mu_dev_transient"] == pytest.approx(dev[minute].max(), abs=1e-12)
    assert v.iloc[1]["mu_dev_steady"] == pytest.approx(dev[~minute].max(), abs=1e-12)
    assert v.iloc[1]["mu_dev_steady"] > 0.01  # the saturated FC: not the model's sharing


def ramp_closed_form(plant: pd.DataFrame, steps: pd.DataFrame, T_ramp: float,
                     schema: RunSchema = PAPER) -> dict[str, np.ndarray]:
    """The references the FMU's units use at every saved sample, stated in closed
    form from the applied inputs, independently of model.c: at the
    update of interval k each moves linearly from the previous interval's input to
    the new one over ``T_ramp`` (<= the interval, so a ramp ends by the next
    update); the PV limit ramps between the limits in effect, from min(u_PV,
    w_PV) with w_PV at the update to min(u_PV, w_PV) with w_PV of the sample, and
    is u_PV once the ramp is over; an FC switched on ramps its setpoint from 0
    and uses its gain at once; the first interval is where the FMU starts, in the
    steady state of its inputs."""
    ramped_names = schema.ramped
    s = steps.set_index("k")
    k = plant["k"].to_numpy()
    applied = {n: s.loc[k, n].to_numpy(dtype=float) for n in ramped_names}
    if not T_ramp > 0:
        return applied
    ks = np.sort(steps["k"].to_numpy())
    prev = {n: s[n].reindex(ks - 1).to_numpy(dtype=float) for n in ramped_names}
    for f, prev_col in zip(schema.switched, schema.previous, strict=True):
        switched_on = ((s.loc[ks, f"delta_{f}"].to_numpy() > 0.5)
                       & (s.loc[ks, prev_col].to_numpy() < 0.5))
        prev[f"u_{f}"] = np.where(switched_on, 0.0, prev[f"u_{f}"])
        prev[f"chi_{f}"] = np.where(switched_on, s.loc[ks, f"chi_{f}"].to_numpy(),
                                    prev[f"chi_{f}"])
    pos = np.searchsorted(ks, k)
    L = interval_hours(plant) * 3600.0
    frac = np.clip((plant["t"].to_numpy() - k * L) / T_ramp, 0.0, 1.0)
    first = plant.groupby("k")["w_PV"].transform("first").to_numpy()  # at the update
    out = {}
    for n in ramped_names:
        start, aim = prev[n][pos], applied[n]
        if n == "u_PV":  # from the limit in effect at the update to the one now
            start, aim = np.minimum(start, first), np.minimum(aim, plant["w_PV"].to_numpy())
        ramped = start + (aim - start) * frac
        # no ramp in the first interval (start is NaN: no interval before it)
        out[n] = np.where((frac >= 1.0) | np.isnan(start), applied[n], ramped)
    return out


def test_the_fmus_references_are_the_closed_form_of_the_ramps(fmu_path):
    """The FMU's outputs u_F_ref ... chi_B_ref, which validate reads (they are
    recorded in plant.csv.gz), against the closed form of the ramps, T_ramp = 300 s over four
    30-min intervals: a steady start, setpoint and gain moves, the FC off, and the
    FC switched on again (u_F from 0, its gain at once); the PV limit above and
    below an available power that moves during the ramps. Exact to rounding."""
    T = 300.0
    plan = [dict(u_F=1.0, u_B=0.2, u_PV=0.5, chi_F=0.5, chi_B=0.5, delta_F=True),
            dict(u_F=0.4, u_B=0.6, u_PV=0.3, chi_F=2.0, chi_B=0.314, delta_F=True),
            dict(u_F=0.3, u_B=1.0, u_PV=0.2, chi_F=1.0, chi_B=1.0, delta_F=False),
            dict(u_F=0.8, u_B=0.2, u_PV=0.2, chi_F=3.0, chi_B=0.5, delta_F=True)]
    names = PAPER.references
    grid = np.arange(0.0, 1800.0 + 1e-9, 20.0)
    frames, steps, prev = [], [], True
    with FMUPlant(fmu_path, parameters={"T_ramp": T, "x_0_B": 1.5},
               inputs={**plan[0], "w_PV": 0.3, "w_L": 1.0}) as p:
        for k, u in enumerate(plan):
            p.set(**u)
            w_pv = 0.3 + 0.1 * np.sin((k * 1800.0 + grid) / 97.0)  # moves during ramps
            rows, _ = p.sweep(k * 1800.0 + grid, {"w_PV": w_pv,
                                                  "w_L": np.full(len(grid), 1.0)}, names)
            f = pd.DataFrame(rows, columns=list(names))
            f.insert(0, "t", k * 1800.0 + grid[1:])
            f.insert(1, "k", k)
            f["w_PV"], f["w_L"] = w_pv[:-1], 1.0  # held over each step, as the master saves
            frames.append(f)
            steps.append(dict(k=k, **u, delta_prev_F=int(prev)))
            prev = u["delta_F"]
    plant, steps = pd.concat(frames, ignore_index=True), pd.DataFrame(steps)
    steps["delta_F"] = steps["delta_F"].astype(int)
    got = ramp_closed_form(plant, steps, T)
    on = plant["k"].to_numpy() != 2  # the FC's references do not matter while it is off
    for n in PAPER.ramped:
        sel = on if n in ("u_F", "chi_F") else slice(None)
        assert np.allclose(got[n][sel], plant[reference(n)].to_numpy()[sel], rtol=0,
                           atol=1e-12), n
    moving = (plant["t"] - plant["k"] * 1800.0 < T).to_numpy() & (plant["k"] > 0).to_numpy()
    assert np.ptp(got["u_B"][moving]) > 0.3  # the test sees ramps, not only end values
    refs = references(plant, PAPER)
    assert all(np.array_equal(refs[n], plant[reference(n)]) for n in PAPER.ramped)
    ss = steady_frame(plant, steps, PAPER)  # after the ramps, along-ramp = plan
    assert np.array_equal(ss["mu"].to_numpy()[~moving], ss["mu_sync"].to_numpy()[~moving])
    assert not np.allclose(ss["mu"].to_numpy()[moving], ss["mu_sync"].to_numpy()[moving])
    stepped = ramp_closed_form(plant, steps, 0.0)
    assert all(np.array_equal(stepped[n], steps.set_index("k").loc[plant["k"], n])
               for n in PAPER.ramped)
