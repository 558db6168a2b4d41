"""The paper's Table III as the study prints it, and the projected formulation's gains."""

from __future__ import annotations

import numpy as np
import pytest

from controller import MicrogridParameters
from controller.problem import recover_gains
from cosim.analyses.metrics import comparison_table

ADAPTIVE = {"pv_energy_puh": 28.3, "fc_energy_puh": 18.9, "solve_time_mean_s": 0.082,
            "solve_time_max_s": 0.706, "pv_available_puh": 49.01, "curtailment_share": 0.422,
            "fc_starts": 4, "fc_on_hours": 34.5, "soc_min": 0.3, "soc_max": 3.0,
            "fallback_steps": 0, "tie_break_failed_steps": 0, "shed_energy_puh": 0.0047,
            "limit_violations": 22,
            "frequency_band_violation_s": 420.1, "forecast_coverage": {"pv": 0.95, "load": 0.93},
            "fc_startup_s": 7.5, "frequency_band_violation_transient_s": 400.0,
            "frequency_band_violation_steady_s": 20.1}
FIXED = dict(ADAPTIVE, pv_energy_puh=25.9, fc_energy_puh=21.3, solve_time_mean_s=0.025,
             solve_time_max_s=0.104, curtailment_share=0.471, fc_on_hours=35.5, soc_min=0.291,
             limit_violations=20, frequency_band_violation_s=3421.2, fallback_steps=1,
             frequency_band_violation_transient_s=3000.0,
             frequency_band_violation_steady_s=421.2, fc_startup_s=0.0,
             forecast_coverage={"pv": 0.9, "load": 0.8})

TABLE = """\
| | Adaptive (ours) | Fixed (ours) | Adaptive (paper) | Fixed (paper) |
|---|---|---|---|---|
| Cumulative PV energy (pu h) | 28.300 | 25.900 | 24.18 | 22.489 |
| Cumulative FC energy (pu h) | 18.900 | 21.300 | 26.734 | 28.416 |
| Mean / max solve time (s) | 0.082 / 0.706 | 0.025 / 0.104 | 0.058 / 0.584 | 0.013 / 0.1079 |
| PV available (pu h) | 49.010 | 49.010 | – | – |
| Curtailment share | 42.2% | 47.1% | – | – |
| FC starts / on-hours | 4 / 34.5 | 4 / 35.5 | – | – |
| SoC range (pu h) | 0.300 – 3.000 | 0.291 – 3.000 | – | – |
| Steps not solved to optimality | 0 | 1 | – | – |
| Steps whose tie-break stage failed | 0 | 0 | – | – |
| Shed load (pu h) | 0.0047 | 0.0047 | – | – |
| Plant limit violations (samples) | 22 | 20 | – | – |
| FC start-up below p_F_min (s) | 7.5 | 0.0 | – | – |
| Time outside the frequency band (s) | 420.1 | 3421.2 | – | – |
| … an update's transient (first 60 s) / the rest (s) | 400.0 / 20.1 | 3000.0 / 421.2 | – | – |
| Forecast coverage PV / load (1st step) | 95% / 93% | 90% / 80% | – | – |

Adaptive vs fixed: PV energy +9.3%, FC energy -11.3% (paper: +7.5 %, −6 %).
"""


def test_comparison_table_is_table_iii_with_our_extra_rows():
    """Every label, value, format and the paper's numbers, as the README shows them."""
    assert comparison_table({"adaptive": ADAPTIVE, "fixed": FIXED}) == TABLE


def test_comparison_with_zero_fixed_fc_energy_says_so():
    text = comparison_table({"adaptive": ADAPTIVE, "fixed": dict(FIXED, fc_energy_puh=0.0)})
    assert "FC energy n/a (zero in fixed)" in text


def test_recovered_gains_realise_the_share_and_are_the_smallest():
    """recover_gains (projected formulation), two units: chi_F / (chi_F + chi_B) =
    alpha (the battery's share), both in [chi_min, chi_max], and the unit carrying
    the larger share runs at chi_min (the smallest gains realising alpha); shares
    beyond the realisable range are clipped to it; FC off: chi_F = 0, chi_B = chi_min."""
    P = MicrogridParameters()
    lo, hi = P.chi_min / (P.chi_min + P.chi_max), P.chi_max / (P.chi_min + P.chi_max)
    alpha = np.linspace(lo, hi, 41)

    def gains(alpha, on):
        chi_B, chi_F = recover_gains(P, np.array([alpha, 1 - alpha]),
                                     np.array([np.ones_like(on), on]))
        return chi_F, chi_B

    chi_F, chi_B = gains(alpha, np.ones_like(alpha, dtype=bool))
    assert chi_F / (chi_F + chi_B) == pytest.approx(alpha, rel=1e-12)
    assert np.all(chi_F >= P.chi_min - 1e-12) and np.all(chi_F <= P.chi_max + 1e-12)
    assert np.all(chi_B >= P.chi_min - 1e-12) and np.all(chi_B <= P.chi_max + 1e-12)
    assert np.minimum(chi_F, chi_B) == pytest.approx(np.full_like(alpha, P.chi_min))
    far_F, far_B = gains(np.array([0.0, 1.0]), np.array([True, True]))
    assert far_F / (far_F + far_B) == pytest.approx([lo, hi])
    off_F, off_B = gains(np.array([0.3]), np.array([False]))
    assert off_F[0] == 0.0 and off_B[0] == P.chi_min


def test_recovered_gains_of_many_units_share_one_frequency():
    """Four units, one FC off in some steps: chi_i beta_i is the same for every
    connected unit (one mu, chi_i d_i = mu), every gain in [chi_min, chi_max], the
    largest share at chi_min; a share beyond what n units can realise is clipped."""
    P = MicrogridParameters()
    rng = np.random.default_rng(3)
    r = P.chi_min / P.chi_max
    J = 50
    connected = np.ones((4, J), dtype=bool)
    connected[3, ::3] = False
    raw = rng.uniform(r, 1.0, (4, J))      # pairwise ratios within [r, 1/r]
    raw[:, 1] = [1.0, r, r, r]             # the extreme: one unit at chi_min, 3 at chi_max
    raw = np.where(connected, raw, 0.0)
    beta = raw / raw.sum(axis=0)
    chi = recover_gains(P, beta, connected)
    assert np.all(chi[~connected] == 0.0)
    prod = np.where(connected, chi * beta, np.nan)
    assert np.nanmax(prod, axis=0) == pytest.approx(np.nanmin(prod, axis=0), rel=1e-12)
    on = chi[connected]
    assert on.min() >= P.chi_min * (1 - 1e-12) and on.max() <= P.chi_max * (1 + 1e-12)
    assert np.where(connected, chi, np.inf).min(axis=0) == pytest.approx(np.full(J, P.chi_min))
    assert chi[:, 1] == pytest.approx([P.chi_min, P.chi_max, P.chi_max, P.chi_max])
    beyond = recover_gains(P, np.array([[0.97], [0.01], [0.01], [0.01]]), np.ones((4, 1), bool))
    assert beyond[:, 0] == pytest.approx([P.chi_min, P.chi_max, P.chi_max, P.chi_max], rel=1e-9)


def test_plant_csv_text_is_byte_for_byte_what_pandas_writes():
    """The master's fast writer against pandas' to_csv, on awkward doubles
    (subnormal, huge, negative zero, 0.1 + 0.2, NaN), integers, booleans and
    held scalars: every cell reads back to the same value."""
    import io

    import pandas as pd

    from cosim.engine.folders import csv_text

    rng = np.random.default_rng(7)
    n = 64
    awkward = np.array([5e-324, 1.7976931348623157e308, -0.0, 0.1 + 0.2, np.nan, 1e16,
                        123456789.0, -1e-5])
    table = {"t": np.cumsum(rng.uniform(0.01, 10, n)), "k": 3,
             "x_B": np.concatenate([awkward, rng.normal(0, 1e3, n - len(awkward))]),
             "y": rng.lognormal(0, 20, n), "u": 0.30000000000000004, "on": True,
             "flag": rng.integers(0, 2, n), "b": rng.integers(0, 2, n).astype(bool)}
    frame = pd.DataFrame({k: (v if np.ndim(v) else [v] * n) for k, v in table.items()})
    for header in (True, False):
        assert csv_text(table, n, header) == frame.to_csv(index=False, header=header)
    back = pd.read_csv(io.StringIO(csv_text(table, n, True)))
    assert np.array_equal(back["x_B"].to_numpy(), table["x_B"], equal_nan=True)
    assert np.array_equal(back["y"].to_numpy(), table["y"])
    with pytest.raises(ValueError, match="column t has shape"):
        csv_text({"t": np.zeros(3)}, 4, True)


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
