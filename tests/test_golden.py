"""Golden regression: today's behaviour, pinned in tests/golden/ (see golden_cases.py).

A failure names the file, column and first differing row, and says whether the
numerical stack or the FMU sources moved since the files were made. Regenerate
with ``python scripts/regenerate_golden.py`` only for a change meant to change
results (docs/testing.md).

Tolerances:

- FMU alone, 1e-9 absolute: the same sources and compiler give bit-identical
  results; 1e-9 leaves room for another libm's last bits, far below the
  solver's own accuracy (rtol 1e-8 per step, ~5e-8 pu against Radau).
- Closed loop: exact for the discrete decisions (FC on/off, the path). The
  objective to 1e-6 relative, SCIP's gap. Setpoints u_F, u_B, the predicted
  powers and SoC of both cases, and the realised plant series to 1e-5: the
  optimum is unique in these up to the solver's feasibility tolerance (1e-7)
  amplified over six closed-loop steps. u_PV above the PV forecast, the gain
  scale and mu are degenerate at the optimum (any choice costs the same), so
  they are not compared raw: the objective and the realised powers pin them.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from golden_cases import (
    CASES,
    GOLDEN,
    PLANT_CLOSE,
    STEP_CLOSE,
    STEP_EXACT,
    closed_loop,
    fmu_sequence,
    provenance,
    run_metrics,
)


def _moved() -> str:
    old = json.loads((GOLDEN / "provenance.json").read_text())
    new = provenance()
    moved = [f"{k} {old['packages'].get(k)} -> {v}" for k, v in new["packages"].items()
             if old["packages"].get(k) != v]
    if old["fmu_source_sha256"] != new["fmu_source_sha256"]:
        moved.append("the FMU sources")
    return ("; since the golden files were made: " + ", ".join(moved)) if moved else (
        "; the numerical stack and the FMU sources are as when the files were made: the "
        "code moved")


def _compare(name: str, new: pd.DataFrame, columns, atol: float = 0.0, rtol: float = 0.0):
    old = pd.read_csv(GOLDEN / name)
    assert list(new.columns) == list(old.columns), f"{name}: columns differ{_moved()}"
    assert len(new) == len(old), f"{name}: {len(new)} rows, golden {len(old)}{_moved()}"
    for c in columns:
        a, b = new[c].to_numpy(), old[c].to_numpy()
        if a.dtype.kind in "OUS" or b.dtype.kind in "OUS":
            bad = a != b
        else:
            bad = ~np.isclose(a, b, atol=atol, rtol=rtol, equal_nan=True)
        if bad.any():
            i = int(np.argmax(bad))
            pytest.fail(f"{name}: column {c!r} row {i}: {a[i]!r}, golden {b[i]!r} "
                        f"(atol {atol:g}, rtol {rtol:g}){_moved()}")


def test_fmu_scripted_sequence_matches_golden(fmu_path):
    new = fmu_sequence(fmu_path)
    _compare("fmu_sequence.csv", new, new.columns, atol=1e-9)


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    return closed_loop(tmp_path_factory.mktemp("golden"))


@pytest.mark.slow
@pytest.mark.parametrize("window, gains", CASES)
def test_closed_loop_decisions_match_golden(loop, window, gains):
    steps, _, _ = loop[window, gains]
    name = f"closed_loop_{window}_{gains}_steps.csv"
    _compare(name, steps, STEP_EXACT)
    _compare(name, steps, ["objective"], rtol=1e-6, atol=1e-9)
    _compare(name, steps, [c for c in STEP_CLOSE if c != "objective"], atol=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("window, gains", CASES)
def test_closed_loop_plant_series_match_golden(loop, window, gains):
    _, plant, _ = loop[window, gains]
    _compare(f"closed_loop_{window}_{gains}_plant.csv", plant, PLANT_CLOSE, atol=1e-5)


def _same(new, old, where: str) -> None:
    if isinstance(old, dict):
        assert isinstance(new, dict) and set(new) == set(old), f"{where}: keys differ{_moved()}"
        for k in old:
            _same(new[k], old[k], f"{where}.{k}")
    elif isinstance(old, int | float) and not isinstance(old, bool) and old is not None:
        assert new == pytest.approx(old, rel=1e-6, abs=1e-5), f"{where}: {new} vs {old}" + (
            _moved())
    else:
        assert new == old, f"{where}: {new!r} vs {old!r}{_moved()}"


@pytest.mark.slow
@pytest.mark.parametrize("window, gains", CASES)
def test_closed_loop_metrics_match_golden(loop, window, gains):
    """Every metric of the run but the solve times: energies to 1e-5 like the plant
    series, counts exactly (they are ints)."""
    _, _, folder = loop[window, gains]
    name = f"closed_loop_{window}_{gains}_metrics"
    _same(run_metrics(folder, window), json.loads((GOLDEN / f"{name}.json").read_text()), name)
