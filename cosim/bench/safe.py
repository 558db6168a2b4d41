"""The safe state: what a bench's units are given when the controller has nothing
better, once a fault has used up the last plan (:mod:`cosim.bench.serve`).

- every switched unit (fuel cell, diesel set) **on at its least power** p_min:
  on, it carries any part of a rising load up to p_max through its droop; at
  p_min, it leaves the most room below for PV to be used rather than curtailed;
- every storage unit **at a zero setpoint**: its droop share can go either way,
  charging from a surplus or discharging into a deficit, as far as its limits;
- PV **uncurtailed** (u_PV = p_PV_max): its availability is used, and a surplus
  beyond what storage takes shows as frequency, which every unit's droop answers;
- every gain at the fixed controller's **chi_fixed**: the imbalance is shared by
  all units in the same proportion, the sharing the paper's fixed baseline runs.

It cannot know the load or the PV, so it keeps the most margin both ways; it is
the fixed baseline's sharing without its planning, which is why a sustained fault
ends here rather than in the last plan's guess about hours ahead.
"""

from __future__ import annotations

from microgrid import Topology


def safe_inputs(topology: Topology, microgrid) -> dict[str, float]:
    """The safe state's plant inputs, by the plant's names (u_F, delta_F, chi_F, ...)."""
    out: dict[str, float] = {}
    for U in topology.units:
        switched = U in topology.switched
        out[f"u_{U.name}"] = float(U.p_min) if switched else 0.0
        out[f"chi_{U.name}"] = float(microgrid.chi_fixed)
        if switched:
            out[f"delta_{U.name}"] = 1.0
    out["u_PV"] = float(microgrid.p_PV_max)
    return out
