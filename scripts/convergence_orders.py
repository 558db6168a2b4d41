"""Print the orders of convergence of the detailed plant to the phasor plant
(:mod:`plant.convergence`): ramped over 5 s and stepped, per signal, for eps
halving from 1/2 to 1/16; docs/results/detailed.md quotes them.

    python scripts/convergence_orders.py
"""

from __future__ import annotations

from plant.build import build_fmu
from plant.convergence import EPS, SIGNALS, Convergence, convergence


def main() -> None:
    detailed, phasor = build_fmu(model="DroopMicrogridEMT"), build_fmu()
    names = (*SIGNALS, "PLL mu")
    eps = " -> ".join(f"1/{round(1 / e)}" for e in EPS)
    for T_ramp, label in ((5.0, "5-s ramp"), (0.0, "stepped")):
        c = convergence(detailed, phasor, T_ramp)
        print(f"{label}, eps {eps}: orders, log2 of successive error ratios")
        for j, name in enumerate(names):
            e = c.errors[:, j]
            print(f"  {name:7s} max error {e[0]:.2e} .. {e[-1]:.2e}   orders "
                  + " ".join(f"{o:.2f}" for o in Convergence.orders(e)))
        for j, name in enumerate(("p_F", "p_B")):
            o = Convergence.orders(c.ends[:, j])
            print(f"  {name} at {20:g} s (the sharing): {c.ends[-1, j]:.2e}, orders "
                  + " ".join(f"{x:.2f}" for x in o))
        print(f"  PCC voltage range dV = {c.dV[-1]:.2e}, |p| max {c.p_peak:.2f}: "
              f"|p| dV = {c.p_peak * c.dV[-1]:.2e}")


if __name__ == "__main__":
    main()
