"""What each unit role (:mod:`microgrid.roles`) adds to the controller's problems.

Problem 1 and the scenario problem loop over :data:`STATEMENTS`, one
:class:`Statement` per role: the parameters it gives an instance (a measured or
remembered state of each unit that has it), the check of the state a
controller is given, and the rows it adds at each step of a commitment (a run of
on/off bits, common to both cases in Problem 1, a scenario's own beyond the
robust horizon in the scenario problem). The rows the switched and storage
roles have always had ((3), (5), (10)-(13), (15)) are stated where the paper
states them, in :mod:`controller.problem`; a role the paper does not have adds
its rows here.

The minimum up time (``up_time``). A unit started at step s stays on through
step s + n - 1, n = ceil(up_time / dT) steps: for every step j of the horizon and
every i in 1..n-1 with j - i >= 0,

    delta(j) >= delta(j - i) - delta(j - i - 1),  delta(-1) = delta_prev,

and a start before the first step, measured as the time the unit has been on,
``on_time``, fixes delta(j) = 1 for the first ceil((up_time - on_time) / dT)
steps (the parameter ``must_on_<name>``, 1 for those steps and 0 after). Both
are the textbook statement of a minimum up time in unit commitment (Rajan and
Takriti, IBM RC23628, 2005, eq. (2)); the rows are linear and there are at most
J (n - 1) of them per unit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from microgrid import ParameterError, Topology
from microgrid.roles import STORAGE, SWITCHED, UP_TIME, Role

from .parameters import MicrogridParameters

# how far below a whole number of steps a measured on-time still counts as that
# number (the plant's clock and the MPC's steps meet at the same instants, up to
# rounding)
STEP_TOL = 1e-9


@dataclass(frozen=True)
class Statement:
    """A role's part of the controller's problems (module docstring). The
    default is a role with one scalar parameter per unit, its state, and no rows
    of its own."""

    role: Role

    def size(self, P: MicrogridParameters) -> int:
        """How many parameters each unit with the role gives an instance."""
        return 1

    def symbols(self, U, P: MicrogridParameters) -> ca.SX:
        return ca.SX.sym(f"{self.role.state.keyword}_{U.name}", self.size(P))

    def values(self, U, P: MicrogridParameters, state: Mapping[str, Mapping[str, Any]]
               ) -> list[float]:
        """The unit's parameters of an instance, from the checked state of every
        role (:func:`checked_state`)."""
        return [float(state[self.role.state.keyword][U.name])]

    def rows(self, b, U, P: MicrogridParameters, j: int, bits: Sequence[Mapping],
             prev: Mapping, par) -> None:
        """The rows of step j of a commitment whose on/off bits of steps 0..j are
        ``bits`` (one mapping by unit per step), ``prev`` the bits before step 0 and
        ``par`` the unit's parameters."""


@dataclass(frozen=True)
class UpTime(Statement):
    """A minimum up time (module docstring)."""

    def size(self, P: MicrogridParameters) -> int:
        return P.J

    def symbols(self, U, P: MicrogridParameters) -> ca.SX:
        return ca.SX.sym(f"must_on_{U.name}", P.J)

    def values(self, U, P, state) -> list[float]:
        on = int(state[SWITCHED.state.keyword][U.name])
        t_on = float(state[self.role.state.keyword][U.name])
        left = held_steps(U.up_time, t_on, P.dT) if on else 0
        return [1.0 if j < left else 0.0 for j in range(P.J)]

    def rows(self, b, U, P, j, bits, prev, par) -> None:
        n = U.name
        b.ge(bits[j][n] - par[j])                                  # started before step 0
        for i in range(1, min(up_steps(U.up_time, P.dT), j + 1)):
            before = bits[j - i - 1][n] if j - i - 1 >= 0 else prev[n]
            b.ge(bits[j][n] - bits[j - i][n] + before)             # started at step j - i


def up_steps(up_time: float, dT: float) -> int:
    """The steps a unit started at a step boundary stays on: ceil(up_time / dT)."""
    return max(1, math.ceil(up_time / dT - STEP_TOL))


def held_steps(up_time: float, on_time: float, dT: float) -> int:
    """The steps a unit that has been on for ``on_time`` h must stay on from now."""
    return max(0, math.ceil((up_time - on_time) / dT - STEP_TOL))


# every role's statement, in microgrid.roles.ROLES order
STATEMENTS: dict[str, Statement] = {STORAGE.name: Statement(STORAGE),
                                    SWITCHED.name: Statement(SWITCHED),
                                    UP_TIME.name: UpTime(UP_TIME)}


def parameters(T: Topology, P: MicrogridParameters) -> dict[str, dict[str, ca.SX]]:
    """The parameter symbols of every role the microgrid has, by role and unit name,
    in the order they enter the parameter vector."""
    return {r.name: {U.name: STATEMENTS[r.name].symbols(U, P) for U in T.having(r)}
            for r in T.roles}


def parameter_values(T: Topology, P: MicrogridParameters,
                     state: Mapping[str, Mapping[str, Any]]) -> np.ndarray:
    """The roles' part of an instance's parameter vector, in :func:`parameters`'
    order."""
    out: list[float] = []
    for r in T.roles:
        for U in T.having(r):
            out += STATEMENTS[r.name].values(U, P, state)
    return np.array(out, dtype=float)


def commitment_rows(b, T: Topology, P: MicrogridParameters, j: int, bits: Sequence[Mapping],
                    prev: Mapping, par: Mapping[str, Mapping[str, Any]]) -> None:
    """Every role's own rows at step j of a commitment (:meth:`Statement.rows`)."""
    for r in T.roles:
        for U in T.having(r):
            STATEMENTS[r.name].rows(b, U, P, j, bits, prev, par[r.name][U.name])


def checked_state(T: Topology, state: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The state a controller is given (``x0``, ``delta_prev``, ``on_time``: each a
    number where the microgrid has one unit of the role, else a mapping by unit
    name) as mappings by unit name, each value checked against its role's range;
    a bad or missing one raises ParameterError naming it. A keyword no role of the
    microgrid has must be None."""
    out: dict[str, dict[str, Any]] = {}
    keywords = {r.state.keyword for r in T.roles}
    for k, v in state.items():
        if k not in keywords and v is not None:
            raise ParameterError(f"{k} is given, but no unit of this microgrid has a role "
                                 "with that state")
    for r in T.roles:
        s, units = r.state, T.having(r)
        if state.get(s.keyword) is None:
            raise ParameterError(f"{s.keyword} (the {s.meaning} of "
                                 f"{', '.join(U.name for U in units)}) must be given")
        values = T.per_unit(s.keyword, state[s.keyword], units)
        for U, v in zip(units, values, strict=True):
            name = s.keyword if len(units) == 1 else f"{s.keyword}[{U.name}]"
            if s.integer:
                if v not in (0, 1, True, False):
                    raise ParameterError(f"{name} = {v!r} must be 0 or 1")
            elif isinstance(v, bool | np.bool_) or not (
                    isinstance(v, int | float | np.floating) and math.isfinite(v)
                    and v >= s.lo and (s.hi is None or v <= s.hi)):  # True is no SoC
                hi = "" if s.hi is None else f" and <= {s.hi:g}"
                raise ParameterError(f"{name} = {v!r} must be a finite number >= {s.lo:g}"
                                     f"{hi} {s.unit}")
        out[s.keyword] = {U.name: (int(v) if s.integer else float(v))
                          for U, v in zip(units, values, strict=True)}
    return out
