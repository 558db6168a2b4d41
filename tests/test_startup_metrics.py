"""FC start-ups, limit violations and an update's frequency transient, from synthetic plant
rows whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest


def _plant(p_F, k, on, u_F, T_ramp=0.0):
    """Plant rows with the FC's reference as the FMU records it: ramped from 0 over
    T_ramp after a switch-on, else the setpoint."""
    import pandas as pd

    t = [kk * 1800.0 + 10.0 * (1 + [x for x in k[:n]].count(kk)) for n, kk in enumerate(k)]
    first = [k.index(kk) for kk in k]  # the first row of each row's interval
    switched_on = [bool(on[n]) and f > 0 and not on[f - 1] for n, f in enumerate(first)]
    ref = [u * min((tt - kk * 1800.0) / T_ramp, 1.0) if T_ramp and sw else u
           for u, sw, kk, tt in zip(u_F, switched_on, k, t, strict=True)]
    return pd.DataFrame({"t": t, "k": k, "delta_F": on, "p_F": p_F, "u_F": u_F,
                         "u_ref_F": ref, "p_B": 0.0, "x_B": 1.0})


def test_an_fc_start_up_is_not_a_violation_but_a_later_dip_is():
    """Synthetic plant rows (10-s samples): the FC is off in interval 0 and
    switched on in 1; its power rises 0 -> 0.1 -> 0.19 -> 0.25 (start-up until it
    reaches p_F_min = 0.2), then dips to 0.15 (a violation) and recovers; in
    interval 2 (on before) a dip counts from its first sample."""
    from cosim.analyses.metrics import fc_startup, limit_violations
    from cosim.config import ExperimentConfig

    cfg = ExperimentConfig()
    plant = _plant(p_F=[0.0, 0.0, 0.0, 0.0, 0.1, 0.19, 0.25, 0.15, 0.3, 0.1, 0.5],
                   k=[0, 0, 0, 1, 1, 1, 1, 1, 1, 2, 2], on=[0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1],
                   u_F=[0.0] * 3 + [0.4] * 8)
    mask = fc_startup(plant, cfg)
    assert mask.tolist() == [False] * 3 + [True, True, True] + [False] * 5
    v = limit_violations(plant, cfg, mask)
    assert v["p_F"]["count"] == 2  # 0.15 in interval 1 and 0.1 in interval 2
    assert v["p_F"]["max_excess"] == pytest.approx(0.1)
    # the largest excess is the 0.1 pu in interval 2: its first sample, 1810 s in
    assert v["p_F"]["max_excess_t_s"] == plant["t"].iloc[9] == 3610.0
    assert v["p_B"]["max_excess_t_s"] is None  # no excess, no time
    assert limit_violations(plant, cfg)["p_F"]["count"] == 5  # without the rule


def test_with_ramped_references_the_start_up_lasts_until_the_reference_is_up():
    """T_ramp = 30 s and u_F = 0.2: the FC's own reference reaches p_F_min 30 s
    after the switch-on. A power that touches p_F_min earlier (pushed by the other
    unit's ramp) and falls back is still starting up; after 30 s a dip counts."""
    from cosim.analyses.metrics import fc_startup, limit_violations
    from cosim.config import ExperimentConfig

    cfg = ExperimentConfig()
    args = dict(p_F=[0.0, 0.25, 0.15, 0.22, 0.18, 0.3], k=[0, 1, 1, 1, 1, 1],
                on=[0, 1, 1, 1, 1, 1], u_F=[0.0] + [0.2] * 5)
    ramped = _plant(**args, T_ramp=30.0)
    assert ramped["u_ref_F"].tolist()[1:4] == pytest.approx([0.2 / 3, 0.4 / 3, 0.2])
    # samples at 1810 s (0.25), 1820 (0.15), 1830 (0.22: reference up), 1840 (0.18)
    assert fc_startup(ramped, cfg).tolist() == [False, True, True, False, False, False]
    assert limit_violations(ramped, cfg, fc_startup(ramped, cfg))["p_F"]["count"] == 1
    stepped = _plant(**args)  # T_ramp = 0: the first touch ends the start-up
    assert fc_startup(stepped, cfg).tolist() == [False] * 6
    assert limit_violations(stepped, cfg, fc_startup(stepped, cfg))["p_F"]["count"] == 2


def test_an_excursion_under_way_at_an_update_is_not_the_update_s_transient():
    """Synthetic mu (band ±0.314): interval 0 ends outside the band above it. In
    interval 1 (10-s samples) the excursion goes on for two samples (carried: steady),
    then the frequency comes back and an update-caused swing leaves the band again
    (transient); interval 2 starts outside the band on the other side (a swing of
    the update: transient; 20-s samples) and its 80-s sample is past the first
    minute (steady)."""
    import pandas as pd

    from cosim.analyses.metrics import update_transient

    k = [0, 0, 0, 1, 1, 1, 1, 1, 2, 2, 2, 2]
    t = [1760.0, 1780.0, 1800.0, 1810.0, 1820.0, 1830.0, 1840.0, 1850.0,
         3620.0, 3640.0, 3660.0, 3680.0]
    mu = [0.0, 0.4, 0.45, 0.42, 0.35, 0.1, -0.5, 0.4, -0.4, 0.0, 0.0, 0.5]
    plant = pd.DataFrame({"t": t, "k": k, "mu": mu})
    band = np.abs(np.array(mu)) > 0.314
    got = update_transient(plant, band, 1800.0)
    assert got.tolist() == [False, False, False, False, False, True, True, True,
                            True, True, True, False]
    assert (band & got).tolist() == [False] * 6 + [True, True, True, False, False, False]


def test_a_campaign_names_the_worst_excursion_and_excess_with_when_they_happened():
    """Two windows: the worst |mu| is the second window's, 3600 s after its start at
    step 2; the largest excess the first window's x_B, 900 s in."""
    import pandas as pd

    from cosim.analyses.windows import Outcome, Task, worst_events

    def outcome(start, mu, t_mu, k, excess):
        detail = {"p_F": {"count": 0, "max_excess": 0.0, "max_excess_t_s": None},
                  "x_B": {"count": 3, "max_excess": excess, "max_excess_t_s": 900.0}}
        return Outcome(Task("adaptive", pd.Timestamp(start)), {"status": "complete", "metrics": {
            "frequency_extreme_rad_s": mu, "frequency_extreme_t_s": t_mu,
            "frequency_extreme_k": k, "frequency_extreme_path": "soft",
            "limit_violation_detail": detail}})

    row = worst_events("adaptive", [outcome("2012-01-01 00:00", 0.3, 60.0, 0, 0.05),
                                    outcome("2012-01-08 00:00", 1.4, 3600.0, 2, 0.01)])
    assert row == ("| adaptive | 1.400 | 2012-01-08 01:00:00 (k = 2, soft) | 0.0500 | "
                   "x_B, 2012-01-01 00:15:00 |")
    assert worst_events("fixed", []) == "| fixed | – | – | – | – |"
