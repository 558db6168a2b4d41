"""The small-signal model of the droop-controlled units: against the FMU's transients and
against the two-unit closed form."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.analyses.smallsignal import coefficients, plant_modes
from cosim.studies.sensitivity import one_case


@pytest.mark.parametrize("chi, tau, X", [(3.141, 0.5, 0.1), (0.314, 0.5, 0.1),
                                         (1.0, 1.0, 0.2), (0.5, 0.25, 0.05)])
def test_settling_and_damping_agree_with_the_linearised_eigenvalues(fmu_path, chi, tau, X):
    """Constant inputs after one setpoint step: FMU against the small-signal model."""
    r = one_case(chi, tau, X, fmu_path=fmu_path)
    assert not r["lost_sync"]
    assert r["zeta"] == pytest.approx(r["zeta_lin"], rel=0.10)
    assert r["settling"] == pytest.approx(r["settling_lin"], rel=0.10)


def _two_unit_matrix(chi_F, chi_B, tau_F, tau_B, k_F, k_B) -> np.ndarray:
    """The paper's two units reduced by hand to (delta = theta_F - theta_B, pm_F, pm_B):
    dp_F = -dp_B = k_e d delta, k_e = k_F k_B / (k_F + k_B), so
    d delta/dt = -chi_F pm_F + chi_B pm_B, tau_i dpm_i/dt = -pm_i +- k_e delta."""
    k_e = k_F * k_B / (k_F + k_B)
    return np.array([[0.0, -chi_F, chi_B],
                     [k_e / tau_F, -1.0 / tau_F, 0.0],
                     [-k_e / tau_B, 0.0, -1.0 / tau_B]])


@pytest.mark.parametrize("chi_F, chi_B, tau_F, tau_B, p_F, p_B", [
    (3.141, 0.314, 0.5, 0.5, 1.0, 0.5), (0.314, 3.141, 0.25, 1.0, -0.5, 1.5),
    (1.0, 1.0, 0.5, 2.0, 0.0, 0.0)])
def test_the_n_unit_model_of_two_units_is_the_reduced_closed_form(chi_F, chi_B, tau_F, tau_B,
                                                                   p_F, p_B):
    """The N-unit small-signal model for the paper's two units has the eigenvalues of
    the hand-reduced three-state model (less the common rotation), and for equal
    filters the closed-form damping zeta = 1 / (2 sqrt(tau (chi_F + chi_B) k_e))."""
    k = coefficients([p_F, p_B], [10.0, 10.0])     # a = V^2 / X = 1 / 0.1
    m = plant_modes([chi_F, chi_B], [tau_F, tau_B], k)
    ref = np.linalg.eigvals(_two_unit_matrix(chi_F, chi_B, tau_F, tau_B, *k))
    assert np.sort_complex(m.eigenvalues) == pytest.approx(np.sort_complex(ref), rel=1e-10)
    if tau_F == tau_B:
        k_e = k[0] * k[1] / (k[0] + k[1])
        zeta = 1 / (2 * np.sqrt(tau_F * (chi_F + chi_B) * k_e))
        assert m.zeta == pytest.approx(zeta, rel=1e-12)
    # one battery alone (every FC off): its filter lag only, no oscillatory mode
    alone = plant_modes([chi_B], [tau_B], coefficients([p_B], [10.0]))
    assert alone.zeta == 1.0 and alone.eigenvalues == pytest.approx([-1.0 / tau_B])
