"""The plant's C models, one declaration each: what a folder under ``fmu/`` is.

A model is a folder ``fmu/<folder>/`` holding ``model.c`` (its equations, written
once for any number of units), ``config.parts.in`` (its parts of the generated
``config.h``: states, extra outputs, constants), ``readme.md`` (its equations in
words) and the generated ``config.h`` and ``modelDescription.xml`` for the
paper's microgrid. The generic FMI layer and the solvers in ``fmu/src`` and
``fmu/include`` are shared. The generator (:mod:`plant.generate`), the
builder (:mod:`plant.build`) and the zoom read the declarations below and
nothing else. A new model is a folder and one more :class:`Model` in
:data:`MODELS`.
"""

from __future__ import annotations

from dataclasses import dataclass

from .parameters import DetailedDynamics, PlantDynamics


@dataclass(frozen=True)
class Output:
    """An output a model adds to the phasor plant's: ``<symbol>_<unit>`` for every
    unit if ``per_unit``, else ``<symbol>`` (its C field is ``symbol`` itself)."""

    symbol: str
    unit: str
    description: str
    per_unit: bool = False


@dataclass(frozen=True)
class Model:
    """One C model of the plant.

    ``name`` is the word users and tables use (the zoom's columns
    ``<measure>_<name>``); ``folder`` is its source folder in ``fmu/`` and the
    modelIdentifier of the paper's microgrid; ``solver`` is ``src/<solver>.c``;
    ``dynamics`` is the dataclass of its microgrid-wide parameters
    (:mod:`plant.parameters`). ``states`` is (per unit, per battery, others), the
    size of its state vector. ``summary`` adds to the model description's text,
    ``outputs`` to the phasor plant's outputs (value references from
    ``vr_outputs``), and ``unit_definitions`` to its units. ``tagged``: the
    model's folder enters the digest of a generated microgrid, so that two models
    of one microgrid never share a build. The phasor plant's digests predate a
    second model and name none.
    """

    name: str
    folder: str
    solver: str
    dynamics: type[PlantDynamics]
    states: tuple[int, int, int]
    summary: str = ""
    outputs: tuple[Output, ...] = ()
    vr_outputs: int = 300
    unit_definitions: tuple[str, ...] = ()
    tagged: bool = True

    def n_states(self, units: int, batteries: int) -> int:
        per_unit, per_battery, others = self.states
        return per_unit * units + per_battery * batteries + others


MODELS: tuple[Model, ...] = (
    Model("phasor", "DroopMicrogrid", "solver", PlantDynamics, (5, 1, 5), tagged=False),
    Model("detailed", "DroopMicrogridEMT", "rosenbrock", DetailedDynamics, (16, 1, 14),
          summary="; averaged inverters with LC filters, inner voltage and current loops and "
                  "P-f, Q-V droop, RL lines to the PCC",
          outputs=(
              Output("q", "pu", "reactive power at its terminals (> 0 delivered)", True),
              Output("qm", "pu", "measured (filtered) reactive power, the Q-V droop's input",
                     True),
              Output("v", "pu", "terminal (filter capacitor) voltage magnitude", True),
              Output("i", "pu", "output current magnitude", True),
              Output("V_pcc", "pu", "PCC voltage magnitude"),
              Output("q_PV", "pu", "PV reactive power injected at the PCC"),
              Output("p_load", "pu", "Active power the load draws at the PCC voltage"),
              Output("q_load", "pu", "Reactive power the load draws at the PCC voltage"),
              Output("mu_pll", "rad/s", "Frequency deviation omega_d - omega the PV unit's "
                     "PLL measures"),
              Output("E_load", "pu.h", "Load energy drawn since start"),
              Output("E_loss", "pu.h", "Energy lost in the lines and coupling inductors "
                     "since start"),
              Output("W_net", "pu.h", "Energy stored in the network (line and coupling "
                     "inductors, PCC capacitor)")),
          unit_definitions=('<Unit name="rad/s2"><BaseUnit rad="1" s="-2"/></Unit>',)),
)

# the model a microgrid's FMU is built from unless another is asked for
DEFAULT = MODELS[0]


def _find(key: str, value: str, option: str) -> Model:
    for m in MODELS:
        if getattr(m, key) == value:
            return m
    raise ValueError(f"{option} = {value!r} is not a plant model: "
                     f"{', '.join(getattr(m, key) for m in MODELS)}")


def model(folder: str) -> Model:
    """The model whose source folder is ``folder``; a one-line refusal otherwise."""
    return _find("folder", folder, "model")


def named(name: str) -> Model:
    """The model called ``name`` (``phasor``, ``detailed``)."""
    return _find("name", name, "plant")


def of(dynamics: PlantDynamics) -> Model:
    """The model whose parameters ``dynamics`` are (the most derived class that
    matches: DetailedDynamics is a PlantDynamics)."""
    for m in sorted(MODELS, key=lambda m: -len(m.dynamics.__mro__)):
        if isinstance(dynamics, m.dynamics):
            return m
    raise TypeError(f"{type(dynamics).__name__} are the parameters of no plant model")
