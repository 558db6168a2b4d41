"""The roles a grid-forming unit can have, each declared once.

A role is what a unit does beyond injecting droop-controlled power: it may be
switched on and off, it may store energy, it may have to stay on for a minimum
time once started. A unit record lists its roles (:attr:`FuelCell.roles
<microgrid.units.FuelCell>`); everything that depends on a role, in every layer,
loops over the declarations below and asks a unit whether it has one
(:meth:`Topology.having <microgrid.topology.Topology.having>`), never which kind
it is. A role declares here:

- its ``state``: the keyword under which a controller is given the role's
  measured state at every step (``x0``, ``delta_prev``, ``on_time``), its unit,
  its range and where the closed loop takes it from (a plant output, or the
  decision of the step before);
- the roles it needs (a minimum up time needs an on/off bit).

What a role adds to the controller's problems (its parameters and rows) is stated
in :mod:`controller.roles`, what it adds to the plant (FMU parameters, outputs and
its behaviour in ``model.c``) in :mod:`plant.parameters` and the generated
``config.h``, what the metrics count of it in :mod:`cosim.analyses.metrics`; each
of those is a table keyed by the role's name, which the builders loop over.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class State:
    """The state a role gives a controller at every step.

    ``keyword`` is its argument of ``Controller.solve`` (a mapping by unit name);
    ``column`` the run table's column of it (``<column>_<unit>``); ``source`` the
    plant output it is measured from (``<source>_<unit>``, times ``scale``), or
    ``None`` where the closed loop keeps it itself (an on/off bit: the decision of
    the step before); ``initial`` the unit record's field that holds it before the
    first step; ``integer`` for a bit."""

    keyword: str
    column: str
    unit: str
    lo: float
    hi: float | None
    meaning: str
    initial: str
    source: str | None = None
    scale: float = 1.0
    integer: bool = False


@dataclass(frozen=True)
class Role:
    """One role: its name (the key of every layer's table of roles), the state a
    controller is given of each unit that has it, and the roles it needs."""

    name: str
    summary: str
    state: State
    needs: tuple[str, ...] = ()


SWITCHED = Role(
    "switched", "an on/off bit delta_<name>: the unit is disconnected (power 0) or "
    "on in [p_min, p_max] (5)",
    State("delta_prev", "delta_prev", "-", 0, 1, "on/off bit of the step before",
          "delta_0", integer=True))
STORAGE = Role(
    "storage", "a state of charge x_<name>: always connected, its power in [p_min, "
    "p_max] with p_min < 0 (charging), its energy in [x_min, x_max] (3), (4)",
    State("x0", "x_measured", "pu h", 0, None, "measured state of charge",
          "x_0", source="x"))
UP_TIME = Role(
    "up_time", "a minimum up time: once switched on, the unit stays on for at least "
    "up_time hours (a diesel set's minimum run time)",
    State("on_time", "on_time_measured", "h", 0, None, "time on since it was last "
          "switched on (0 while off)", "on_time_0", source="t_on", scale=1 / 3600),
    needs=("switched",))

# every role, in the order their parameters enter a controller's problem
ROLES: tuple[Role, ...] = (STORAGE, SWITCHED, UP_TIME)


def role(name: str) -> Role:
    for r in ROLES:
        if r.name == name:
            return r
    raise KeyError(name)
