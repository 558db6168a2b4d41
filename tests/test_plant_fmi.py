"""FMI behaviour: clear errors instead of crashes, rollback, serialisation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from plant import FMUPlant, PlantError

RECORD = ("p_F", "p_B", "p_PV", "mu", "x_B", "E_F", "E_B", "pm_F", "pm_B")


def test_nan_and_infinite_inputs_are_rejected_by_name(fmu_path, base_inputs):
    with FMUPlant(fmu_path, inputs=base_inputs) as p:
        with pytest.raises(PlantError, match="w_L = nan is not a finite number"):
            p.set(w_L=math.nan)
        with pytest.raises(PlantError, match="u_B = inf is not a finite number"):
            p.set(u_B=math.inf)
        assert p.get("w_L")["w_L"] == 2.0  # nothing changed
        p.step(1.0)  # and the instance still works


def test_out_of_range_input_names_the_range(fmu_path, base_inputs):
    expected = r"w_L = -1 .*\[0, 100\]"
    with FMUPlant(fmu_path, inputs=base_inputs) as p, pytest.raises(PlantError, match=expected):
        p.set(w_L=-1.0)


def test_bad_do_step_arguments(fmu_path, base_inputs):
    with FMUPlant(fmu_path, inputs=base_inputs) as p:
        for t, h in [(0.0, 0.0), (0.0, -1.0), (5.0, 1.0)]:  # the FMU is at t = 0
            with pytest.raises(FMICallException, match="status 3"):
                p.raw.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        log = "\n".join(p.messages)
        assert "must be positive" in log
        assert "does not match the FMU time" in log
        p.step(1.0)  # argument errors do not poison the instance


def test_unknown_value_reference(fmu_path, base_inputs):
    with FMUPlant(fmu_path, inputs=base_inputs) as p:
        with pytest.raises(FMICallException):
            p.raw.getReal([9999])
        assert "unknown Real value reference 9999" in "\n".join(p.messages)
        with pytest.raises(PlantError, match="no variable 'nonsense'"):
            p.get("nonsense")


def test_outputs_and_fixed_parameters_cannot_be_set(fmu_path, base_inputs):
    with FMUPlant(fmu_path, inputs=base_inputs) as p:
        with pytest.raises(PlantError, match=r"'p_F' is an output and cannot be set here "
                                             r"\(allowed: input\)"):
            p.set(p_F=1.0)
        with pytest.raises(FMICallException):
            p.raw.setReal([p.variables["tau_F"].vr], [1.0])
        assert "fixed after initialization" in "\n".join(p.messages)


def test_invalid_parameters_fail_initialisation_with_a_reason(fmu_path, base_inputs):
    with pytest.raises(PlantError, match=r"x_0_B = 5 must lie in \[x_min_B, x_max_B\]"):
        FMUPlant(fmu_path, parameters={"x_0_B": 5.0}, inputs=base_inputs)


def test_loss_of_synchronism_is_an_fmi_error_with_time_and_values(fmu_path, base_inputs):
    params = {"X_B": 1.0, "p_max_B": 5.0}  # one unit can carry at most V^2/X = 1 pu
    inputs = dict(base_inputs, delta_F=False, w_L=0.5, u_B=0.5, w_PV=0.0)
    with FMUPlant(fmu_path, parameters=params, inputs=inputs) as p:
        p.step(10.0)
        good = p.get_state()
        p.set(w_L=1.5)
        with pytest.raises(PlantError, match="loss of synchronism") as info:
            p.step(10.0)
        text = str(info.value)
        assert "t = 10" in text and "R = 1" in text
        # every count in the message is set (held ones were read uninitialised)
        assert "(1 of 2 grid-forming units connected, 0 held on an energy limit)" in text
        # the failed instance refuses further steps until a state is restored
        with pytest.raises(PlantError, match="an earlier step failed"):
            p.step(1.0)
        p.set_state(good)
        p.set(w_L=0.6)
        p.step(10.0)
        assert np.isfinite(p.get("p_B")["p_B"])


def test_rollback_reproduces_the_step_bit_for_bit(fmu_path, base_inputs):
    with FMUPlant(fmu_path, inputs=base_inputs) as p:
        p.advance(100.0, 10.0)
        state = p.get_state()
        p.set(w_L=2.7, u_F=1.3, chi_B=2.0)
        _, first = p.advance(300.0, 7.0, RECORD)
        p.set_state(state)
        p.set(w_L=2.7, u_F=1.3, chi_B=2.0)
        _, second = p.advance(300.0, 7.0, RECORD)
        p.free_state(state)
    assert np.array_equal(first, second)


def test_serialized_state_resumes_in_another_instance(fmu_path, base_inputs):
    with FMUPlant(fmu_path, inputs=base_inputs) as p:
        p.advance(100.0, 10.0)
        blob, t = p.serialize(), p.time
        p.set(w_L=2.4)
        _, first = p.advance(200.0, 10.0, RECORD)
    with FMUPlant(fmu_path, inputs=dict(base_inputs, w_L=1.0)) as q:
        q.deserialize(blob, t)
        q.set(w_L=2.4)
        _, second = q.advance(200.0, 10.0, RECORD)
    assert np.array_equal(first, second)


def test_garbage_serialized_state_is_rejected(fmu_path, base_inputs):
    with FMUPlant(fmu_path, inputs=base_inputs) as p, pytest.raises(PlantError,
                                                                     match="DeSerialize"):
        p.deserialize(b"not a state", 0.0)


def test_unstable_limiter_gain_is_refused(fmu_path, base_inputs):
    with pytest.raises(PlantError, match=r"k_lim = 3 must be below 1/max\(tau_F, tau_B\) = 2"):
        FMUPlant(fmu_path, parameters={"k_lim": 3.0}, inputs=base_inputs)


def test_a_closed_plant_raises_instead_of_crashing(fmu_path, base_inputs):
    p = FMUPlant(fmu_path, inputs=base_inputs)
    state = p.serialize()
    p.close()
    for call in (lambda: p.step(1.0), lambda: p.get("x_B"), lambda: p.set(w_L=1.0),
                 lambda: p.get_vector(("p_F",)), lambda: p.serialize(),
                 lambda: p.deserialize(state, 0.0), lambda: p.advance(10.0, 1.0)):
        with pytest.raises(PlantError, match="the plant is closed"):
            call()
    p.close()  # closing twice is harmless


@pytest.mark.parametrize("args, name", [((10.0, 0.0), "dt = 0.0"), ((-1.0, 1.0), "duration"),
                                        ((math.nan, 1.0), "duration = nan"),
                                        ((10.0, math.inf), "dt = inf"),
                                        ((1.0, 1e-300), "dt = 1e-300 s is 1e\\+300 steps"),
                                        ((1e9, 1e-3), "at most 1e\\+07 per call")])
def test_bad_advance_arguments_name_the_argument(fmu_path, args, name, base_inputs):
    with FMUPlant(fmu_path, inputs=base_inputs) as p, pytest.raises(PlantError, match=name):
        p.advance(*args)


def test_a_file_that_is_not_an_fmu_is_refused(tmp_path):
    bad = tmp_path / "x.fmu"
    bad.write_text("not a zip")
    with pytest.raises(PlantError, match="is not an FMU"):
        FMUPlant(bad)


def test_boolean_inputs_other_than_0_and_1_are_refused(fmu_path, base_inputs):
    import ctypes

    with FMUPlant(fmu_path, inputs=base_inputs) as p:
        vr = p.variables["delta_F"].vr
        raw = p.raw
        with pytest.raises(FMICallException, match="status 3"):  # fmi2Error
            raw.fmi2SetBoolean(raw.component, (ctypes.c_uint * 1)(vr), 1, (ctypes.c_int * 1)(2))
        assert "delta_F = 2 is not a Boolean" in "\n".join(p.messages)
        assert p.get("delta_F")["delta_F"] in (True, 1)


class RawInstance:
    """The FMU through fmpy alone (no FMUPlant), with its log captured: for the calls
    and states FMUPlant never uses."""

    def __init__(self, fmu_path, tmp_path):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        from plant.fmu import callbacks

        md = read_model_description(str(fmu_path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.log: list[str] = []
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_path), str(tmp_path)),
                             modelIdentifier=md.coSimulation.modelIdentifier)
        self._cb = callbacks(lambda env, inst, status, cat, msg: self.log.append(msg.decode()))
        self.fmu.instantiate(callbacks=self._cb)

    def refused(self, call, *args, **kw) -> str:
        n = len(self.log)
        with pytest.raises(FMICallException, match="status 3"):
            call(*args, **kw)
        return "\n".join(self.log[n:])

    def start(self, **setup):
        self.fmu.setupExperiment(**setup)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()


def test_each_call_is_allowed_only_in_its_states(fmu_path, tmp_path):
    r = RawInstance(fmu_path, tmp_path)
    f = r.fmu
    msg = r.refused(f.getReal, [r.vr["p_F"]])
    assert "fmi2GetReal is not allowed in state 'instantiated'" in msg
    assert "not allowed in state 'instantiated'" in r.refused(f.doStep, 0.0, 1.0)
    state = f.getFMUstate()  # the state table allows it from instantiation on
    f.setFMUstate(state)
    f.freeFMUstate(state)
    r.start()
    assert "fmi2SetupExperiment is not allowed in state 'step mode'" in r.refused(
        f.setupExperiment)
    assert "not allowed in state 'step mode'" in r.refused(f.enterInitializationMode)
    assert f.getReal([r.vr["p_F"]]) == [0.0]
    f.terminate()
    assert "fmi2DoStep is not allowed in state 'terminated'" in r.refused(f.doStep, 0.0, 1.0)
    assert f.getReal([r.vr["x_B"]])[0] == pytest.approx(0.3)  # readable after the end
    f.freeInstance()


def test_string_calls_say_string_and_terminated_status_is_answered(fmu_path, tmp_path):
    import ctypes

    from fmpy.fmi2 import fmi2Terminated

    r = RawInstance(fmu_path, tmp_path)
    r.start()
    msg = r.refused(r.fmu.getString, [7])
    assert "unknown String value reference 7" in msg and "Real" not in msg
    assert "unknown String value reference 7" in r.refused(r.fmu.setString, [7], ["x_B"])
    value = ctypes.c_int(7)
    assert r.fmu.fmi2GetBooleanStatus(r.fmu.component, fmi2Terminated,
                                      ctypes.byref(value)) == 0
    assert value.value == 0  # fmi2False: the slave never asks to stop
    r.fmu.freeInstance()


@pytest.mark.parametrize("setup, set_rtol, expect", [
    (dict(tolerance=1e-9), None, 1e-9),        # the experiment tolerance sets rtol ...
    (dict(tolerance=1e-9), 1e-6, 1e-6),        # ... unless the parameter is set itself
    (dict(), None, 1e-8),                      # the default
])
def test_experiment_tolerance_and_the_rtol_parameter(fmu_path, tmp_path, setup, set_rtol,
                                                     expect):
    r = RawInstance(fmu_path, tmp_path)
    if set_rtol is not None:
        r.fmu.setReal([r.vr["rtol"]], [set_rtol])
    r.start(**setup)
    assert r.fmu.getReal([r.vr["rtol"]]) == [expect]
    r.fmu.freeInstance()


def test_an_out_of_range_experiment_tolerance_is_refused(fmu_path, tmp_path):
    r = RawInstance(fmu_path, tmp_path)
    msg = r.refused(r.fmu.setupExperiment, tolerance=0.5)
    assert "tolerance 0.5 is outside [1e-14, 0.01] (the range of rtol)" in msg
    r.fmu.freeInstance()


@pytest.mark.slow
def test_a_state_saved_by_another_build_is_refused(fmu_path, tmp_path, base_inputs):
    """The serialized state carries the build's source digest: memcpy'ing a state of
    another build into this one would silently mix two models."""
    import shutil

    from plant.build import build_fmu
    from plant.resources import FMU_SOURCE_DIR, SOURCES

    src = tmp_path / "src"
    shutil.copytree(FMU_SOURCE_DIR, src)
    model = src / SOURCES["model.c"]
    model.write_text(model.read_text() + "\n/* another build */\n")
    other = build_fmu(tmp_path / "other", source_dir=src)
    with FMUPlant(other, inputs=base_inputs) as p:
        blob = p.serialize()
    with FMUPlant(fmu_path, inputs=base_inputs) as p, pytest.raises(PlantError,
                                                          match="saved by another build"):
        p.deserialize(blob, 0.0)


def test_sweep_makes_the_same_calls_as_the_step_loop(fmu_path, base_inputs):
    """FMUPlant.sweep (the master's one call per interval) against set / step_to /
    get_vector / get_flags in a loop: bit for bit, on a grid of fine and coarse
    steps with a load change that drives the battery and FC to their limits."""
    times = np.concatenate([np.arange(0, 2.0, 0.1), np.arange(2.0, 120.0 + 1e-9, 10.0)])
    n = len(times) - 1
    w_l = np.where(np.arange(n) < 10, 2.0, 6.0)  # a step the units cannot carry
    w_pv = np.linspace(0.0, 1.5, n)
    flags = ("lim_F", "lim_B", "lim_soc_B", "shedding")
    with FMUPlant(fmu_path, inputs=base_inputs) as a, FMUPlant(fmu_path, inputs=base_inputs) as b:
        rows, fl = a.sweep(times, {"w_PV": w_pv, "w_L": w_l}, RECORD, flags)
        ref_rows, ref_fl = [], []
        for i in range(n):
            b.set(w_PV=float(w_pv[i]), w_L=float(w_l[i]))
            b.step_to(float(times[i + 1]))
            ref_rows.append(b.get_vector(RECORD))
            ref_fl.append(b.get_flags(flags))
        assert np.array_equal(rows, np.array(ref_rows))
        assert np.array_equal(fl, np.array(ref_fl)) and fl[:, 3].any()  # it did shed
        assert a.time == b.time == times[-1]
        assert a.serialize() == b.serialize()


def test_sweep_refuses_a_grid_it_cannot_follow(fmu_path, base_inputs):
    with FMUPlant(fmu_path, inputs=base_inputs) as p:
        with pytest.raises(PlantError, match="must start at the plant time 0 s"):
            p.sweep(np.array([1.0, 2.0]), {}, RECORD)
        with pytest.raises(PlantError, match="increase strictly"):
            p.sweep(np.array([0.0, 1.0, 1.0]), {}, RECORD)
        with pytest.raises(PlantError, match="w_L has 1 values for 2 steps"):
            p.sweep(np.array([0.0, 1.0, 2.0]), {"w_L": np.array([1.0])}, RECORD)
        with pytest.raises(PlantError, match="'p_F' is an output"):
            p.sweep(np.array([0.0, 1.0]), {"p_F": np.array([1.0])}, RECORD)
        with pytest.raises(PlantError, match=r"fmi2SetReal failed at t = 0 s\n.*w_L"):
            p.sweep(np.array([0.0, 1.0]), {"w_L": np.array([-1.0])}, RECORD)
        rows, _ = p.sweep(np.array([0.0, 1.0]), {}, RECORD)  # still usable
        assert rows.shape == (1, len(RECORD)) and p.time == 1.0
