"""The run tables, declared once: what the loop writes and every reader checks.

``steps.csv`` has one row per MPC step, ``plant.csv.gz`` one row per
communication step. :meth:`RunSchema.step_columns` and :attr:`RunSchema.plant_columns` fix their
columns and order; :func:`check_steps` and :func:`check_plant` refuse a table
that is damaged (a text cell in a numeric column, a cut last row, steps out of
order, two runs mixed) with one line naming the table, column and row, so that
metrics, plots and validation never summarise a broken run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from controller.decision import TIE_BREAK
from controller.registry import registry
from microgrid import paper
from plant.parameters import ROLE_PLANT


@dataclass(frozen=True)
class RunSchema:
    """The columns of one topology's run tables (microgrid.Topology). Every
    per-unit column is ``<symbol>_<unit>``, as the FMU's variables: per unit n
    p_n, pm_n, mu_n, E_n, lim_n, u_ref_n, chi_ref_n recorded, u_n, chi_n (and
    delta_n for an FC) applied; per battery its state of charge x_n and lim_soc_n."""

    units: tuple[str, ...]          # every grid-forming unit, in the topology's order
    switched: tuple[str, ...]       # the units with an on/off bit (FCs)
    storage: tuple[str, ...]        # the units with a state of charge (batteries)
    soc: tuple[str, ...]            # their state-of-charge columns
    soc_flags: tuple[str, ...]
    # every other role's state a controller is given, measured from the plant
    # (microgrid.roles.State): (steps.csv column, plant output, solve keyword, unit,
    # scale from the output to the state), in the roles' order
    states: tuple[tuple[str, str, str, str, float], ...] = ()
    # the roles' own plant outputs (plant.parameters.ROLE_PLANT), Real and Boolean
    role_record: tuple[str, ...] = ()
    role_flags: tuple[str, ...] = ()

    @classmethod
    def of(cls, topology) -> RunSchema:
        fcs = tuple(u.name for u in topology.switched)
        bats = tuple(u.name for u in topology.storage)
        states, record, flags = [], [], []
        for r in topology.roles:
            st = r.state
            if st.source is not None and r.name != "storage":   # the SoC: soc, measured
                states += [(f"{st.column}_{u.name}", f"{st.source}_{u.name}", st.keyword,
                            u.name, st.scale) for u in topology.having(r)]
            for symbol, _, type_, _ in ROLE_PLANT[r.name].outputs:
                names = [f"{symbol}_{u.name}" for u in topology.having(r)]
                (flags if type_ == "Boolean" else record).extend(names)
        return cls(tuple(u.name for u in topology.units), fcs, bats,
                   tuple(f"x_{b}" for b in bats),
                   tuple(f"lim_soc_{b}" for b in bats), tuple(states), tuple(record),
                   tuple(flags))

    @property
    def ramped(self) -> tuple[str, ...]:
        """The inputs the FMU ramps over ``[plant] T_ramp`` after an update: every
        unit's setpoint, the PV limit, every unit's gain."""
        u = self.units
        return (*(f"u_{n}" for n in u), "u_PV", *(f"chi_{n}" for n in u))

    @property
    def references(self) -> tuple[str, ...]:
        """The FMU's outputs of the references in use, ``u_ref_<n>``, ``u_ref_PV``,
        ``chi_ref_<n>``, in the order of :attr:`ramped` (what the units' droop laws
        follow at each instant)."""
        return tuple(reference(n) for n in self.ramped)

    @property
    def record(self) -> tuple[str, ...]:
        """Plant outputs recorded after every communication step (Real)."""
        u = self.units
        return (*(f"p_{n}" for n in u), "p_PV", *(f"pm_{n}" for n in u), "mu",
                *(f"mu_{n}" for n in u), *self.soc, *(f"E_{n}" for n in u), "E_PV", "E_L",
                "E_shed", "E_curt", "p_shed", "p_curt", *self.references, *self.role_record)

    @property
    def flags(self) -> tuple[str, ...]:
        """Plant flags recorded after every communication step (Boolean)."""
        return (*(f"lim_{n}" for n in self.units), *self.soc_flags, "shedding",
                *self.role_flags)

    @property
    def applied(self) -> tuple[str, ...]:
        """The MPC decision applied to the plant over one interval (Decision.inputs())."""
        u = self.units
        return (*(f"u_{n}" for n in u), "u_PV", *(f"delta_{n}" for n in self.switched),
                *(f"chi_{n}" for n in u))

    @property
    def plant_columns(self) -> tuple[str, ...]:
        return ("t", "k", "w_PV", "w_L", *self.record, *self.applied, *self.flags)

    @property
    def measured(self) -> tuple[str, ...]:
        """steps.csv: the state of charge each MPC step started from, per battery."""
        return tuple(f"x_measured_{b}" for b in self.storage)

    @property
    def previous(self) -> tuple[str, ...]:
        """steps.csv: the FCs' on/off bits of the step before, per FC."""
        return tuple(f"delta_prev_{f}" for f in self.switched)

    @property
    def predicted(self) -> tuple[str, ...]:
        """steps.csv: the first step's prediction of each case, ``pred_<signal>_<case>``
        (a case, like a horizon step, is appended to the whole signal)."""
        return tuple(f"pred_{n}_{s}" for s in ("high", "low") for n in (
            *(f"p_{u}" for u in self.units), "p_PV", "mu", *self.soc))

    def step_columns(self, J: int) -> tuple[str, ...]:
        """Columns of ``steps.csv`` for horizon J, in the order they are written."""
        bounds = tuple(f"{key}_{j}" for key in BOUND_KEYS for j in range(J))
        head = ("k", "time_h", *self.measured, *self.previous,
                *(c for c, *_ in self.states), *self.applied, "objective",
                "gap", "solve_time", "path", "tie_break", "status", "relaxation", "w_PV_real",
                "w_L_real")
        return (*head, *bounds, *self.predicted, "message")


def reference(name: str) -> str:
    """The FMU output of the reference in use of the input ``name`` (``u_F`` ->
    ``u_ref_F``, ``chi_B1`` -> ``chi_ref_B1``, ``u_PV`` -> ``u_ref_PV``)."""
    symbol, unit = name.split("_", 1)
    return f"{symbol}_ref_{unit}"


BOUND_KEYS = ("w_PV_low", "w_PV_high", "w_L_low", "w_L_high")


def paths() -> tuple[str, ...]:
    """How a step's inputs may have come about (controller.decision.Decision.path): every
    registered controller's paths (controller.registry), each once."""
    return registry().paths


def decided() -> tuple[str, ...]:
    """The paths of a step decided as its controller intends (no fallback, no limit
    hit)."""
    return registry().decided


def _paper() -> RunSchema:
    return RunSchema.of(paper())


PAPER = _paper()
# the paper's topology's columns (a larger microgrid's: RunSchema.of(topology))
# step columns that are text, and numeric ones that may be empty (no plan, no gap)
STEP_TEXT = ("path", "tie_break", "status", "message")


class TableError(ValueError):
    """A run table is damaged; the message names the table, column and row."""


def _numeric(df: pd.DataFrame, name: str, columns, may_be_empty=()) -> None:
    for c in columns:
        col = df[c]
        if not pd.api.types.is_numeric_dtype(col):
            bad = pd.to_numeric(col, errors="coerce").isna() & col.notna()
            row = int(np.argmax(bad.to_numpy())) if bad.any() else 0
            raise TableError(f"{name} is damaged: column {c!r} has the non-numeric value "
                             f"{col.iloc[row]!r} in data row {row + 1}")
        if c not in may_be_empty and col.isna().any():
            row = int(np.argmax(col.isna().to_numpy()))
            raise TableError(f"{name} is damaged: column {c!r} is empty in data row {row + 1}"
                             " (a cut or half-written row?)")


def _columns(df: pd.DataFrame, name: str, expected) -> None:
    if tuple(df.columns) != tuple(expected):
        missing = [c for c in expected if c not in df.columns]
        extra = [c for c in df.columns if c not in expected]
        what = (f"lacks {', '.join(missing[:5])}" if missing else
                f"has unexpected {', '.join(map(str, extra[:5]))}" if extra else
                "has its columns out of order")
        raise TableError(f"{name} is damaged or not a droopmpc table: it {what}")


def check_steps(df: pd.DataFrame, J: int, name: str = "steps.csv", *,
                schema: RunSchema) -> pd.DataFrame:
    """Check a read ``steps.csv``: columns, numeric cells, k = 0, 1, ... in order."""
    cols = schema.step_columns(J)
    _columns(df, name, cols)
    _numeric(df, name, [c for c in cols if c not in STEP_TEXT],
             ("objective", "gap", *schema.predicted))
    k = df["k"].to_numpy()
    if len(k) and not np.array_equal(k, np.arange(len(k))):
        row = int(np.argmax(k != np.arange(len(k))))
        raise TableError(f"{name} is damaged or mixes runs: data row {row + 1} has k = "
                         f"{k[row]:g}, expected {row}")
    for col, allowed in (("path", paths()), ("tie_break", TIE_BREAK)):
        bad = ~df[col].isin(allowed)
        if bad.any():
            row = int(np.argmax(bad.to_numpy()))
            raise TableError(f"{name} is damaged: {col} {df[col].iloc[row]!r} in data row "
                             f"{row + 1} is not one of {', '.join(allowed)}")
    return df


def check_plant(df: pd.DataFrame, n_steps: int, name: str = "plant.csv.gz", *,
                schema: RunSchema) -> pd.DataFrame:
    """Check a read ``plant.csv.gz``: columns, numeric cells, time strictly increasing,
    and intervals k = 0 .. n_steps-1 each present, in order."""
    _columns(df, name, schema.plant_columns)
    _numeric(df, name, schema.plant_columns)
    t, k = df["t"].to_numpy(), df["k"].to_numpy()
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        row = int(np.argmax(np.diff(t) <= 0)) + 1
        raise TableError(f"{name} is damaged or mixes runs: time does not increase at data "
                         f"row {row + 1} (t = {t[row]:g} s)")
    ks = np.unique(k)
    if len(k) and (np.any(np.diff(k) < 0) or not np.array_equal(ks, np.arange(n_steps))):
        raise TableError(f"{name} does not match steps.csv: it holds intervals "
                         f"{ks.min():g}..{ks.max():g} ({len(ks)}), steps.csv {n_steps}")
    return df


def interval_hours(plant: pd.DataFrame) -> float:
    """The MPC interval dT (h) of a run: the first interval starts at t = 0 and its
    communication grid ends exactly on the interval."""
    return float(plant.loc[plant["k"] == plant["k"].min(), "t"].max()) / 3600.0
