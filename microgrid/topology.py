"""The microgrid's one description: its grid-forming units.

The paper's microgrid has one fuel cell (FC) and one battery, both grid-forming
and droop-controlled, beside one curtailable PV unit and the load. A
:class:`Topology` lists any number of units (at least one that stores energy, so
that a grid-forming unit stays connected while every FC is off), each one
record of :mod:`microgrid.units` with its own limits, costs and plant data; the
PV unit (aggregated) and the load stay one each. :func:`paper` is its default
value: the units ``F`` and ``B`` of Table II.

The MPC, the plant generator, the run tables, the metrics, the validation and
the studies all take a Topology; none has a code path of its own for the
paper's two units. A unit's signals are named after it, ``<symbol>_<name>``
(``u_F1``, ``chi_B``, ``delta_F2``, ``x_B1``, ``x_measured_B``), so names are
short identifiers (a letter, then letters and digits) and ``PV`` and ``L`` are
taken.

The configuration's form, one table per unit (the MPC's keys required, the
plant's ``tau``, ``X``, ``V`` and an FC's ``delta_0`` optional)::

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
    X = 0.15           # pu, the plant's coupling reactance (default 0.1)

Without unit tables the microgrid is :func:`paper`, and the paper's names of its
units' values (``p_F_max``, ``x_0``, ``c_B`` in ``[microgrid]``, ``tau_F``,
``X_B`` in ``[plant]``; :data:`PAPER_KEYS`) are accepted as shorthand for them.
:func:`paper` translates them once, when the file is read.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from .checks import ParameterError
from .roles import ROLES, STORAGE, SWITCHED, Role
from .units import KINDS, PLANT_FIELDS, Battery, FuelCell, Unit, required

# the paper's names of its two units' values: (unit, field) of each
PAPER_KEYS: dict[str, dict[str, tuple[str, str]]] = {
    "microgrid": {"p_F_min": ("F", "p_min"), "p_F_max": ("F", "p_max"),
                  "c_Fru": ("F", "c_Fru"), "c_Fru_lin": ("F", "c_Fru_lin"),
                  "c_Fsw": ("F", "c_Fsw"), "delta_F_0": ("F", "delta_0"),
                  "p_B_min": ("B", "p_min"), "p_B_max": ("B", "p_max"),
                  "x_min": ("B", "x_min"), "x_max": ("B", "x_max"), "x_0": ("B", "x_0"),
                  "c_B": ("B", "c_B")},
    "plant": {"tau_F": ("F", "tau"), "X_F": ("F", "X"), "V_F": ("F", "V"),
              "tau_B": ("B", "tau"), "X_B": ("B", "X"), "V_B": ("B", "V")},
}


@dataclass(frozen=True)
class Topology:
    """The grid-forming units of one microgrid.

    Their order is the units' order everywhere (decision variables, plant inputs,
    tables): the switched units (FCs) first, then the storage units (batteries),
    each group in the order given. Construct with :func:`paper`,
    :meth:`from_tables` or directly from unit records."""

    units: tuple[Unit, ...]

    def __post_init__(self) -> None:
        units = tuple(self.units)
        for u in units:
            if not isinstance(u, tuple(KINDS.values())):
                raise ParameterError(f"{u!r} is not a unit record (one of "
                                     f"{', '.join(k.__name__ for k in KINDS.values())})")
        object.__setattr__(self, "units", tuple(u for u in units if u.switched)
                           + tuple(u for u in units if not u.switched))
        if not self.switched or not self.storage:
            raise ParameterError(
                f"the microgrid has {len(self.switched)} switched unit(s) (FCs, diesel "
                f"sets) and {len(self.storage)} batter(y/ies): it needs at least one of "
                "each (a battery keeps a grid-forming unit connected while every switched "
                "unit is off)")
        seen: set[str] = set()
        for u in self.units:
            if u.name in seen:
                raise ParameterError(f"unit name = {u.name!r} is used twice; names must "
                                     "be unique")
            seen.add(u.name)

    def having(self, role: Role) -> tuple[Unit, ...]:
        """The units that have ``role`` (:mod:`microgrid.roles`), in order."""
        return tuple(u for u in self.units if u.has(role))

    @property
    def roles(self) -> tuple[Role, ...]:
        """The roles some unit of this microgrid has, in :data:`microgrid.roles.ROLES`
        order."""
        return tuple(r for r in ROLES if self.having(r))

    @property
    def switched(self) -> tuple[Unit, ...]:
        """The units with an on/off bit delta_<name> (FCs, diesel sets), in order."""
        return self.having(SWITCHED)

    @property
    def storage(self) -> tuple[Unit, ...]:
        """The units with a state of charge x_<name> (the batteries), in order."""
        return self.having(STORAGE)

    def initial(self, role: Role) -> dict[str, Any]:
        """The role's state before the first step (its ``State.initial`` field) by
        name of the units that have it."""
        return {u.name: getattr(u, role.state.initial) for u in self.having(role)}

    @property
    def sharing_order(self) -> tuple[Unit, ...]:
        """The units in the order the MPC's sharing rows run over them: the ones that
        are always connected (the storage units) first, then the switched ones, so
        that the first is always connected (the common frequency is read off it)."""
        return tuple(u for u in self.units if not u.switched) + self.switched

    def unit(self, name: str) -> Unit:
        for u in self.units:
            if u.name == name:
                return u
        raise KeyError(name)

    @classmethod
    def from_tables(cls, tables: Sequence[Mapping[str, Any]],
                    where: str = "[[microgrid.unit]]") -> Topology:
        """The topology of a configuration's ``[[microgrid.unit]]`` tables (module
        docstring). The MPC's keys are required; unknown keys are refused."""
        if not isinstance(tables, Sequence) or isinstance(tables, str | bytes):
            raise ParameterError(f"{where} must be a list of tables, one per unit")
        units = []
        for n, t in enumerate(tables):
            if not isinstance(t, Mapping):
                raise ParameterError(f"{where} entry {n + 1} must be a table")
            name = t.get("name", f"#{n + 1}")
            kind = t.get("kind")
            if kind not in KINDS:
                raise ParameterError(f"{where} unit {name}: kind = {kind!r} must be one of "
                                     f"{', '.join(repr(k) for k in KINDS)}")
            record = KINDS[kind]
            allowed = [f.name for f in fields(record)]
            unknown = sorted(set(t) - set(allowed) - {"kind"})
            if unknown:
                raise ParameterError(f"{where} unit {name}: unknown key(s) "
                                     f"{', '.join(unknown)}; allowed for kind = {kind!r}: "
                                     f"{', '.join(allowed)}")
            missing = [k for k in required(record) if k not in t]
            if missing:
                raise ParameterError(f"{where} unit {name}: missing key(s) "
                                     f"{', '.join(missing)} (kind = {kind!r} needs "
                                     f"{', '.join(required(record))})")
            units.append(record(**{k: v for k, v in t.items() if k != "kind"}))
        return cls(tuple(units))

    def to_tables(self) -> list[dict[str, Any]]:
        """The ``[[microgrid.unit]]`` tables of this topology, every field written
        out (:meth:`from_tables`'s inverse)."""
        # the record's own fields first, then the plant's (GridForming)
        return [{"name": u.name, "kind": u.kind,
                 **{k: v for k, v in asdict(u).items() if k not in ("name", *PLANT_FIELDS)},
                 **{k: getattr(u, k) for k in PLANT_FIELDS}} for u in self.units]

    def digest(self) -> str:
        """SHA-256 of the topology's tables: what a build or a result is keyed by."""
        text = json.dumps(self.to_tables(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def x0(self) -> dict[str, float]:
        """Initial states of charge by storage unit name."""
        return self.initial(STORAGE)

    def delta0(self) -> dict[str, int]:
        """On/off bits before the first step by switched unit name."""
        return self.initial(SWITCHED)

    def per_unit(self, field: str, value: Any, units: Sequence[Unit]) -> list[Any]:
        """``value`` for each of ``units`` (e.g. :attr:`storage`), in order: one
        number where there is one such unit, or a mapping by unit name."""
        names = [u.name for u in units]
        if isinstance(value, Mapping):
            if sorted(value) != sorted(names):
                raise ParameterError(f"{field} must give a value for each of "
                                     f"{', '.join(names)}, got {', '.join(map(str, value))}")
            return [value[n] for n in names]
        if len(units) == 1:
            return [value]
        raise ParameterError(f"{field} must be a mapping by unit name ({', '.join(names)}): "
                             f"the microgrid has {len(units)} such units")


def paper(shorthand: Mapping[str, Mapping[str, Any]] | None = None) -> Topology:
    """The paper's microgrid (Table II): one FC ``F`` and one battery ``B``, with
    the plant's defaults. ``shorthand``: values by section and paper name
    (``{"microgrid": {"p_F_max": 3.0}, "plant": {"X_B": 0.2}}``, :data:`PAPER_KEYS`),
    each replacing its unit's field; a bad one is refused naming its key."""
    units = {"F": FuelCell("F", p_min=0.2, p_max=2.0, c_Fru=0.13, c_Fru_lin=1.56, c_Fsw=0.9),
             "B": Battery("B", p_min=-1.0, p_max=1.0, x_min=0.2, x_max=3.0, x_0=0.3,
                          c_B=0.1)}
    changes: dict[str, dict[str, Any]] = {"F": {}, "B": {}}
    given: dict[str, str] = {}
    for section, values in (shorthand or {}).items():
        keys = PAPER_KEYS[section]
        for key, value in values.items():
            name, field = keys[key]
            changes[name][field] = value
            given[f"{name}.{field}"] = f"[{section}] {key}"
    for name, kw in changes.items():
        try:
            units[name] = replace(units[name], **kw)
        except ParameterError as exc:
            keys = ", ".join(f"{given[f'{name}.{f}']} = {v!r}" for f, v in kw.items())
            raise ParameterError(f"{keys}: {exc}") from None
    return Topology((units["F"], units["B"]))
