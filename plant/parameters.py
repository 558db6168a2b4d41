"""The plant's parameters: declared once, for the generator, the checks and the
reference ODE.

What the FMU knows of each grid-forming unit (limits, energy range, filter
``tau``, reactance ``X``, voltage ``V``) is in the unit's record
(:mod:`microgrid`); what holds for the whole plant is :class:`PlantDynamics`.
Each FMU parameter is declared here once with its unit, the range the FMU
accepts and its description: ``plant/generate.py`` writes the variables, the
C model data and their defaults from these declarations, and
:func:`check_microgrid` refuses a value the FMU would refuse, before any run.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import ClassVar

from microgrid import ParameterError, Topology, check_number

# Constants of model.c that are not parameters, defined here once: the generator
# writes them into config.h and the reference ODE uses them.
PIN_DEPTH = 0.01        # pu past an energy limit over which a held battery's angle is
                        # drawn in to follow its leader's (evaluate() in model.c)
LIMITER_ACTIVE = 1e-9   # limiter states below this magnitude count as inactive (flags)
CHI_START = 0.5         # rad/(s pu), every gain input before the first one is set (the
                        # fixed gain of Table II)


@dataclass(frozen=True)
class Declared:
    """How the FMU declares one parameter: unit, accepted range, description (with
    ``{unit}`` for the unit's label and ``{name}`` for its name, if per unit)."""

    unit: str
    lo: float
    hi: float
    description: str


def _shared(default: float, unit: str, lo: float, hi: float, description: str):
    return field(default=default, metadata={"fmu": Declared(unit, lo, hi, description)})


@dataclass(frozen=True)
class PlantDynamics:
    """The plant's parameters that hold for the whole microgrid (the FMU's start
    values). A new one is a field here and its use in model.c; the generator
    declares it in the FMU."""

    tau_PV: float = _shared(1.0, "s", 1e-3, 100, "PV current-control lag time constant")
    V_0: float = _shared(1.0, "pu", 0.5, 1.5, "PCC voltage magnitude")
    x_band: float = _shared(0.01, "pu.h", 1e-6, 1, "Width of the SoC band over which a "
                            "battery's power limit ramps to zero")
    k_lim: float = _shared(0.5, "1/s", 1e-3, 1000, "Integral gain of the units' power "
                           "limiters (stable iff k_lim tau_i < 1)")
    rtol: float = _shared(1e-8, "1", 1e-14, 1e-2, "Relative tolerance of the internal "
                          "Dormand-Prince 5(4) solver; a tolerance given to "
                          "fmi2SetupExperiment sets it too (same range), unless this "
                          "parameter is set itself")
    atol: float = _shared(1e-10, "1", 1e-16, 1e-2, "Absolute tolerance of the internal "
                          "solver")
    h_max: float = _shared(1.0, "s", 1e-4, 1800, "Largest internal step of the solver")
    T_ramp: float = _shared(0.0, "s", 0, 1800, "Ramp time of every reference change "
                            "(setpoints, gains); 0 steps them")

    def __post_init__(self) -> None:
        for name, d in self.declared().items():
            try:
                check_number(name, getattr(self, name), d.lo, d.hi)
            except ParameterError as exc:
                msg = str(exc).replace("the allowed range", "the FMU's allowed range")
                raise ValueError(f"[plant] {msg}") from None

    @classmethod
    def declared(cls) -> dict[str, Declared]:
        """The FMU's parameters, in declaration order: this class's and every base's
        (a subclass may redeclare one with a new declaration, or only change its
        default, which keeps the base's declaration)."""
        out: dict[str, Declared] = {}
        for k in reversed(cls.__mro__):
            if isinstance(k, type) and issubclass(k, PlantDynamics):
                for f in fields(k):
                    if "fmu" in f.metadata:
                        out[f.name] = f.metadata["fmu"]
        return out


# The detailed plant's inverter class: Pogaku, Prodanovic and Green, "Modeling,
# analysis and testing of autonomous operation of an inverter-based microgrid", IEEE
# Trans. Power Electron. 22(2), 2007, Table I (10 kVA inverters, 50 Hz, V_n = 380 V in
# their dq frame), in per unit on the microgrid's base S_b = 10 kVA, V_b = 380 V,
# Z_b = V_b^2 / S_b = 14.44 ohm, omega_b = 2 pi 50 rad/s. The PLL's gains are those of
# D'Arco, Suul and Fosso, Electr. Power Syst. Res. 122 (2015), in rad/s per pu.
# docs/plant.md derives each number.
_Z_B = 380.0**2 / 10e3          # ohm
_W_B = 2.0 * 3.141592653589793 * 50.0   # rad/s


@dataclass(frozen=True)
class DetailedDynamics(PlantDynamics):
    """The parameters of the detailed plant (``DroopMicrogridEMT``): the phasor
    plant's, with the solver's tolerances of a stiff integrator, and the inverters,
    lines, PCC and PV unit in per unit on the microgrid's base."""

    rtol: float = _shared(1e-6, "1", 1e-12, 1e-2, "Relative tolerance of the internal "
                          "Rosenbrock 2(3) solver; a tolerance given to "
                          "fmi2SetupExperiment sets it too (same range), unless this "
                          "parameter is set itself")
    atol: float = _shared(1e-8, "1", 1e-14, 1e-2, "Absolute tolerance of the internal "
                          "solver")
    omega_n: float = _shared(_W_B, "rad/s", 1.0, 1e4, "Nominal angular frequency "
                             "omega_d, the frame of the droop law")
    r_f: float = _shared(0.1 / _Z_B, "pu", 0, 1, "Filter inductor resistance")
    x_f: float = _shared(_W_B * 1.35e-3 / _Z_B, "pu", 1e-6, 1, "Filter inductor "
                         "reactance at omega_n")
    b_f: float = _shared(_W_B * 50e-6 * _Z_B, "pu", 1e-6, 10, "Filter capacitor "
                         "susceptance at omega_n")
    r_c: float = _shared(0.03 / _Z_B, "pu", 0, 1, "Coupling inductor resistance")
    x_c: float = _shared(_W_B * 0.35e-3 / _Z_B, "pu", 1e-6, 1, "Coupling inductor "
                         "reactance at omega_n")
    r_line: float = _shared(0.23 / _Z_B, "pu", 0, 1, "Resistance of each unit's line "
                            "to the PCC")
    x_line: float = _shared(0.1 / _Z_B, "pu", 1e-6, 1, "Reactance of each unit's line "
                            "to the PCC at omega_n")
    r_v: float = _shared(0.0, "pu", 0, 1, "Virtual resistance of the voltage control")
    K_pv: float = _shared(0.05 * _Z_B, "1", 1e-6, 1e3, "Voltage controller "
                          "proportional gain")
    K_iv: float = _shared(390.0 * _Z_B, "1/s", 1e-6, 1e7, "Voltage controller integral "
                          "gain")
    K_pc: float = _shared(10.5 / _Z_B, "1", 1e-6, 1e3, "Current controller "
                          "proportional gain")
    K_ic: float = _shared(16e3 / _Z_B, "1/s", 1e-6, 1e7, "Current controller integral gain")
    F_ff: float = _shared(0.0, "1", 0, 1, "Output current feed-forward of the voltage "
                          "controller (Pogaku et al.: 0.75; with the virtual reactance it "
                          "destabilises a mode near 1.5 krad/s, docs/plant.md)")
    n_q: float = _shared(1.3e-3 * 10e3 / 380.0, "1", 0, 1, "Q-V droop gain: the "
                         "voltage reference falls by n_q per pu of filtered reactive power")
    b_pcc: float = _shared(_W_B * 50e-6 * _Z_B, "pu", 1e-4, 10, "Capacitor susceptance "
                           "at the PCC (the PV inverter's filter capacitor)")
    tau_i_PV: float = _shared(1.35e-3 / 10.5, "s", 1e-6, 1, "PV current loop time "
                              "constant (the inverter's L_f / K_pc)")
    k_p_pll: float = _shared(0.084 * _W_B, "rad/s", 0, 1e4, "PLL proportional gain "
                             "(rad/s per pu of q-axis voltage)")
    k_i_pll: float = _shared(4.69 * _W_B, "rad/s2", 1e-3, 1e6, "PLL integral gain "
                             "(rad/s^2 per pu of q-axis voltage)")
    tan_phi_L: float = _shared(0.0, "1", -1, 1, "Load reactive power per active power, "
                               "Q_L / P_L (> 0 inductive)")
    load_Z: float = _shared(0.0, "1", 0, 1, "Load model: 0 constant power, 1 constant "
                            "impedance at V_0 (a blend in between)")
    tau_L: float = _shared(0.02, "s", 1e-4, 10, "Time constant of a constant-power load's "
                           "power control: it draws P_L / V_f^2 times the voltage, V_f^2 the "
                           "squared PCC voltage through this lag")

    # the fields that set a time scale faster than the droop's, as they scale
    # with it: times eps (filters, lines, PCC capacitor, the load's and the PV
    # current's controls, the Q-V droop), times 1/eps (integral gains, the PLL's
    # proportional gain), times 1/eps^2 (the PLL's integral gain)
    FAST: ClassVar[dict[str, int]] = {
        "x_f": 1, "r_f": 1, "b_f": 1, "x_c": 1, "r_c": 1, "x_line": 1, "r_line": 1,
        "b_pcc": 1, "tau_L": 1, "tau_i_PV": 1, "n_q": 1, "K_iv": -1, "K_ic": -1,
        "k_p_pll": -1, "k_i_pll": -2}

    def faster(self, eps: float) -> DetailedDynamics:
        """These parameters with every time scale faster than the droop's times
        ``eps`` (0 < eps <= 1): the inner loops, lines, PCC, load and PV controls
        keep their shape and damping and run 1/eps times faster; the line losses
        and the Q-V droop shrink by eps. As eps -> 0 the plant tends to the
        phasor plant (tests/test_plant_detailed.py gives the orders)."""
        if not (isinstance(eps, int | float) and 0.0 < eps <= 1.0):
            raise ValueError(f"eps = {eps!r} must lie in (0, 1]")
        return replace(self, **{n: getattr(self, n) * eps**k for n, k in self.FAST.items()})


# the per-unit parameters, each a field of the unit records (microgrid.units) and
# the FMU variable <field>_<unit>: the plant's own, then the limits; the limits'
# ranges depend on the unit's role (an FC's p_min is its power when on, >= 0)
UNIT_PARAMETERS = {
    "tau": Declared("s", 1e-3, 100, "{unit} power measurement filter time constant "
                    "(eq. (7b))"),
    "X": Declared("pu", 1e-3, 10, "{unit} coupling reactance to the PCC"),
    "V": Declared("pu", 0.5, 1.5, "{unit} voltage magnitude"),
}
LIMITS = {
    "switched": {"p_min": Declared("pu", 0, 100, "{unit} minimum power when on (eq. (5a))"),
                 "p_max": Declared("pu", 0, 100, "{unit} maximum power (eq. (5a))")},
    "storage": {"p_min": Declared("pu", -100, 0, "{unit} minimum power (charging limit, "
                                  "eq. (4a))"),
                "p_max": Declared("pu", 0, 100, "{unit} maximum power (discharging limit, "
                                  "eq. (4a))")},
}
# per storage unit: its energy range and initial state of charge
STORAGE_PARAMETERS = {
    "x_0": Declared("pu.h", 0, 1000, "Initial energy of {unit}, x_{name}(0)"),
    "x_min": Declared("pu.h", 0, 1000, "Minimum energy of {unit} (eq. (3b))"),
    "x_max": Declared("pu.h", 0, 1000, "Maximum energy of {unit} (eq. (3b))"),
}
# the inputs' accepted ranges (the MPC's limits must lie inside them)
INPUTS = {
    "u": Declared("pu", -10, 10, "{unit} power setpoint u_{name} (eq. (7a))"),
    "chi_switched": Declared("rad/(s.pu)", 0, 100, "{unit} droop gain chi_{name} (eq. (7a))"),
    "chi_storage": Declared("rad/(s.pu)", 1e-6, 100, "{unit} droop gain chi_{name} "
                            "(eq. (7a))"),
    "u_PV": Declared("pu", 0, 100, "PV curtailment setpoint u_PV (eq. (2))"),
    "w_PV": Declared("pu", 0, 100, "Available PV power w_PV"),
    "w_L": Declared("pu", 0, 100, "Load demand w_L (consumption, >= 0)"),
}


# per unit with a minimum up time (microgrid.roles.UP_TIME): the time its own
# controller keeps it on once started, and how long it has been on at the start
UP_TIME_PARAMETERS = {
    "up_time": Declared("h", 0, 24, "Minimum up time of {unit}: once switched on it "
                        "stays on at least this long"),
    "on_time_0": Declared("h", 0, 1000, "Time {unit} has been on at the start "
                          "(0: it has just been started, if on)"),
}


# s: a stop this close to the end of a minimum up time counts as on time (the host's
# communication points and the controller's steps meet at the same instants, up to
# rounding); config.h's UP_TIME_TOL
UP_TIME_TOL = 1e-6


@dataclass(frozen=True)
class RolePlant:
    """What a unit role (:mod:`microgrid.roles`) adds to the FMU: the ranges of its
    power limits (in the per-unit arrays), its own parameters (arrays over the
    units that have the role), the C macro that counts those units in the
    generated ``config.h``, and its outputs (``<symbol>_<unit>``: symbol, unit,
    type, description)."""

    limits: dict[str, Declared]
    parameters: dict[str, Declared]
    count: str
    outputs: tuple[tuple[str, str | None, str, str], ...] = ()


# every role's part of the FMU, by role name; model.c implements each role's
# behaviour from the tables of config.h (UNIT_SWITCH, UNIT_STORE, UP_TIME_UNITS)
ROLE_PLANT: dict[str, RolePlant] = {
    "storage": RolePlant(LIMITS["storage"], STORAGE_PARAMETERS, "N_BAT"),
    "switched": RolePlant(LIMITS["switched"], {}, "N_FC"),
    "up_time": RolePlant({}, UP_TIME_PARAMETERS, "N_UP", outputs=(
        ("t_on", "s", "Real", "{unit} time on since it was last switched on (0 while off)"),
        ("early", None, "Boolean", "{unit} stopped before its minimum up time (until it "
         "is next switched on)"))),
}


def unit_parameters(unit) -> dict[str, Declared]:
    """Every FMU parameter of one unit, by its record's field: the plant's own, then
    each of its roles' limits and parameters (:data:`ROLE_PLANT`)."""
    out = dict(UNIT_PARAMETERS)
    for r in unit.roles:
        out.update(ROLE_PLANT[r.name].limits)
        out.update(ROLE_PLANT[r.name].parameters)
    return out


def role_of_parameter(name: str) -> str | None:
    """The role whose own parameter ``name`` is (an array over its units), or None
    for a per-unit parameter."""
    return next((r for r, d in ROLE_PLANT.items() if name in d.parameters), None)


def check_microgrid(topology: Topology, dynamics: PlantDynamics) -> None:
    """Refuse a microgrid the FMU would refuse at initialisation, naming the unit,
    the field and the range: every unit's values within the declared ranges, and
    each limiter stable, k_lim tau_i < 1 (Routh-Hurwitz, see model.c)."""
    for u in topology.units:
        for name, d in unit_parameters(u).items():
            v = getattr(u, name)
            if not d.lo <= v <= d.hi:
                raise ValueError(f"unit {u.name} {name} = {v!r} (the FMU's {name}_{u.name}) "
                                 f"is outside the FMU's allowed range [{d.lo:g}, {d.hi:g}]")
        if not dynamics.k_lim * u.tau < 1.0:
            raise ValueError(f"unit {u.name}: k_lim * tau = {dynamics.k_lim * u.tau:g}"
                             " must be < 1 (the power limiter is unstable otherwise): "
                             f"tau < {1 / dynamics.k_lim:g} with [plant] k_lim = "
                             f"{dynamics.k_lim:g}")
