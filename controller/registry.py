"""The controllers a run can have, each declared once by its own module.

A controller is one module that defines ``CONTROLLER``, a :class:`ControllerType`:
how to build it, the configurations it offers (each a name a run is started with,
its gain mode, the forecast it plans with, its colour in figures), the decision
paths its steps may record, and, if it has settings, its TOML section with every
key's unit, range and meaning. The configuration, the closed loop, the run tables'
schema, the configuration reference, the figures and the CLI all read this
registry; none of them names a controller.

Where the registry looks:

- every module of the :mod:`controller` package that defines ``CONTROLLER``;
- every entry point of the group ``droopmpc.controllers`` (a user's package:
  ``[project.entry-points."droopmpc.controllers"] mine = "mypkg.mine:CONTROLLER"``),
  whose object is a :class:`ControllerType`.

Controller types are ordered by name, the package's own before entry points', so
the sections of a written configuration and the paths of a summary come in the
same order on every machine.

What a controller is given and returns each step is :class:`Controller`.
"""

from __future__ import annotations

import importlib
import pkgutil
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from functools import cache
from importlib.metadata import entry_points
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from microgrid.roles import ROLES

from .parameters import MicrogridParameters, SolverSettings

if TYPE_CHECKING:
    from microgrid import Topology

    from .decision import Decision

ENTRY_POINTS = "droopmpc.controllers"
GAIN_MODES = ("adaptive", "fixed")
# what a configuration plans with (sitedata.forecast.Forecaster): the forecast
# intervals of eq. (21), the scenarios' median as both bounds, the realised values
# (perfect foresight), or the first n_scenarios of the forecaster's draws
FORECASTS = ("interval", "median", "prescient", "scenarios")
NAME = re.compile(r"^[a-z][a-z0-9_]{0,31}$")
COLOUR = re.compile(r"^#[0-9a-fA-F]{6}$")


class RegistryError(ValueError):
    """A controller declaration or a requested name that cannot be used; the message
    names the declaration (or the entry point) and what is wrong."""


@runtime_checkable
class Controller(Protocol):
    """What the closed loop asks of a controller at every MPC step k.

    ``solve`` is given, as keyword arguments, the state of every unit role the
    microgrid has (:mod:`microgrid.roles`, each a map by unit name): the batteries'
    measured states of charge ``x0`` (pu h), the switched units' on/off bits of the
    step before ``delta_prev`` and, with a diesel set, its time on ``on_time`` (h);
    and the forecast of its configuration: ``w_PV_low``, ``w_PV_high``, ``w_L_low``,
    ``w_L_high`` (length J, pu) for the bounds forecasts, or ``w_PV`` and ``w_L``
    (n_scenarios x J) for ``scenarios``. It returns a
    :class:`controller.decision.Decision`: the first step's setpoints, on/off bits
    and gains by unit, and what the step's row of ``steps.csv``
    records of how they came about (objective, gap, solve time, path, status,
    the first-step predictions in ``trajectories``).

    ``plan_state`` returns what a checkpoint must keep to continue bit for bit (a
    map of numpy arrays; no pickled objects), ``restore_plan`` takes it back.
    """

    def solve(self, x0: Mapping[str, float], delta_prev: Mapping[str, int],
              **forecast: Any) -> Decision: ...

    def plan_state(self) -> dict[str, Any]: ...

    def restore_plan(self, state: Mapping[str, Any]) -> None: ...


@dataclass(frozen=True)
class Configuration:
    """A name a run is started with (``droopmpc run --gains NAME``, ``[campaign]
    configurations``): a controller, its gain mode, the forecast it plans with and
    its colour in the campaign figures."""

    name: str
    gains: str                 # the gain mode: adaptive | fixed (GAIN_MODES)
    forecast: str              # interval | median | prescient | scenarios (FORECASTS)
    colour: str                # "#rrggbb"
    summary: str               # a few words for the CLI's help
    controller: str = ""       # its ControllerType's name (filled in on registration)


@dataclass(frozen=True)
class Section:
    """A controller's own TOML section: its name, the frozen settings dataclass
    (every field with a default, checked in ``__post_init__``) and each key's
    (unit, range, meaning) for the configuration reference."""

    name: str
    settings: type
    keys: Mapping[str, tuple[str, str, str]]


@dataclass(frozen=True)
class Context:
    """What a controller is built from: the configuration it runs as, the
    microgrid (its microgrid-wide values and its units), the solver settings
    and its own section's settings (None without a section)."""

    configuration: Configuration
    microgrid: MicrogridParameters
    topology: Topology
    solver: SolverSettings
    settings: Any = None


@dataclass(frozen=True)
class ControllerType:
    """A controller, declared once (module docstring).

    ``build(context)`` returns the :class:`Controller` of one run. ``paths`` are
    the values its decisions' ``path`` may take; ``decided`` those that mean the
    step was decided as the controller intends (any other counts as a fallback).
    ``check(settings, sections)``, if given, refuses settings that do not fit the
    rest of the configuration (``sections`` maps a section's name to its settings,
    ``microgrid`` and ``forecast`` among them) by raising ValueError with one line;
    ``scenarios(settings)`` is how many forecast draws a ``scenarios``
    configuration plans with. ``roles`` are the unit roles (:mod:`microgrid.roles`)
    it plans for: its ``solve`` is given each one's state, and a microgrid with a
    unit of another role is refused before a run starts (:meth:`refuses`)."""

    name: str
    build: Callable[[Context], Controller]
    configurations: tuple[Configuration, ...]
    paths: tuple[str, ...]
    decided: tuple[str, ...]
    section: Section | None = None
    check: Callable[[Any, Mapping[str, Any]], None] | None = None
    scenarios: Callable[[Any], int] | None = None
    roles: tuple[str, ...] = ("storage", "switched")
    origin: str = field(default="", compare=False)  # where it was declared

    def refuses(self, topology: Topology) -> str | None:
        """Why this controller cannot run the microgrid (one line), or None."""
        for r in topology.roles:
            if r.name not in self.roles:
                units = ", ".join(u.name for u in topology.having(r))
                return (f"controller {self.name!r} does not plan for units with the role "
                        f"{r.name} ({units}); it plans for {', '.join(self.roles)}")
        return None

    def validate(self) -> None:
        """Refuse a declaration the rest of droopmpc could not use, in one line."""
        where = f"controller {self.name!r}" + (f" ({self.origin})" if self.origin else "")
        if not isinstance(self.name, str) or not NAME.match(self.name):
            raise RegistryError(f"{where}: its name must be 1-32 lower-case letters, digits "
                                "or _, starting with a letter")
        unknown = [r for r in self.roles if r not in {x.name for x in ROLES}]
        if unknown:
            raise RegistryError(f"{where}: roles {', '.join(map(repr, unknown))} are not "
                                f"unit roles ({', '.join(x.name for x in ROLES)})")
        if not callable(self.build):
            raise RegistryError(f"{where}: build must be callable")
        if not self.configurations:
            raise RegistryError(f"{where}: declares no configuration")
        if not self.paths or not set(self.decided) <= set(self.paths):
            raise RegistryError(f"{where}: paths must be non-empty and hold every decided "
                                "path")
        for c in self.configurations:
            if not isinstance(c, Configuration):
                raise RegistryError(f"{where}: {c!r} is not a Configuration")
            if not NAME.match(c.name):
                raise RegistryError(f"{where}: configuration {c.name!r}: a name is 1-32 "
                                    "lower-case letters, digits or _, starting with a letter")
            if c.gains not in GAIN_MODES:
                raise RegistryError(f"{where}: configuration {c.name!r}: gains must be one "
                                    f"of {', '.join(GAIN_MODES)}, got {c.gains!r}")
            if c.forecast not in FORECASTS:
                raise RegistryError(f"{where}: configuration {c.name!r}: forecast must be "
                                    f"one of {', '.join(FORECASTS)}, got {c.forecast!r}")
            if c.forecast == "scenarios" and self.scenarios is None:
                raise RegistryError(f"{where}: configuration {c.name!r} plans with "
                                    "scenarios, so the controller must say how many "
                                    "(scenarios=...)")
            if not COLOUR.match(c.colour):
                raise RegistryError(f"{where}: configuration {c.name!r}: colour must be "
                                    f"\"#rrggbb\", got {c.colour!r}")
        s = self.section
        if s is not None:
            if not NAME.match(s.name):
                raise RegistryError(f"{where}: section {s.name!r}: a name is 1-32 "
                                    "lower-case letters, digits or _")
            try:
                s.settings()
            except Exception as exc:  # a section must exist with every key defaulted
                raise RegistryError(f"{where}: section [{s.name}]: its settings must "
                                    f"build with their defaults ({exc})") from None
            missing = [f.name for f in fields(s.settings) if f.name not in s.keys]
            if missing:
                raise RegistryError(f"{where}: section [{s.name}] gives no unit, range and "
                                    f"meaning for {', '.join(missing)}")

    def bound(self) -> ControllerType:
        """This type with each configuration naming it."""
        return replace(self, configurations=tuple(replace(c, controller=self.name)
                                                  for c in self.configurations))


@dataclass(frozen=True)
class Registry:
    """Every controller type, in order (module docstring), and their configurations
    and sections by name."""

    types: tuple[ControllerType, ...]

    @classmethod
    def of(cls, types) -> Registry:
        """A registry of these declarations, each checked, with no name twice (a
        controller, a configuration or a section)."""
        out: list[ControllerType] = []
        seen: dict[str, dict[str, str]] = {"controller": {}, "configuration": {},
                                           "section": {}}
        for t in types:
            if not isinstance(t, ControllerType):
                raise RegistryError(f"{t!r} is not a controller.registry.ControllerType")
            t.validate()
            t = t.bound()
            names = [("controller", t.name)] + [("configuration", c.name)
                                                for c in t.configurations]
            if t.section is not None:
                names.append(("section", t.section.name))
            for what, name in names:
                if name in seen[what]:
                    raise RegistryError(f"controller {t.name!r} ({t.origin}) declares the "
                                        f"{what} {name!r}, which {seen[what][name]} declares "
                                        "already")
                seen[what][name] = f"controller {t.name!r} ({t.origin})"
            out.append(t)
        return cls(tuple(out))

    @property
    def configurations(self) -> dict[str, Configuration]:
        return {c.name: c for t in self.types for c in t.configurations}

    @property
    def sections(self) -> dict[str, Section]:
        return {t.section.name: t.section for t in self.types if t.section is not None}

    def type_of(self, configuration: str) -> ControllerType:
        """The controller type that declares the configuration (as
        :meth:`configuration`, one line for an unknown name)."""
        name = self.configuration(configuration).controller
        return next(t for t in self.types if t.name == name)

    def configuration(self, name: str) -> Configuration:
        """The configuration ``name``, or one line listing the registered ones."""
        try:
            return self.configurations[name]
        except KeyError:
            raise RegistryError(f"unknown configuration {name!r}; registered: "
                                f"{', '.join(self.configurations)}") from None

    @property
    def paths(self) -> tuple[str, ...]:
        """Every decision path, each once, in the controller types' order."""
        return tuple(dict.fromkeys(p for t in self.types for p in t.paths))

    @property
    def decided(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(p for t in self.types for p in t.decided))


def declared_in(package: str) -> list[ControllerType]:
    """``CONTROLLER`` of every module of ``package``, by controller name."""
    found = []
    for info in pkgutil.iter_modules(importlib.import_module(package).__path__):
        if info.name.startswith("_") or info.ispkg:
            continue
        module = importlib.import_module(f"{package}.{info.name}")
        t = getattr(module, "CONTROLLER", None)
        if t is not None:
            if isinstance(t, ControllerType):
                t = replace(t, origin=module.__name__)
            found.append(t)
    return sorted(found, key=lambda t: getattr(t, "name", ""))


def _plugins() -> list[ControllerType]:
    """The objects of the ``droopmpc.controllers`` entry points, by controller name;
    one that fails to load is refused with one line naming it."""
    found = []
    for ep in sorted(entry_points(group=ENTRY_POINTS), key=lambda e: (e.name, e.value)):
        try:
            t = ep.load()
        except Exception as exc:
            raise RegistryError(f"the {ENTRY_POINTS} entry point {ep.name} = {ep.value!r} "
                                f"failed to load: {type(exc).__name__}: {exc}") from None
        if not isinstance(t, ControllerType):
            raise RegistryError(f"the {ENTRY_POINTS} entry point {ep.name} = {ep.value!r} is "
                                "not a controller.registry.ControllerType")
        found.append(replace(t, origin=f"entry point {ep.name} = {ep.value}"))
    return sorted(found, key=lambda t: t.name)


@cache
def registry() -> Registry:
    """The registry of this process: the package's controllers, then the entry
    points' (read once; a process that installs a package restarts to see it)."""
    return Registry.of(declared_in(__package__) + _plugins())
