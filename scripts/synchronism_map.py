"""Where each plant loses synchronism, over the coupling reactance and the load.

For each coupling reactance X (both units, pu), two questions, each answered by
a bisection on the load w_L (to 0.01 pu) between 0.1 pu and the units'
capacity, 3 pu (above it the load is shed: the network never carries more):

- started: the largest w_L at which the plant, started in its synchronized
  steady state (u_F = u_B = 0.05, no PV, chi = 0.5), stays synchronized for 3 s
  (the equilibrium is stable);
- stepped: the largest w_L to which the load may step at t = 1 s from that
  steady state at w_L = 0.1 with the plant synchronized 2 s later.

Synchronism lost is the FMU's fmi2Error "loss of synchronism"; the phasor plant
runs on 10-ms steps, the detailed plant on 1-ms steps. Prints a Markdown table
with the command, commit, date and machine, as docs/plant.md shows it.

    python scripts/synchronism_map.py
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import sys

from plant import FMUPlant, PlantError
from plant.build import build_fmu

START = dict(u_F=0.05, u_B=0.05, u_PV=0.0, chi_F=0.5, chi_B=0.5, w_PV=0.0, w_L=0.1,
             delta_F=True)
REACTANCES = (0.05, 0.1, 0.2, 0.25, 0.3, 0.4, 0.5, 1.0)
PLANTS = {"phasor": ("DroopMicrogrid", 0.01), "detailed": ("DroopMicrogridEMT", 0.001)}
W_MAX = 3.0  # p_max_F + p_max_B of the paper's microgrid


def holds(fmu, h: float, X: float, w_L: float, stepped: bool) -> bool:
    """Whether the plant stays synchronized (see the module's docstring)."""
    try:
        inputs = START if stepped else {**START, "w_L": w_L}
        with FMUPlant(fmu, parameters=dict(X_F=X, X_B=X), inputs=inputs) as p:
            if stepped:
                p.step_to(1.0)
                p.set(w_L=w_L)
            for _ in range(round((2.0 if stepped else 3.0) / h)):
                p.step(h)
        return True
    except PlantError as err:
        if "synchron" not in str(err):
            raise
        return False


def limit(fmu, h: float, X: float, stepped: bool) -> str:
    """The largest w_L (to 0.01) held, as a table cell."""
    if holds(fmu, h, X, W_MAX, stepped):
        return f"{W_MAX:g} (all)"
    lo, hi = 0.1, W_MAX
    if not holds(fmu, h, X, lo, stepped):
        return "none"
    while hi - lo > 0.01:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if holds(fmu, h, X, mid, stepped) else (lo, mid)
    return f"{lo:.2f}"


def main() -> int:
    fmus = {k: build_fmu(model=m) for k, (m, _) in PLANTS.items()}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip() or "unknown"
    print(f"Made by `python scripts/synchronism_map.py` at {commit}, "
          f"{datetime.date.today()}, on {platform.machine()} {platform.system()}, "
          f"{os.cpu_count()} cores.\n")
    print("| X (pu) | phasor, started | phasor, stepped | detailed, started | "
          "detailed, stepped |")
    print("|---:|---:|---:|---:|---:|")
    for X in REACTANCES:
        cells = [limit(fmus[k], h, X, stepped) for k, (_, h) in PLANTS.items()
                 for stepped in (False, True)]
        print(f"| {X:g} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
