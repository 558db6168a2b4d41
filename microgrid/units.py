"""The grid-forming units: one record per unit, holding everything the MPC and
the plant know of it.

A record type is one kind of unit. Its fields are the unit's data in the units
of Table II of the paper (pu of the 10 kW base, pu h, s): the limits and costs
Problem 1 plans with, and, from :class:`GridForming`, the plant's filter
``tau`` (7b), coupling reactance ``X`` and voltage magnitude ``V``, which
default to the paper's plant. What the
rest of the code needs to know of a kind is declared on its type, never found
by comparing kind names:

- ``roles``: what the unit does, each a declaration of :mod:`microgrid.roles`
  (an FC is switched, a battery stores energy, a diesel set is switched and has
  a minimum up time); ``switched`` and ``stores`` say whether it has the first
  two;
- :meth:`cost`: its stage cost in Problem 1, (15)-(17);
- ``p_lo``, ``spread``: its lowest power and the largest difference of its power
  between two cases, for the big-M bounds of the sharing.

A new kind with existing roles is a new record type here, listed in
:data:`KINDS`. A new role is a declaration in :mod:`microgrid.roles` and its
entries in the controller's, the plant's and the metrics' tables of roles.
"""

from __future__ import annotations

import re
from dataclasses import MISSING, dataclass, field, fields
from typing import Any, ClassVar

from .checks import ParameterError, check_interval, check_number
from .roles import STORAGE, SWITCHED, UP_TIME, Role

NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9]{0,15}")
RESERVED_NAMES = ("PV", "L")
@dataclass(frozen=True, kw_only=True)
class GridForming:
    """What the plant knows of every grid-forming unit, whatever its kind: its
    droop control's measurement filter and its coupling to the point of common
    coupling. Keyword-only, after a record's own fields; the defaults are the
    paper's plant. A new per-unit plant parameter is a field here."""

    tau: float = 0.5  # s, power measurement filter (7b)
    X: float = 0.1    # pu, coupling reactance to the point of common coupling
    V: float = 1.0    # pu, voltage magnitude

    roles: ClassVar[tuple[Role, ...]] = ()
    switched: ClassVar[bool] = False
    stores: ClassVar[bool] = False

    def __init_subclass__(cls, **kw) -> None:
        # read off the roles once, on the class, so that a record type (as
        # cosim.reference reads it) and its records answer alike
        super().__init_subclass__(**kw)
        cls.switched = SWITCHED in cls.roles
        cls.stores = STORAGE in cls.roles
        names = {r.name for r in cls.roles}
        for r in cls.roles:
            missing = set(r.needs) - names
            if missing:
                raise TypeError(f"{cls.__name__}: role {r.name} needs {', '.join(missing)}")

    def has(self, role: Role) -> bool:
        """Whether the unit has the role (:mod:`microgrid.roles`)."""
        return role in self.roles


# the plant's fields of every unit; the rest of a record is the MPC's
PLANT_FIELDS = tuple(f.name for f in fields(GridForming))


@dataclass(frozen=True)
class FuelCell(GridForming):
    """A fuel cell: on/off (5), grid-forming while on, droop-controlled (10)-(11)."""

    name: str
    p_min: float    # pu, power when on, eq. (5a)
    p_max: float
    c_Fru: float    # cost of a step on, eq. (16)
    c_Fru_lin: float  # cost per pu of power, eq. (16)
    c_Fsw: float    # cost of a switch, eq. (15)
    delta_0: int = 1  # on (1) or off (0) before the first MPC step

    kind: ClassVar[str] = "fc"
    label: ClassVar[str] = "FC"
    roles: ClassVar[tuple[Role, ...]] = (SWITCHED,)

    def __post_init__(self) -> None:
        where = _check_unit(self)
        check_number(f"{where} p_min", self.p_min, 0.0, None, lo_open=True)
        check_interval(f"{where} p", self.p_min, self.p_max, allow_equal=False)
        for n in ("c_Fru", "c_Fru_lin", "c_Fsw"):
            check_number(f"{where} {n}", getattr(self, n), 0.0, None)
        check_number(f"{where} delta_0", self.delta_0, 0, 1, integer=True)

    @property
    def p_lo(self) -> float:
        """Lowest power (off)."""
        return 0.0

    @property
    def spread(self) -> float:
        """Largest difference of the unit's power between two cases: it may be off
        in neither, so up to p_max (as the paper's form bounds d_F)."""
        return self.p_max

    def cost(self, p, on, switch):
        """Stage cost (15)-(16): running while on, per pu of power, per switch."""
        return self.c_Fru * on + self.c_Fru_lin * p + self.c_Fsw * switch


@dataclass(frozen=True)
class Battery(GridForming):
    """A battery: always grid-forming and droop-controlled, SoC dynamics (3)."""

    name: str
    p_min: float    # pu, eq. (4a); < 0 is charging
    p_max: float
    x_min: float    # pu h, eq. (3b)
    x_max: float
    x_0: float      # pu h, initial state of charge
    c_B: float      # cost per pu^2, eq. (17)

    kind: ClassVar[str] = "battery"
    label: ClassVar[str] = "Battery"
    roles: ClassVar[tuple[Role, ...]] = (STORAGE,)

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

    def cost(self, p, on, switch):
        """Stage cost (17): quadratic in the power (``on`` and ``switch`` unused)."""
        return self.c_B * p**2


@dataclass(frozen=True)
class Diesel(FuelCell):
    """A diesel set: on/off with the FC's power range and cost form (15)-(16),
    grid-forming and droop-controlled while on, and a minimum up time: once
    started it runs for at least ``up_time`` hours (its own controller keeps it on
    against an earlier stop command, the plant's ``held_<name>``)."""

    up_time: float = field(kw_only=True)           # h, minimum time on once started
    on_time_0: float = field(default=0.0, kw_only=True)  # h on before the first step

    kind: ClassVar[str] = "diesel"
    label: ClassVar[str] = "Diesel"
    roles: ClassVar[tuple[Role, ...]] = (SWITCHED, UP_TIME)

    def __post_init__(self) -> None:
        super().__post_init__()
        where = f"unit {self.name}"
        check_number(f"{where} up_time", self.up_time, 0.0, 24.0, lo_open=True)
        check_number(f"{where} on_time_0", self.on_time_0, 0.0, 1000.0)
        if self.on_time_0 > 0 and self.delta_0 == 0:
            raise ParameterError(f"{where} on_time_0 = {self.on_time_0!r} must be 0 while "
                                 "delta_0 = 0 (the unit is off before the first step)")


Unit = FuelCell | Battery | Diesel
# every kind of unit, by the name a configuration's ``kind`` gives it
KINDS: dict[str, type] = {"fc": FuelCell, "battery": Battery, "diesel": Diesel}


def required(kind: type) -> list[str]:
    """The fields a unit table of this kind must give (the rest have defaults)."""
    return [f.name for f in fields(kind)
            if f.default is MISSING and f.default_factory is MISSING]


def _check_unit(unit) -> str:
    """The unit's name, that every other field is a finite number and the plant's
    are positive; returns the ``unit <name>`` that prefixes its error messages."""
    _check_name(unit.name)
    where = f"unit {unit.name}"
    for f in fields(unit):
        if f.name != "name":
            check_number(f"{where} {f.name}", getattr(unit, f.name))
    for n in PLANT_FIELDS:
        check_number(f"{where} {n}", getattr(unit, n), 0.0, None, lo_open=True)
    return where


def _check_name(name: Any) -> None:
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):
        raise ParameterError(f"unit name = {name!r} must be a letter followed by up to 15 "
                             "letters or digits (it names the unit's signals, e.g. u_F1)")
    if name in RESERVED_NAMES:
        raise ParameterError(f"unit name = {name!r} is taken ({' and '.join(RESERVED_NAMES)} "
                             "name the PV unit and the load)")
