"""The study's comparison table: the paper's Table III beside ours, with our extra rows."""

from __future__ import annotations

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
    """Every label, value, format and the paper's numbers, as the study's table.md writes them."""
    assert comparison_table({"adaptive": ADAPTIVE, "fixed": FIXED}) == TABLE


def test_comparison_with_zero_fixed_fc_energy_says_so():
    text = comparison_table({"adaptive": ADAPTIVE, "fixed": dict(FIXED, fc_energy_puh=0.0)})
    assert "FC energy n/a (zero in fixed)" in text


def test_another_microgrids_table_gives_the_batteries_net_as_a_difference():
    """The batteries' net delivery is near zero over a run (charge and discharge): a
    ratio of two such nets says nothing, their difference in pu h does."""
    units = {"F": {"kind": "fc", "energy_puh": 15.0, "starts": 3, "on_hours": 37.0},
             "B": {"kind": "battery", "energy_puh": 0.025, "soc_min": 0.2, "soc_max": 3.0}}
    a = dict(ADAPTIVE, battery_energy_puh=0.025, fc_startup_s=1.0, units=units)
    f = dict(FIXED, battery_energy_puh=-0.004, fc_startup_s=1.0,
             units={**units, "B": dict(units["B"], energy_puh=-0.004)})
    text = comparison_table({"adaptive": a, "fixed": f}, paper=False)
    assert "| Battery energy delivered, all (pu h) | 0.025 | -0.004 | +0.029 pu h |" in text
    assert "| PV energy (pu h) | 28.300 | 25.900 | +9.3% |" in text
    assert "(paper)" not in text
