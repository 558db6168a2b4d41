"""The detailed plant against the phasor plant as its fast dynamics vanish.

:meth:`plant.parameters.DetailedDynamics.faster` multiplies every time scale of
the detailed plant faster than the droop's by eps. Both plants start in the
synchronized steady state of ``INPUTS`` and take the update ``UPDATE`` (a
setpoint move and a gain swap, the kind an MPC update brings); the errors of
the detailed plant against the phasor plant over the following ``HORIZON``
seconds, for eps halving, give the orders of convergence
(``python scripts/convergence_orders.py`` prints them; tests/test_plant_detailed.py
checks them). The phasor plant's PCC voltage V_0 is set to the detailed
plant's at the start: the phasor plant holds it fixed, the detailed network
sets it from the reactive flows.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .fmu import FMUPlant
from .parameters import DetailedDynamics

INPUTS = dict(u_F=1.0, u_B=0.0, u_PV=0.5, chi_F=0.5, chi_B=0.5, w_PV=0.5, w_L=1.2,
              delta_F=True)
UPDATE = dict(u_F=0.4, u_B=0.6, chi_F=1.0, chi_B=0.314)
HORIZON = 20.0  # s after the update, sampled every 0.01 s
# what is compared: the phasor plant's outputs, and the detailed plant's PLL
# frequency against the phasor plant's PCC frequency
SIGNALS = ("p_F", "p_B", "mu_F", "mu_B", "mu")
EPS = (0.5, 0.25, 0.125, 0.0625)


@dataclass(frozen=True)
class Convergence:
    """Per eps (rows, in the order of ``eps``): ``errors``, max over the horizon of
    |detailed - phasor| of SIGNALS and of the PLL's frequency against mu; ``ends``,
    |detailed - phasor| of p_F, p_B at the horizon's end (the sharing); ``dV``, the
    range of the detailed PCC voltage; ``p_peak``, the phasor plant's largest
    |p| through the update."""

    eps: tuple[float, ...]
    errors: np.ndarray
    ends: np.ndarray
    dV: np.ndarray
    p_peak: float

    @staticmethod
    def orders(errors: np.ndarray) -> np.ndarray:
        """log2 of the error ratio of successive eps (each half the one before)."""
        return np.log2(errors[:-1] / errors[1:])


def convergence(detailed_fmu: Path, phasor_fmu: Path, T_ramp: float,
                eps: tuple[float, ...] = EPS) -> Convergence:
    """The errors of the module docstring with the update ramped over ``T_ramp``."""
    t = np.r_[0.0, np.arange(1, int(round(HORIZON / 0.01)) + 1) * 0.01]
    errors, ends, dV, f = [], [], [], None
    for e in eps:
        D = DetailedDynamics().faster(e)
        fast = {n: getattr(D, n) for n in D.FAST}
        with FMUPlant(detailed_fmu, parameters={**fast, "T_ramp": T_ramp}, inputs=INPUTS) as p:
            V0 = p.get("V_pcc")["V_pcc"]
            p.set(**UPDATE)
            d, _ = p.sweep(t, {}, (*SIGNALS, "mu_pll", "V_pcc"))
        with FMUPlant(phasor_fmu, parameters={"V_0": V0, "T_ramp": T_ramp}, inputs=INPUTS) as p:
            p.set(**UPDATE)
            f, _ = p.sweep(t, {}, SIGNALS)
        n, mu = len(SIGNALS), SIGNALS.index("mu")
        errors.append(np.r_[np.abs(d[:, :n] - f).max(axis=0), np.abs(d[:, n] - f[:, mu]).max()])
        ends.append(np.abs(d[-1, :2] - f[-1, :2]))
        dV.append(np.ptp(d[:, n + 1]))
    return Convergence(tuple(eps), np.array(errors), np.array(ends), np.array(dV),
                       float(np.abs(f[:, :2]).max()))
