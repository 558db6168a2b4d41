"""Parameters: Table II defaults, TOML loading, one clear error per bad field."""

from __future__ import annotations

import numpy as np
import pytest

from controller import MicrogridParameters, ParameterError, SolverSettings


def test_defaults_are_table_ii():
    p = MicrogridParameters()
    assert (p.p_B_min, p.p_B_max, p.p_F_min, p.p_F_max) == (-1, 1, 0.2, 2)
    assert (p.p_PV_min, p.p_PV_max, p.x_min, p.x_max, p.x_0) == (0, 4, 0.2, 3, 0.3)
    assert (p.mu_min, p.mu_max, p.chi_min, p.chi_max, p.chi_fixed) == (-0.314, 0.314, 0.314,
                                                                          3.141, 0.5)
    assert (p.c_PV, p.c_B, p.c_Fru, p.c_Fru_lin, p.c_Fsw, p.gamma) == (1, 0.1, 0.13, 1.56,
                                                                        0.9, 0.2)
    assert (p.J, p.dT, p.delta_F_0) == (6, 0.5, 1)


def test_big_m_of_the_sharing_is_valid_and_tight():
    """Valid: no point of the disjunction (FC on: e_F = mu; FC off: e_F = 0; mu in
    the band) is cut off. Tight: a smaller M_F or a larger m_F cuts one off. And the
    rows exclude what the disjunction excludes."""
    from controller.problem import sharing_big_m

    p = MicrogridParameters()
    band = np.linspace(p.mu_min, p.mu_max, 201)
    for on in (0, 1):
        for mu in band:
            assert max(sharing_big_m(mu * on, mu, on, p.m_F, p.M_F)) <= 1e-12, (on, mu)
    for on in (0, 1):  # the points at the band's ends need the constants as they are
        hi, lo = (p.mu_max * on, p.mu_max, on), (p.mu_min * on, p.mu_min, on)
        assert max(sharing_big_m(*hi, p.m_F, p.M_F * (1 - 1e-6))) > 0
        assert max(sharing_big_m(*lo, p.m_F * (1 - 1e-6), p.M_F)) > 0
    assert max(sharing_big_m(0.1, 0.2, 1, p.m_F, p.M_F)) > 0    # FC on: e_F must be mu
    assert max(sharing_big_m(0.1, 0.1, 0, p.m_F, p.M_F)) > 0    # FC off: e_F must be 0
    assert max(sharing_big_m(0.0, p.mu_max + 1e-3, 0, p.m_F, p.M_F)) > 0  # band (13)


@pytest.mark.parametrize("field, value, match", [
    ("p_B_min", 0.5, r"p_B_min = 0.5 is outside the allowed range \(-inf, 0\)"),
    ("p_B_max", -1.0, r"p_B_max = -1.0 is outside the allowed range \(0, inf\)"),
    ("p_F_min", 3.0, r"p_F: the interval \[3, 2\] is empty"),
    ("chi_min", 4.0, r"chi: the interval \[4, 3.141\] is empty"),
    ("chi_min", 0.0, r"chi_min = 0.0 is outside the allowed range \(0, inf\)"),
    ("x_0", 5.0, r"x_0 = 5.0 is outside the allowed range \[0.2, 3\]"),
    ("x_min", 4.0, r"x: the interval \[4, 3\] is empty"),
    ("gamma", 1.5, r"gamma = 1.5 is outside the allowed range \(0, 1\]"),
    ("gamma", 0.0, r"gamma = 0.0 is outside the allowed range \(0, 1\]"),
    ("J", 0, r"J = 0 is outside the allowed range \[1, 48\]"),
    ("J", 2.5, "J must be an integer"),
    ("J", 6.0, "J must be an integer, got 6.0"),
    ("chi_fixed", 5.0, r"chi_fixed = 5.0 is outside the allowed range \[0.314, 3.141\]"),
    ("dT", 0.7, "dT = 0.7 h must divide 24 h"),
    ("dT", -0.5, r"dT = -0.5 is outside the allowed range \(0, 24\]"),
    ("mu_max", -0.1, r"mu_max = -0.1 is outside the allowed range \[0, inf\)"),
    ("c_B", -1.0, r"c_B = -1.0 is outside the allowed range \[0, inf\)"),
    ("delta_F_0", 2, r"delta_F_0 = 2 is outside the allowed range \[0, 1\]"),
    ("c_PV", "one", "c_PV must be a number, got 'one'"),
    ("x_max", float("nan"), "x_max must be finite"),
])
def test_invalid_field_names_the_field_and_range(field, value, match):
    with pytest.raises(ParameterError, match=match):
        MicrogridParameters(**{field: value})


def test_toml_loading_and_unknown_keys(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[microgrid]\nchi_max = 2.0\nx_0 = 1.0\n")
    p = MicrogridParameters.from_toml(f)
    assert (p.chi_max, p.x_0, p.chi_min) == (2.0, 1.0, 0.314)
    f.write_text("[microgrid]\nchi_maxx = 2.0\n")
    with pytest.raises(ParameterError, match=r"unknown key\(s\) in \[microgrid\]: chi_maxx"):
        MicrogridParameters.from_toml(f)


@pytest.mark.parametrize("kw, match", [
    (dict(backend="cplex"), "backend = 'cplex' is not one of scip, bonmin, gurobi"),
    (dict(time_limit=0), r"time_limit = 0 is outside the allowed range \(0, inf\)"),
    (dict(gap=2.0), r"gap = 2.0 is outside the allowed range \[0, 1\]"),
    (dict(threads=0), r"threads = 0 is outside"),
])
def test_invalid_solver_settings(kw, match):
    with pytest.raises(ParameterError, match=match):
        SolverSettings(**kw)
