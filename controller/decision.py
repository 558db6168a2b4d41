"""What a controller returns at each step: the first-step inputs and their record.

Every controller (:class:`controller.registry.Controller`) returns a
:class:`Decision`; the closed loop applies :meth:`Decision.inputs` to the plant,
writes the rest to the step's row of ``steps.csv`` and keeps it in checkpoints
as named arrays.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields

import numpy as np

# what the tie-break stage did at a step: its plan applied; attempted and not
# applied (the optimum's plan is applied, the step's record says so); or not
# attempted (off in the settings, or no nominal optimum to break ties of)
TIE_BREAK = ("applied", "failed", "off")


@dataclass
class Decision:
    """First-step inputs v(k) and everything needed to audit them.

    Per unit, by the unit's name (microgrid.Topology): ``u`` the setpoints of the
    grid-forming units (0 for an FC that is off), ``delta`` the FCs' on/off bits,
    ``chi`` the droop gains (0 for an FC that is off, as the paper reports it)."""

    u: dict[str, float]
    u_PV: float
    delta: dict[str, int]
    chi: dict[str, float]
    objective: float
    status: str           # backend status of the solve that produced the plan
    gap: float
    solve_time: float     # wall time of solve() (all attempts)
    path: str             # optimal | time_limit | work_limit | soft | shifted | heuristic
    relaxation: dict[str, float] = field(default_factory=dict)
    message: str = ""
    tie_break: str = "off"  # applied | failed | off (TIE_BREAK)
    trajectories: dict[str, np.ndarray] = field(default_factory=dict)

    def inputs(self) -> dict[str, float]:
        """The plant inputs this decision sets, by their plant names (u_F, u_B, u_PV,
        delta_F, chi_F, chi_B for the paper's topology)."""
        return {**{f"u_{n}": v for n, v in self.u.items()}, "u_PV": self.u_PV,
                **{f"delta_{n}": v for n, v in self.delta.items()},
                **{f"chi_{n}": v for n, v in self.chi.items()}}

    # a decision as named arrays, for checkpoints: no pickled object, so a checkpoint
    # is read by any version that knows these names, and refused cleanly otherwise.
    # The fields come from the dataclass itself, so a new field is never left out
    @classmethod
    def _fields(cls) -> tuple[list[str], list[str]]:
        """(scalar fields, mapping fields): the dict-typed ones are mappings."""
        names = [(f.name, str(f.type).startswith("dict")) for f in fields(cls)]
        return [n for n, m in names if not m], [n for n, m in names if m]

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """Every field as a numpy array named ``<prefix><field>`` (``<prefix><field>.
        <key>`` for the per-unit maps and the trajectories); exact (float64, int64,
        str), so :meth:`from_arrays` gives the same decision to the last bit."""
        scalars, maps = self._fields()
        out = {f"{prefix}{f}": np.asarray(getattr(self, f)) for f in scalars}
        for f in maps:
            out.update({f"{prefix}{f}.{k}": np.asarray(v) for k, v in getattr(self, f).items()})
        return out

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], prefix: str = "") -> Decision:
        def scalar(v: np.ndarray):
            return v.item() if v.dtype.kind != "U" else str(v)

        scalars, maps = cls._fields()
        kw = {f: scalar(arrays[f"{prefix}{f}"]) for f in scalars}
        for f in maps:
            head = f"{prefix}{f}."
            kw[f] = {k[len(head):]: (np.array(v) if f == "trajectories" else scalar(v))
                     for k, v in arrays.items() if k.startswith(head)}
        return cls(**kw)
