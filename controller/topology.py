"""The microgrid's grid-forming units: any number of fuel cells and batteries.

The paper's microgrid has one fuel cell (FC) and one battery, both grid-forming
and droop-controlled, beside one curtailable PV unit and the load. A
:class:`Topology` lists N_F >= 1 fuel cells and N_B >= 1 batteries, each with its
own limits, costs and droop gain; the PV unit (aggregated) and the load stay one
each. :meth:`Topology.paper` is the paper's topology built from the Table II
values of :class:`~controller.parameters.MicrogridParameters`, with its units
named ``F`` and ``B`` so that every signal keeps its paper name (u_F, chi_B, ...).

A unit's signals are named after it: ``u_<name>``, ``chi_<name>``, ``p_<name>``,
and ``delta_<name>`` for a fuel cell's on/off bit, ``x_<name>`` for a battery's
state of charge. Names are therefore short identifiers (a letter, then letters
and digits) and ``PV`` and ``L`` are taken.

The configuration's form, one table per unit (all limits and costs required, in
the units of Table II)::

    [[microgrid.unit]]
    name = "F1"
    kind = "fc"
    p_min = 0.2
    p_max = 2.0
    c_Fru = 0.13       # cost per step on, eq. (16)
    c_Fru_lin = 1.56   # cost per pu, eq. (16)
    c_Fsw = 0.9        # cost per switch, eq. (15)

    [[microgrid.unit]]
    name = "B1"
    kind = "battery"
    p_min = -1.0
    p_max = 1.0
    x_min = 0.2
    x_max = 3.0
    x_0 = 0.3
    c_B = 0.1          # cost per pu^2, eq. (17)
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

from .parameters import MicrogridParameters, ParameterError, check_interval, check_number

NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9]{0,15}")
RESERVED_NAMES = ("PV", "L")
KINDS = ("fc", "battery")


@dataclass(frozen=True)
class FuelCell:
    """A fuel cell: on/off (5), grid-forming while on, droop-controlled (10)-(11)."""

    name: str
    p_min: float    # pu, power when on, eq. (5a)
    p_max: float
    c_Fru: float    # cost of a step on, eq. (16)
    c_Fru_lin: float  # cost per pu of power, eq. (16)
    c_Fsw: float    # cost of a switch, eq. (15)

    kind = "fc"

    def __post_init__(self) -> None:
        where = _check_unit(self)
        check_number(f"{where} p_min", self.p_min, 0.0, None, lo_open=True)
        check_interval(f"{where} p", self.p_min, self.p_max, allow_equal=False)
        for n in ("c_Fru", "c_Fru_lin", "c_Fsw"):
            check_number(f"{where} {n}", getattr(self, n), 0.0, None)

    @property
    def p_lo(self) -> float:
        """Lowest power (off)."""
        return 0.0

    @property
    def spread(self) -> float:
        """Largest difference of the unit's power between two cases: it may be off
        in neither, so up to p_max (as the paper's form bounds d_F)."""
        return self.p_max


@dataclass(frozen=True)
class Battery:
    """A battery: always grid-forming and droop-controlled, SoC dynamics (3)."""

    name: str
    p_min: float    # pu, eq. (4a); < 0 is charging
    p_max: float
    x_min: float    # pu h, eq. (3b)
    x_max: float
    x_0: float      # pu h, initial state of charge
    c_B: float      # cost per pu^2, eq. (17)

    kind = "battery"

    def __post_init__(self) -> None:
        where = _check_unit(self)
        check_number(f"{where} p_min", self.p_min, None, 0.0, hi_open=True)
        check_number(f"{where} p_max", self.p_max, 0.0, None, lo_open=True)
        check_number(f"{where} x_min", self.x_min, 0.0, None, lo_open=True)
        check_interval(f"{where} x", self.x_min, self.x_max, allow_equal=False)
        check_number(f"{where} x_0", self.x_0, self.x_min, self.x_max)
        check_number(f"{where} c_B", self.c_B, 0.0, None)

    @property
    def p_lo(self) -> float:
        return self.p_min

    @property
    def spread(self) -> float:
        """Largest difference of the unit's power between two cases."""
        return self.p_max - self.p_min


Unit = FuelCell | Battery


def _check_unit(unit) -> str:
    """The unit's name and that every other field is a finite number; returns the
    ``unit <name>`` that prefixes its error messages."""
    _check_name(unit.name)
    where = f"unit {unit.name}"
    for f in fields(unit):
        if f.name != "name":
            check_number(f"{where} {f.name}", getattr(unit, f.name))
    return where


def _check_name(name: Any) -> None:
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):
        raise ParameterError(f"unit name = {name!r} must be a letter followed by up to 15 "
                             "letters or digits (it names the unit's signals, e.g. u_F1)")
    if name in RESERVED_NAMES:
        raise ParameterError(f"unit name = {name!r} is taken ({' and '.join(RESERVED_NAMES)} "
                             "name the PV unit and the load)")


@dataclass(frozen=True)
class Topology:
    """The grid-forming units of one microgrid: fuel cells, then batteries.

    The order is the units' order everywhere (decision variables, plant inputs,
    tables). Construct with :meth:`paper`, :meth:`from_tables` or directly."""

    fuel_cells: tuple[FuelCell, ...]
    batteries: tuple[Battery, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "fuel_cells", tuple(self.fuel_cells))
        object.__setattr__(self, "batteries", tuple(self.batteries))
        if not self.fuel_cells or not self.batteries:
            raise ParameterError(
                f"the microgrid has {len(self.fuel_cells)} fuel cell(s) and "
                f"{len(self.batteries)} batter(y/ies): it needs at least one of each (a "
                "battery keeps a grid-forming unit connected while every FC is off)")
        for u, kind in [(u, FuelCell) for u in self.fuel_cells] + [
                (u, Battery) for u in self.batteries]:
            if not isinstance(u, kind):
                raise ParameterError(f"{u!r} is not a {kind.__name__}")
        seen: set[str] = set()
        for u in self.units:
            if u.name in seen:
                raise ParameterError(f"unit name = {u.name!r} is used twice; names must "
                                     "be unique")
            seen.add(u.name)

    @property
    def units(self) -> tuple[Unit, ...]:
        return self.fuel_cells + self.batteries

    @classmethod
    def paper(cls, params: MicrogridParameters | None = None) -> Topology:
        """One FC ``F`` and one battery ``B`` with the values of Table II."""
        P = params or MicrogridParameters()
        return cls((FuelCell("F", P.p_F_min, P.p_F_max, P.c_Fru, P.c_Fru_lin, P.c_Fsw),),
                   (Battery("B", P.p_B_min, P.p_B_max, P.x_min, P.x_max, P.x_0, P.c_B),))

    @classmethod
    def from_tables(cls, tables: Sequence[Mapping[str, Any]],
                    where: str = "[[microgrid.unit]]") -> Topology:
        """The topology of a configuration's ``[[microgrid.unit]]`` tables (module
        docstring). Every key is required; unknown keys are refused."""
        if not isinstance(tables, Sequence) or isinstance(tables, str | bytes):
            raise ParameterError(f"{where} must be a list of tables, one per unit")
        fcs, bats = [], []
        for n, t in enumerate(tables):
            if not isinstance(t, Mapping):
                raise ParameterError(f"{where} entry {n + 1} must be a table")
            name = t.get("name", f"#{n + 1}")
            kind = t.get("kind")
            if kind not in KINDS:
                raise ParameterError(f"{where} unit {name}: kind = {kind!r} must be one of "
                                     f"{', '.join(repr(k) for k in KINDS)}")
            cls_ = FuelCell if kind == "fc" else Battery
            need = [f.name for f in fields(cls_)]
            unknown = sorted(set(t) - set(need) - {"kind"})
            if unknown:
                raise ParameterError(f"{where} unit {name}: unknown key(s) "
                                     f"{', '.join(unknown)}; allowed for kind = {kind!r}: "
                                     f"{', '.join(need)}")
            missing = [k for k in need if k not in t]
            if missing:
                raise ParameterError(f"{where} unit {name}: missing key(s) "
                                     f"{', '.join(missing)} (kind = {kind!r} needs "
                                     f"{', '.join(need)})")
            unit = cls_(**{k: t[k] for k in need})
            (fcs if kind == "fc" else bats).append(unit)
        return cls(tuple(fcs), tuple(bats))

    def to_tables(self) -> list[dict[str, Any]]:
        """The ``[[microgrid.unit]]`` tables of this topology (:meth:`from_tables`'s
        inverse)."""
        return [{"name": u.name, "kind": u.kind,
                 **{k: v for k, v in asdict(u).items() if k != "name"}} for u in self.units]

    def digest(self) -> str:
        """SHA-256 of the topology's tables: what a build or a result is keyed by."""
        text = json.dumps(self.to_tables(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def x0(self) -> dict[str, float]:
        """Initial states of charge by battery name."""
        return {b.name: b.x_0 for b in self.batteries}

    def per_unit(self, field: str, value: Any, kind: str) -> list[Any]:
        """``value`` for every unit of ``kind`` ("fc" or "battery"), in the units'
        order: one number where there is one such unit, or a mapping by unit name."""
        units = self.fuel_cells if kind == "fc" else self.batteries
        names = [u.name for u in units]
        if isinstance(value, Mapping):
            if sorted(value) != sorted(names):
                raise ParameterError(f"{field} must give a value for each of "
                                     f"{', '.join(names)}, got {', '.join(map(str, value))}")
            return [value[n] for n in names]
        if len(units) == 1:
            return [value]
        raise ParameterError(f"{field} must be a mapping by unit name ({', '.join(names)}): "
                             f"the microgrid has {len(units)} {kind} units")
