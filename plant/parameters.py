"""FMU parameters that are the plant's own (not shared with the MPC's Table II).

The defaults are the FMU's declared start values (its ``modelDescription.xml``);
``tests/test_fmu_build.py`` checks that they agree. Limits and the initial SoC
(x_0, x_min, x_max, p_F_min/max, p_B_min/max) come from
:class:`controller.MicrogridParameters` so the plant and the MPC share them.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, fields

from .resources import DESCRIPTION, FMU_SOURCE_DIR

# Constants of model.c that are not parameters, defined here once: the generator
# writes them into config.h and the reference ODE uses them.
PIN_DEPTH = 0.01        # pu past an energy limit over which a held battery's angle is
                        # drawn in to follow its leader's (evaluate() in model.c)
LIMITER_ACTIVE = 1e-9   # limiter states below this magnitude count as inactive (flags)


@functools.cache
def fmu_ranges() -> dict[str, tuple[str, float, float]]:
    """(causality, min, max) of every Real input and parameter, as the FMU's model
    description declares them: the ranges the FMU itself enforces."""
    root = ET.parse(FMU_SOURCE_DIR / DESCRIPTION).getroot()
    out = {}
    for sv in root.iter("ScalarVariable"):
        real = sv.find("Real")
        if real is not None and sv.get("causality") in ("input", "parameter"):
            out[sv.get("name")] = (sv.get("causality"), float(real.get("min", "-inf")),
                                   float(real.get("max", "inf")))
    return out


def check_plant_parameters(values: Mapping[str, float], where: str = "[plant]") -> None:
    """Refuse values the FMU would refuse at initialisation, naming the field and the
    range: the declared parameter ranges and the limiter's stability condition
    k_lim tau_i < 1 (Routh-Hurwitz, see fmu/DroopMicrogrid/model.c)."""
    ranges = fmu_ranges()
    for name, value in values.items():
        if name not in ranges:
            continue
        _, lo, hi = ranges[name]
        if not (isinstance(value, int | float) and not isinstance(value, bool)
                and math.isfinite(value) and lo <= value <= hi):
            raise ValueError(f"{where} {name} = {value!r} is outside the FMU's allowed range "
                             f"[{lo:g}, {hi:g}]")
    k = values.get("k_lim")
    for tau in ("tau_F", "tau_B"):
        if k is not None and tau in values and not k * values[tau] < 1.0:
            raise ValueError(f"{where} k_lim * {tau} = {k * values[tau]:g} must be < 1 (the "
                             f"power limiter is unstable otherwise): k_lim < {1 / values[tau]:g}")


@dataclass(frozen=True)
class PlantDynamics:
    tau_F: float = 0.5      # s, power measurement filters (7b)
    tau_B: float = 0.5
    tau_PV: float = 1.0     # s, PV current-control lag
    X_F: float = 0.1        # pu, coupling reactances
    X_B: float = 0.1
    V_F: float = 1.0        # pu, voltage magnitudes
    V_B: float = 1.0
    V_0: float = 1.0
    x_band: float = 0.01    # pu h, SoC band of the energy limiter
    k_lim: float = 0.5      # 1/s, limiter gain (stable iff k_lim tau < 1)
    rtol: float = 1e-8      # internal solver
    atol: float = 1e-10
    h_max: float = 1.0      # s
    T_ramp: float = 0.0     # s, ramp of every setpoint and gain change (0: steps)

    # fields that may be zero
    MAY_BE_ZERO = ("T_ramp",)

    def __post_init__(self) -> None:
        for f in fields(PlantDynamics):  # its own fields; subclasses check theirs
            v = getattr(self, f.name)
            zero_ok = f.name in self.MAY_BE_ZERO
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and (v >= 0 if zero_ok else v > 0)):
                raise ValueError(f"[plant] {f.name} = {v!r} must be a "
                                 f"{'non-negative' if zero_ok else 'positive'} number")
        check_plant_parameters({f.name: getattr(self, f.name) for f in fields(PlantDynamics)})
