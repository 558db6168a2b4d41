"""The sensitivity sweep over gain, filter constant and reactance maps loss of synchronism."""

from __future__ import annotations

import json

import pytest

from cosim.studies.sensitivity import sensitivity


@pytest.mark.slow
def test_quick_sensitivity_maps_loss_of_synchronism(tmp_path, fmu_path):
    text = sensitivity(tmp_path, quick=True, workers=2, fmu_path=fmu_path)
    res = json.loads((tmp_path / "sensitivity.json").read_text())
    lost = {(r["chi"], r["tau"], r["X"]) for r in res if r["lost_sync"]}
    assert (20.0, 0.5, 0.5) in lost and (0.314, 0.5, 0.1) not in lost
    assert (tmp_path / "sensitivity_tau.png").exists() and "loss of synchronism" in text
