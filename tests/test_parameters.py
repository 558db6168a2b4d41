"""Parameters: Table II defaults, the paper's keys, one clear error per bad field."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from controller import MicrogridParameters, ParameterError, SolverSettings
from microgrid import PAPER_KEYS, paper


def test_defaults_are_table_ii():
    p = MicrogridParameters()
    F, B = paper().units
    assert (B.p_min, B.p_max, F.p_min, F.p_max) == (-1, 1, 0.2, 2)
    assert (p.p_PV_min, p.p_PV_max, B.x_min, B.x_max, B.x_0) == (0, 4, 0.2, 3, 0.3)
    assert (p.mu_min, p.mu_max, p.chi_min, p.chi_max, p.chi_fixed) == (-0.314, 0.314, 0.314,
                                                                          3.141, 0.5)
    assert (p.c_PV, B.c_B, F.c_Fru, F.c_Fru_lin, F.c_Fsw, p.gamma) == (1, 0.1, 0.13, 1.56,
                                                                        0.9, 0.2)
    assert (p.J, p.dT, F.delta_0) == (6, 0.5, 1)
    # the plant's data of both units: Table II's plant (filters, reactances, voltages)
    assert [(u.tau, u.X, u.V) for u in (F, B)] == [(0.5, 0.1, 1.0)] * 2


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
    ("chi_min", 4.0, r"chi: the interval \[4, 3.141\] is empty"),
    ("chi_min", 0.0, r"chi_min = 0.0 is outside the allowed range \(0, inf\)"),
    ("gamma", 1.5, r"gamma = 1.5 is outside the allowed range \(0, 1\]"),
    ("gamma", 0.0, r"gamma = 0.0 is outside the allowed range \(0, 1\]"),
    ("J", 0, r"J = 0 is outside the allowed range \[1, 48\]"),
    ("J", 2.5, "J must be an integer"),
    ("J", 6.0, "J must be an integer, got 6.0"),
    ("chi_fixed", 5.0, r"chi_fixed = 5.0 is outside the allowed range \[0.314, 3.141\]"),
    ("dT", 0.7, "dT = 0.7 h must divide 24 h"),
    ("dT", -0.5, r"dT = -0.5 is outside the allowed range \(0, 24\]"),
    ("mu_max", -0.1, r"mu_max = -0.1 is outside the allowed range \[0, inf\)"),
    ("c_PV", "one", "c_PV must be a number, got 'one'"),
    ("p_PV_max", float("nan"), "p_PV_max must be finite"),
])
def test_invalid_field_names_the_field_and_range(field, value, match):
    with pytest.raises(ParameterError, match=match):
        MicrogridParameters(**{field: value})


@pytest.mark.parametrize("section, key, value, match", [
    ("microgrid", "p_B_min", 0.5, r"\[microgrid\] p_B_min = 0.5: unit B p_min = 0.5 is outside "
     r"the allowed range \(-inf, 0\)"),
    ("microgrid", "p_B_max", -1.0, r"p_B_max = -1.0: unit B p_max = -1.0 is outside"),
    ("microgrid", "p_F_min", 3.0, r"p_F_min = 3.0: unit F p: the interval \[3, 2\] is empty"),
    ("microgrid", "x_0", 5.0, r"x_0 = 5.0: unit B x_0 = 5.0 is outside the allowed range "
     r"\[0.2, 3\]"),
    ("microgrid", "x_min", 4.0, r"unit B x: the interval \[4, 3\] is empty"),
    ("microgrid", "c_B", -1.0, r"c_B = -1.0 is outside the allowed range \[0, inf\)"),
    ("microgrid", "delta_F_0", 2, r"\[microgrid\] delta_F_0 = 2: unit F delta_0 = 2 is outside "
     r"the allowed range \[0, 1\]"),
    ("microgrid", "x_max", float("nan"), "unit B x_max must be finite"),
    ("plant", "X_F", 0.0, r"\[plant\] X_F = 0.0: unit F X = 0.0 is outside the allowed range "
     r"\(0, inf\)"),
])
def test_a_bad_paper_key_names_the_key_the_unit_and_the_range(section, key, value, match):
    """The paper's names of its units' values are shorthand for the units' fields:
    a bad one is refused naming the key as written, the unit's field and the range."""
    with pytest.raises(ParameterError, match=match):
        paper({section: {key: value}})


def test_paper_keys_set_the_units_fields_and_nothing_else():
    T = paper({"microgrid": {"x_0": 1.0, "p_F_max": 3.0}, "plant": {"X_B": 0.2}})
    F, B = T.units
    assert (B.x_0, F.p_max, B.X) == (1.0, 3.0, 0.2)
    assert replace(F, p_max=2.0) == paper().units[0]
    assert replace(B, x_0=0.3, X=0.1) == paper().units[1]
    assert {k for keys in PAPER_KEYS.values() for k in keys} >= {"p_F_min", "x_0", "tau_B"}


@pytest.mark.parametrize("kw, match", [
    (dict(backend="cplex"), "backend = 'cplex' is not one of scip, bonmin, gurobi"),
    (dict(time_limit=0), r"time_limit = 0 is outside the allowed range \(0, inf\)"),
    (dict(gap=2.0), r"gap = 2.0 is outside the allowed range \[0, 1\]"),
    (dict(threads=0), r"threads = 0 is outside"),
])
def test_invalid_solver_settings(kw, match):
    with pytest.raises(ParameterError, match=match):
        SolverSettings(**kw)
