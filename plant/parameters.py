"""FMU parameters that are the plant's own (not shared with the MPC's Table II).

The defaults are the FMU's declared start values (``fmu/modelDescription.xml``);
``tests/test_fmu_build.py`` checks that they agree. Limits and the initial SoC
(x_0, x_min, x_max, p_F_min/max, p_B_min/max) come from
:class:`controller.MicrogridParameters` so the plant and the MPC share them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields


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

    def __post_init__(self) -> None:
        for f in fields(PlantDynamics):  # its own fields; subclasses check theirs
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v > 0):
                raise ValueError(f"[plant] {f.name} = {v!r} must be a positive number")
