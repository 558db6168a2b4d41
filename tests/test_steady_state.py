"""plant.steady_state, eq. (8)-(9), against closed forms written out here."""

from __future__ import annotations

import numpy as np
import pytest

from plant import steady_state

ON = dict(u_F=1.0, u_B=0.2, u_PV=1.0, chi_F=3.141, chi_B=0.314, w_PV=0.8, w_L=2.0)


def test_both_units_share_by_their_gains():
    ss = steady_state(**ON, delta_F=True)
    mu = (2.0 - 0.8 - 1.0 - 0.2) / (1 / 3.141 + 1 / 0.314)  # (w_L - p_PV - sum u) / sum 1/chi
    assert ss.mu == pytest.approx(mu, rel=1e-15)
    assert ss.p_F == pytest.approx(1.0 + mu / 3.141, rel=1e-15)
    assert ss.p_B == pytest.approx(0.2 + mu / 0.314, rel=1e-15)
    assert ss.p_PV == 0.8  # min(u_PV, w_PV)
    assert ss.p_F + ss.p_B + ss.p_PV == pytest.approx(2.0, rel=1e-15)  # balance (6a)


def test_the_fc_is_on_unless_told_otherwise():
    assert steady_state(**ON) == steady_state(**ON, delta_F=True)


def test_fc_off_the_battery_carries_the_whole_deviation():
    ss = steady_state(**dict(ON, chi_F=0.0), delta_F=False)  # chi_F is 0 while off
    assert ss.p_F == 0.0
    assert ss.mu == pytest.approx(0.314 * (2.0 - 0.8 - 0.2), rel=1e-15)
    assert ss.p_B == pytest.approx(2.0 - 0.8, rel=1e-15)


@pytest.mark.parametrize("bad", [dict(chi_B=0.0), dict(chi_B=-1.0), dict(chi_F=0.0),
                                 dict(chi_F=-0.5)])
def test_a_zero_or_negative_gain_of_a_connected_unit_is_refused(bad):
    with pytest.raises(ValueError, match="must be > 0"):
        steady_state(**dict(ON, **bad), delta_F=True)


def test_scalars_give_floats_and_arrays_give_arrays():
    ss = steady_state(**ON, delta_F=True)
    assert all(type(v) is float for v in (ss.p_F, ss.p_B, ss.p_PV, ss.mu))
    n = 5
    arr = {k: np.full(n, v) for k, v in ON.items()}
    on = np.array([True, False, True, False, True])
    arr["chi_F"] = np.where(on, 3.141, 0.0)
    sa = steady_state(**arr, delta_F=on)
    for v in (sa.p_F, sa.p_B, sa.p_PV, sa.mu):
        assert isinstance(v, np.ndarray) and v.shape == (n,)
    one = steady_state(**ON, delta_F=True)
    off = steady_state(**dict(ON, chi_F=0.0), delta_F=False)
    assert sa.mu[0] == one.mu and sa.mu[1] == off.mu and sa.p_F[1] == 0.0
