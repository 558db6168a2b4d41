"""The box statistics (cosim.analyses.box) against their closed forms on a
constructed run: two intervals, a known share of load samples above and below
the planned box, violations and band time placed inside and outside it."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from cosim.analyses.box import box_statistics, outside, sample_coverage


def _run():
    steps = pd.DataFrame({
        "k": [0, 1],
        "w_L_low_0": [0.5, 0.5], "w_L_high_0": [1.0, 1.0],
        "w_L_low_1": [0.6, 0.6], "w_L_high_1": [0.9, 0.9],
        "w_PV_low_0": [0.0, 1.0], "w_PV_high_0": [0.0, 2.0],
        "w_PV_low_1": [1.0, 1.0], "w_PV_high_1": [2.0, 2.0]})
    # ten rows of 10 s per interval; interval 0: 4 above, 2 below, 4 inside (load)
    load0 = [1.2] * 4 + [0.4] * 2 + [0.7] * 4
    plant = pd.DataFrame({
        "t": np.arange(1, 21) * 10.0, "k": [0] * 10 + [1] * 10,
        "w_L": load0 + [0.7] * 10,
        # PV: night in interval 0 (box [0, 0]); in interval 1 a rating-limited 5.0
        # (seen as 4.0: above 2.0) on 3 rows, the rest inside
        "w_PV": [0.0] * 10 + [5.0] * 3 + [1.5] * 7})
    return steps, plant


def test_shares_outside_the_box_are_their_closed_forms():
    steps, plant = _run()
    viol = {"p_F": np.array([True] + [False] * 5 + [True] + [False] * 13)}  # above, inside
    band = np.zeros(20, dtype=bool)
    band[[4, 15]] = True                    # row 4: load below; row 15: inside
    s = box_statistics(steps, plant, p_PV_max=4.0, J=2, violations=viol, band=band)
    assert s["load"] == {"above_share": 4 / 20, "below_share": 2 / 20, "above_samples": 4,
                         "below_samples": 2}
    assert s["pv"] == {"above_share": 3 / 20, "below_share": 0.0, "above_samples": 3,
                       "below_samples": 0}
    assert s["outside_share"] == pytest.approx(9 / 20) and s["outside_samples"] == 9
    assert (s["limit_violations_inside"], s["limit_violations_outside"]) == (1, 1)
    assert s["limit_violation_s_inside"] == s["limit_violation_s_outside"] == 10.0
    assert (s["band_s_inside"], s["band_s_outside"]) == (10.0, 10.0)


def test_coverage_is_measured_on_the_samples_of_the_interval_planned_for():
    steps, plant = _run()
    cov = sample_coverage(steps, plant, p_PV_max=4.0, J=2)
    # j = 0: interval 0 has 4 of 10 load samples inside, interval 1 all 10
    assert cov["load"][0] == pytest.approx(14 / 20)
    # j = 1: step 0's second box [0.6, 0.9] over interval 1 (all 0.7); step 1's
    # second interval is not in the run
    assert cov["load"][1] == 1.0
    # PV j = 0: interval 0 at night inside [0, 0]; interval 1: 7 of 10 inside
    assert cov["pv"][0] == pytest.approx(17 / 20)
    # PV j = 1: step 0's [1, 2] over interval 1: 7 of 10
    assert cov["pv"][1] == pytest.approx(0.7)


def test_a_value_on_a_bound_is_inside():
    steps, plant = _run()
    plant.loc[0:3, "w_L"] = 1.0              # exactly the upper bound
    above, below = outside(steps, plant, 4.0)["load"]
    assert not above[:4].any() and below.sum() == 2
