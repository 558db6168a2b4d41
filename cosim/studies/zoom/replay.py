"""One window through one plant (any :class:`plant.protocol.PlantFactory`): a table
in the run's plant format, and what the plant adds (network loss, PLL frequency)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from plant import PlantFactory
from plant.models import DEFAULT, named

from ...engine.schema import RunSchema
from .windows import SETTLE_S, Window

# the plant the runs use and the one that checks it (plant.models), by name: the
# zoom's columns are <measure>_phasor and <measure>_detailed
PLANTS = {m.name: m.folder for m in (DEFAULT, named("detailed"))}


def replay(plant: PlantFactory, w: Window, parameters: dict, schema: RunSchema
           ) -> tuple[pd.DataFrame, dict[str, np.ndarray]]:
    """One window through one plant: a table in the run's plant format whose first
    row is the start (interval k-1's inputs, at the update's time), and per row
    the power the network loses (``loss``, pu; :func:`network_loss`, zero in the
    phasor plant) and, where the plant has a PLL, its frequency (``mu_pll``)."""
    params = {**parameters, **{f"x_0_{b}": x for b, x in w.x_0.items()}}
    t_update = float(w.times[0])
    p = plant.open(params, w.before, start_time=t_update - SETTLE_S,
                   instance_name=f"zoom{w.k}")
    try:
        detailed = all(n in p.outputs for n in DETAILED_OUTPUTS)
        record = (*schema.record, *(DETAILED_OUTPUTS if detailed else ()))
        p.step_to(t_update)
        start = p.get_vector(record)
        start_flags = p.get_flags(schema.flags)
        p.set(**w.after)
        rows, flags = p.sweep(w.times, {"w_PV": w.w_PV, "w_L": w.w_L}, record, schema.flags)
    finally:
        p.close()
    n = len(w.times) - 1
    rec = np.vstack([start, rows])
    table = {"t": w.times, "k": np.r_[w.k - 1, np.full(n, w.k)],
             "w_PV": np.r_[w.before["w_PV"], w.w_PV], "w_L": np.r_[w.before["w_L"], w.w_L]}
    table.update({name: rec[:, j] for j, name in enumerate(record)})
    table.update({name: np.r_[w.before[name], np.full(n, w.after[name])]
                  for name in schema.applied})
    fl = np.vstack([start_flags, flags])
    table.update({name: fl[:, j] for j, name in enumerate(schema.flags)})
    extra = {"loss": network_loss(w.times, table, schema) if detailed else np.zeros(n + 1)}
    if detailed:
        extra["mu_pll"] = table["mu_pll"]
    return pd.DataFrame(table, columns=list(schema.plant_columns)), extra


DETAILED_OUTPUTS = ("E_loss", "p_load", "mu_pll")  # the detailed plant's, used here


def network_loss(times: np.ndarray, table: dict, schema: RunSchema) -> np.ndarray:
    """The power the detailed plant's lines and coupling inductors lose (pu) at each
    row: over each communication step the mean, from its loss energy ``E_loss``
    (pu h); at the start, where the network is in steady state, the balance of the
    units' and the PV unit's powers against the load's."""
    start = sum(table[f"p_{n}"][0] for n in schema.units) + table["p_PV"][0] \
        - table["p_load"][0]
    return np.r_[start, np.diff(table["E_loss"]) * 3600.0 / np.diff(times)]
