"""Droop gains recovered from the shares form: they realise the planned shares, share one
frequency, and are the smallest that do."""

from __future__ import annotations

import numpy as np
import pytest

from controller import MicrogridParameters
from controller.problem import recover_gains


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
