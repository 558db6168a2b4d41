"""The Plant protocol, and the FMU against the Python reference plant through it.

:class:`plant.reference_plant.ReferencePlant` states model.c's equations again,
written differently (absolute angles, the PCC frequency by a difference
quotient, scipy's DOP853 at rtol 1e-10). On the golden scripted sequence
(setpoint and gain steps, an FC switched off and on, saturation with
shedding, a surplus with curtailment, the battery filling up), with ramps,
the two agree to the FMU's integration error: about 1e-6 pu at the FMU's
default tolerances, within 1e-8 once the FMU is asked for rtol 1e-11. In the
closed loop the master drives the reference through the protocol alone, and
the decisions are the FMU run's.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from golden_cases import FMU_PARAMETERS, SEQUENCE, START, scripted

from cosim.config import ExperimentConfig
from cosim.engine.folders import RunFolder
from cosim.engine.loop import run
from cosim.errors import RunFolderError
from microgrid import paper
from plant import FMUFactory, FMUPlant, Plant, PlantError, PlantFactory
from plant.reference_plant import ReferenceFactory, ReferencePlant

RAMP = 30.0  # s: the references ramp, so the ramps' kinks are in the comparison


def sequence(plant: Plant) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """Every output (names, values) and flag after each 1-s step of the golden
    sequence (golden_cases.scripted)."""
    names = tuple(n for n in OUTPUTS if not n.startswith("lim") and n != "shedding")
    flags = tuple(n for n in OUTPUTS if n.startswith("lim") or n == "shedding")
    table = scripted(plant, names, flags)
    return names, table[list(names)].to_numpy(), table[list(flags)].to_numpy()


OUTPUTS = ReferencePlant(paper(), inputs=START).outputs


@pytest.fixture(scope="module")
def reference():
    with ReferencePlant(paper(), parameters={**FMU_PARAMETERS, "T_ramp": RAMP},
                        inputs=START) as p:
        return sequence(p)


def test_both_plants_and_their_factories_are_the_protocols(fmu_path):
    with FMUPlant(fmu_path, inputs=START) as a, ReferencePlant(paper(), inputs=START) as b:
        assert isinstance(a, Plant) and isinstance(b, Plant)
        assert set(b.outputs) <= set(a.outputs) and set(b.inputs) == set(a.inputs)
    assert isinstance(FMUFactory(fmu_path), PlantFactory)
    assert isinstance(ReferenceFactory(paper()), PlantFactory)


@pytest.mark.parametrize("tolerances, atol", [({}, 3e-6),
                                              ({"rtol": 1e-11, "atol": 1e-13}, 2e-8)])
def test_the_fmu_agrees_with_the_reference_to_its_integration_error(fmu_path, reference,
                                                                   tolerances, atol):
    names, ref, ref_flags = reference
    with FMUPlant(fmu_path, parameters={**FMU_PARAMETERS, "T_ramp": RAMP, **tolerances},
                  inputs=START) as p:
        _, fmu, fmu_flags = sequence(p)
    # every signal moves in the sequence, so the comparison is not of constants
    assert np.all(np.ptp(ref, axis=0) > 0)
    diff = fmu - ref
    # the PCC angle: the same one a whole turn apart, and only at rtol 1e-11 held
    # to the others' accuracy, since the FMU leaves the absolute phase out of its
    # error control (model.c: only angle differences set the powers)
    j = names.index("theta_0")
    diff[:, j] = np.angle(np.exp(1j * diff[:, j])) if tolerances else 0.0
    err = np.abs(diff).max(axis=0)
    assert err.max() < atol, dict(zip(names, err, strict=True))
    np.testing.assert_array_equal(fmu_flags, ref_flags)


def test_the_reference_refuses_what_the_fmu_refuses():
    with ReferencePlant(paper(), inputs=START) as p:
        with pytest.raises(PlantError, match=r"u_F = nan is|u_F = nan must"):
            p.set(u_F=float("nan"))
        with pytest.raises(PlantError, match=r"w_L = -1.0 is outside its range \[0, 100\]"):
            p.set(w_L=-1.0)
        with pytest.raises(PlantError, match="no input 'delta_B'"):
            p.set(delta_B=True)
        with pytest.raises(PlantError, match="t - time"):
            p.step_to(0.0)
    with pytest.raises(PlantError, match="no parameter 'x_0_Q'"):
        ReferencePlant(paper(), parameters={"x_0_Q": 1.0}, inputs=START)
    with pytest.raises(PlantError, match="x_0_B = 9 must lie in"):
        ReferencePlant(paper(), parameters={"x_0_B": 9.0}, inputs=START)


def test_a_state_resumes_bit_for_bit_and_a_foreign_one_is_refused(fmu_path):
    with ReferencePlant(paper(), parameters={"T_ramp": RAMP}, inputs=START) as a:
        a.step_to(50.0)
        a.set(**SEQUENCE[0][1])
        a.step_to(60.5)
        saved, t = a.serialize(), a.time
        a.step_to(90.0)
        straight = a.get_vector(OUTPUTS)
        with ReferencePlant(paper(), parameters={"T_ramp": RAMP}, inputs=START) as b:
            b.deserialize(saved, t)
            b.step_to(90.0)
            np.testing.assert_array_equal(b.get_vector(OUTPUTS), straight)
            with FMUPlant(fmu_path, inputs=START) as f, pytest.raises(
                    PlantError, match="not one of this reference plant's"):
                b.deserialize(f.serialize(), 0.0)
            with pytest.raises(PlantError, match="not one of this reference plant's"):
                b.deserialize(saved[:-8], t)
        # the same equations with another parameter: its states are not these
        with ReferencePlant(paper(), parameters={"T_ramp": 1.0}, inputs=START) as c, \
                pytest.raises(PlantError, match="other parameters"):
            c.deserialize(saved, t)


def _tables(folder: RunFolder):
    steps = folder.read_steps()
    return steps, folder.read_plant(len(steps))


@pytest.mark.slow
def test_the_loop_runs_on_the_reference_plant_through_the_protocol(tmp_path):
    """One hour (two MPC steps) of the adaptive MPC on the reference plant: the
    decisions are those of the FMU run, the plant series agree to the FMU's
    error, the run records which plant it ran on, resumes on it bit for bit and
    refuses to resume on another."""
    cfg = ExperimentConfig().with_hours(1.0)
    reference = ReferenceFactory(cfg.topology, cfg.plant)
    on_fmu = run(cfg, "adaptive", tmp_path / "fmu")
    on_ref = run(cfg, "adaptive", tmp_path / "reference", plant=reference)
    (s_fmu, p_fmu), (s_ref, p_ref) = _tables(on_fmu), _tables(on_ref)
    assert list(s_ref.path) == list(s_fmu.path)
    for c in ("delta_F", "u_F", "u_B", "u_PV", "chi_F", "chi_B"):
        np.testing.assert_allclose(s_ref[c], s_fmu[c], atol=1e-8, err_msg=c)
    assert list(p_ref.columns) == list(p_fmu.columns) and len(p_ref) == len(p_fmu)
    for c in ("p_F", "p_B", "p_PV", "mu", "x_B", "E_F", "E_B", "p_shed", "u_ref_F"):
        np.testing.assert_allclose(p_ref[c], p_fmu[c], atol=1e-6, err_msg=c)
    req = json.loads((on_ref.path / "run.json").read_text())["request"]
    assert req["plant"] == "reference" and "fmu_source_sha256" not in req
    assert json.loads((on_ref.path / "provenance.json").read_text())["plant"] == "reference"

    # half the run, then resumed to the whole: the same tables, byte for byte
    half = run(cfg.with_hours(0.5), "adaptive", tmp_path / "half", plant=reference)
    run(None, None, half.path, resume=True, hours=1.0, plant=reference)
    for name in ("steps.csv", "plant.csv.gz"):
        a, b = (f.path / name for f in (half, on_ref))
        if name.endswith(".gz"):
            import gzip
            assert gzip.decompress(a.read_bytes()) == gzip.decompress(b.read_bytes())
        else:
            assert _without_times(a.read_text()) == _without_times(b.read_text())

    # a run is continued only on the plant it started on, either way
    with pytest.raises(RunFolderError, match="another plant"):
        run(None, None, on_fmu.path, resume=True, hours=1.5, plant=reference)
    with pytest.raises(RunFolderError, match="another plant"):
        run(None, None, on_ref.path, resume=True, hours=1.5)


def _without_times(text: str) -> list[list[str]]:
    """steps.csv without the solve-time column, the one a machine sets."""
    rows = [r.split(",") for r in text.splitlines()]
    j = rows[0].index("solve_time")
    return [r[:j] + r[j + 1:] for r in rows]


@pytest.mark.slow
def test_the_reference_agrees_with_a_generated_four_unit_fmu(tmp_path):
    """Any topology: the four-unit FMU plant.generate makes, through both FCs
    switching, shedding, curtailment and a battery filling up, is the reference
    to the FMU's integration error."""
    from plant import build_fmu

    topology = ExperimentConfig.from_toml(
        Path(__file__).parent.parent / "examples" / "four_units.toml").topology
    start = dict(u_F1=1.0, u_F2=0.3, u_B1=0.2, u_B2=0.1, u_PV=1.0, chi_F1=0.5, chi_F2=0.5,
                 chi_B1=0.5, chi_B2=0.5, w_PV=0.8, w_L=2.5, delta_F1=True, delta_F2=False)
    changes = {60: dict(delta_F2=True, u_F2=0.6, chi_B1=2.0), 120: dict(delta_F1=False),
               200: dict(w_L=4.5, w_PV=0.0),   # shedding
               260: dict(delta_F1=True, w_L=0.1, w_PV=4.0, u_PV=4.0, u_B1=-1.0, u_B2=-0.5),
               400: dict(delta_F2=False)}
    params = {"T_ramp": 3.0, "x_0_B1": 2.98}  # B1 charges into its upper SoC band
    fmu = FMUPlant(build_fmu(tmp_path, topology=topology), parameters=params, inputs=start)
    ref = ReferencePlant(topology, parameters=params, inputs=start)
    names = tuple(n for n in ref.outputs if not n.startswith("lim") and n != "shedding"
                  and n != "theta_0")
    flags = tuple(n for n in ref.outputs if n.startswith("lim") or n == "shedding")
    seen = {"shed": 0.0, "curt": 0.0, "held": 0}
    with fmu, ref:
        for k in range(600):
            for p in (fmu, ref):
                if k in changes:
                    p.set(**changes[k])
                p.step_to(k + 1.0)
            np.testing.assert_allclose(fmu.get_vector(names), ref.get_vector(names),
                                       atol=1e-5, err_msg=f"t = {k + 1} s")
            np.testing.assert_array_equal(fmu.get_flags(flags), ref.get_flags(flags))
            out = dict(zip(names, ref.get_vector(names), strict=True))
            seen["shed"] = max(seen["shed"], out["p_shed"])
            seen["curt"] = max(seen["curt"], out["p_curt"])
            seen["held"] += int(out["x_B1"] > 3.0 - 0.01)  # inside B1's upper SoC band
    assert seen["shed"] > 0.1 and seen["curt"] > 0.1 and seen["held"] > 0, seen
