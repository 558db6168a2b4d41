"""The FMU's topology-specific sources, generated from one description.

``fmu/DroopMicrogrid/model.c`` is written once for N_FC fuel cells and N_BAT
batteries. What depends on the topology (the unit counts, the value
references, the variable table, the start values, the GUID) is generated here
into ``config.h`` and ``modelDescription.xml``, both from the same list of
:class:`PlantUnit`. The files in ``fmu/DroopMicrogrid/`` are this generator's
output for the paper's topology (one FC ``F``, one battery ``B``, the defaults
of :class:`controller.MicrogridParameters` and :class:`plant.parameters.PlantDynamics`);
``tests/test_fmu_build.py`` checks that they are up to date.

Names. Every per-unit signal is ``<symbol>_<unit>``, the unit's name last, for
any number of units and with no special case for one: ``u_<n>``, ``chi_<n>``,
``p_<n>``, ``pm_<n>``, ``mu_<n>``, ``E_<n>``, ``lim_<n>``, ``u_ref_<n>``,
``chi_ref_<n>``, ``tau_<n>``, ``X_<n>``, ``V_<n>``, ``p_min_<n>``, ``p_max_<n>``,
an FC's on/off input ``delta_<n>``, a battery's state of charge ``x_<n>`` with
``x_0_<n>``, ``x_min_<n>``, ``x_max_<n>`` and ``lim_soc_<n>``. The PV unit is
``PV`` (``u_PV``, ``u_ref_PV``).
"""

from __future__ import annotations

import hashlib
import json
import string
import uuid
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from .parameters import LIMITER_ACTIVE, PIN_DEPTH, PlantDynamics

# value references: inputs 1.., parameters 100.., outputs 200.., flags from 230,
# the step counter from 240 (or the next free ones in a larger microgrid)
VR_INPUTS, VR_PARAMETERS, VR_OUTPUTS, VR_FLAGS, VR_COUNTER = 1, 100, 200, 230, 240
# the generic solver's state arrays (fmu/include/solver.h SOLVER_MAX_STATES)
MAX_STATES = 128


@dataclass(frozen=True)
class PlantUnit:
    """One grid-forming unit as the plant sees it: limits, filter, coupling."""

    name: str
    kind: str            # "fc" or "battery"
    p_min: float         # pu
    p_max: float
    tau: float           # s, measurement filter (7b)
    X: float             # pu, coupling reactance to the PCC
    V: float = 1.0       # pu, voltage magnitude
    x_0: float | None = None    # pu h, batteries only
    x_min: float | None = None
    x_max: float | None = None


@dataclass(frozen=True)
class Shared:
    """Start values that are the microgrid's, not a unit's."""

    # the plant's own defaults (PlantDynamics), not a second copy of them
    tau_PV: float = PlantDynamics.tau_PV
    V_0: float = PlantDynamics.V_0
    x_band: float = PlantDynamics.x_band
    k_lim: float = PlantDynamics.k_lim
    rtol: float = PlantDynamics.rtol
    atol: float = PlantDynamics.atol
    h_max: float = PlantDynamics.h_max
    T_ramp: float = PlantDynamics.T_ramp
    chi: float = 0.5  # rad/(s pu), every gain before the first input (the fixed gain)


def plant_units(topology, dynamics=None, per_unit=None) -> tuple[tuple[PlantUnit, ...], Shared]:
    """The plant of a :class:`controller.Topology`: each unit's limits (and a
    battery's energy range) from the topology, its filter ``tau``, reactance ``X``
    and voltage ``V`` from ``per_unit[name]`` where given, else the plant's
    defaults for its kind (``tau_F``, ``X_F``, ``V_F`` for an FC; ``_B`` for a
    battery); the shared values from ``dynamics`` (PlantDynamics)."""
    dyn = dynamics or PlantDynamics()
    per_unit = per_unit or {}
    out = []
    for u in topology.units:
        k = "F" if u.kind == "fc" else "B"
        d = {"tau": getattr(dyn, f"tau_{k}"), "X": getattr(dyn, f"X_{k}"),
             "V": getattr(dyn, f"V_{k}"), **per_unit.get(u.name, {})}
        soc = dict(x_0=u.x_0, x_min=u.x_min, x_max=u.x_max) if u.kind == "battery" else {}
        out.append(PlantUnit(u.name, u.kind, u.p_min, u.p_max, d["tau"], d["X"], d["V"], **soc))
    shared = Shared(**{f.name: getattr(dyn, f.name) for f in fields(Shared)
                       if hasattr(dyn, f.name)})
    return tuple(out), shared


def topology_digest(units, shared: Shared) -> str:
    text = json.dumps([[asdict(u) for u in units], asdict(shared)], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _order(units) -> list[PlantUnit]:
    fcs = [u for u in units if u.kind == "fc"]
    bats = [u for u in units if u.kind == "battery"]
    if not fcs or not bats or len(fcs) + len(bats) != len(units):
        raise ValueError("the plant needs at least one unit of kind 'fc' and one 'battery'")
    return fcs + bats


class _Table:
    """Variables in modelDescription order, with their C fields."""

    def __init__(self) -> None:
        self.rows: list[dict] = []

    def add(self, name, vr, causality, field, type_="Real", unit=None, lo=None, hi=None,
            start=None, description="", variability=None):
        self.rows.append(dict(name=name, vr=vr, causality=causality, field=field, type=type_,
                              unit=unit, lo=lo, hi=hi, start=start, description=description,
                              variability=variability))


def _label(u, lower: bool = False) -> str:
    """How a description names the unit: "FC F1", "battery B" ("Battery B")."""
    word = "FC" if u.kind == "fc" else ("battery" if lower else "Battery")
    return f"{word} {u.name}"


def _variables(units, shared: Shared) -> _Table:
    units = _order(units)
    label = _label
    bats = [u for u in units if u.kind == "battery"]
    fcs = [u for u in units if u.kind == "fc"]
    idx = {u.name: i for i, u in enumerate(units)}
    bidx = {u.name: i for i, u in enumerate(bats)}
    t = _Table()
    vr = VR_INPUTS

    def inp(name, field, **kw):
        nonlocal vr
        t.add(name, vr, "input", field, **kw)
        vr += 1

    for u in units:
        extra = "; > 0 discharges" if u.kind == "battery" else ""
        inp(f"u_{u.name}", f"u[{idx[u.name]}]", unit="pu", lo=-10, hi=10, start=0.0,
            description=f"{label(u)} power setpoint u_{u.name} (eq. (7a)){extra}")
    inp("u_PV", "u_PV", unit="pu", lo=0, hi=100, start=0.0,
        description="PV curtailment setpoint u_PV (eq. (2))")
    for u in units:
        inp(f"chi_{u.name}", f"chi[{idx[u.name]}]", unit="rad/(s.pu)",
            lo=0 if u.kind == "fc" else 1e-6, hi=100, start=shared.chi,
            description=f"{label(u)} droop gain chi_{u.name} (eq. (7a))")
    inp("w_PV", "w_PV", unit="pu", lo=0, hi=100, start=0.0,
        description="Available PV power w_PV")
    inp("w_L", "w_L", unit="pu", lo=0, hi=100, start=0.0,
        description="Load demand w_L (consumption, >= 0)")
    for u in fcs:
        inp(f"delta_{u.name}", f"delta[{idx[u.name]}]", type_="Boolean", start=False,
            variability="discrete", description=f"{label(u)} on (true) or disconnected (false)")

    vr = VR_PARAMETERS

    def param(name, field, unit, lo, hi, start, description):
        nonlocal vr
        t.add(name, vr, "parameter", field, unit=unit, lo=lo, hi=hi, start=start,
              description=description)
        vr += 1

    for u in units:
        param(f"tau_{u.name}", f"tau[{idx[u.name]}]", "s", 1e-3, 100, u.tau,
              f"{label(u)} power measurement filter time constant (eq. (7b))")
    param("tau_PV", "tau_PV", "s", 1e-3, 100, shared.tau_PV,
          "PV current-control lag time constant")
    for u in units:
        param(f"X_{u.name}", f"X[{idx[u.name]}]", "pu", 1e-3, 10, u.X,
              f"{label(u)} coupling reactance to the PCC")
    for u in units:
        param(f"V_{u.name}", f"V[{idx[u.name]}]", "pu", 0.5, 1.5, u.V,
              f"{label(u)} voltage magnitude")
    param("V_0", "V_0", "pu", 0.5, 1.5, shared.V_0, "PCC voltage magnitude")
    for b in bats:
        param(f"x_0_{b.name}", f"x_0[{bidx[b.name]}]", "pu.h", 0, 1000, b.x_0,
              f"Initial energy of battery {b.name}, x_{b.name}(0)")
    for b in bats:
        param(f"x_min_{b.name}", f"x_min[{bidx[b.name]}]", "pu.h", 0, 1000, b.x_min,
              f"Minimum energy of battery {b.name} (eq. (3b))")
    for b in bats:
        param(f"x_max_{b.name}", f"x_max[{bidx[b.name]}]", "pu.h", 0, 1000, b.x_max,
              f"Maximum energy of battery {b.name} (eq. (3b))")
    param("x_band", "x_band", "pu.h", 1e-6, 1, shared.x_band,
          "Width of the SoC band over which the battery power limit ramps to zero")
    for u in units:
        i = idx[u.name]
        if u.kind == "fc":
            param(f"p_min_{u.name}", f"p_min[{i}]", "pu", 0, 100, u.p_min,
                  f"{label(u)} minimum power when on (eq. (5a))")
            param(f"p_max_{u.name}", f"p_max[{i}]", "pu", 0, 100, u.p_max,
                  f"{label(u)} maximum power (eq. (5a))")
        else:
            param(f"p_min_{u.name}", f"p_min[{i}]", "pu", -100, 0, u.p_min,
                  f"{label(u)} minimum power (charging limit, eq. (4a))")
            param(f"p_max_{u.name}", f"p_max[{i}]", "pu", 0, 100, u.p_max,
                  f"{label(u)} maximum power (discharging limit, eq. (4a))")
    param("k_lim", "k_lim", "1/s", 1e-3, 1000, shared.k_lim,
          "Integral gain of the units' power limiters (stable iff k_lim tau_i < 1)")
    param("rtol", "rtol", "1", 1e-14, 1e-2, shared.rtol,
          "Relative tolerance of the internal Dormand-Prince 5(4) solver; a tolerance given "
          "to fmi2SetupExperiment sets it too (same range), unless this parameter is set "
          "itself")
    param("atol", "atol", "1", 1e-16, 1e-2, shared.atol,
          "Absolute tolerance of the internal solver")
    param("h_max", "h_max", "s", 1e-4, 1800, shared.h_max,
          "Largest internal step of the solver")
    t_ramp_vr = vr

    vr = VR_OUTPUTS

    def out(name, field, unit, description, type_="Real"):
        nonlocal vr
        t.add(name, vr, "output", field, type_=type_, unit=unit, description=description,
              variability="discrete" if type_ != "Real" else "continuous")
        vr += 1

    for u in units:
        out(f"p_{u.name}", f"p[{idx[u.name]}]", "pu",
            f"{label(u)} power injected at the PCC" +
            (" (> 0 discharging)" if u.kind == "battery" else ""))
    out("p_PV", "p_PV", "pu", "PV power injected at the PCC (after extra curtailment)")
    for u in units:
        out(f"pm_{u.name}", f"pm[{idx[u.name]}]", "pu",
            f"{label(u)} measured (filtered) power p_{u.name}^m")
    out("mu", "mu", "rad/s", "Frequency deviation mu = omega_d - omega at the PCC")
    for u in units:
        out(f"mu_{u.name}", f"mu_unit[{idx[u.name]}]", "rad/s",
            f"Frequency deviation of {label(u, lower=True)}" +
            (" (0 when off)" if u.kind == "fc" else ""))
    for b in bats:
        out(f"x_{b.name}", f"x[{bidx[b.name]}]", "pu.h",
            f"Energy of battery {b.name} (state of charge)")
    for u in units:
        out(f"E_{u.name}", f"E[{idx[u.name]}]", "pu.h",
            f"{label(u)} energy since start" if u.kind == "fc" else
            f"{label(u)} energy delivered since start (> 0 discharged)")
    out("E_PV", "E_PV", "pu.h", "PV energy injected since start")
    out("E_L", "E_L", "pu.h", "Load energy demanded since start")
    out("E_shed", "E_shed", "pu.h", "Load energy shed since start")
    out("E_curt", "E_curt", "pu.h", "Extra PV energy curtailed by the plant since start")
    out("p_shed", "p_shed", "pu", "Load shed because no unit could take it")
    out("p_curt", "p_curt", "pu", "PV power curtailed beyond u_PV because no unit could "
        "absorb it")
    out("theta_0", "theta_0", "rad", "PCC voltage angle in the frame rotating at omega_d")
    refs = []
    for u in units:
        refs.append((f"u_ref_{u.name}", f"u_ref[{idx[u.name]}]", "pu",
                     f"{label(u)} power reference the droop follows (ramped u_{u.name})"))
    refs.append(("u_ref_PV", "u_PV_ref", "pu",
                 "PV curtailment limit the PV control follows (ramped u_PV)"))
    for u in units:
        refs.append((f"chi_ref_{u.name}", f"chi_ref[{idx[u.name]}]", "rad/(s.pu)",
                     f"{label(u)} droop gain in use (ramped chi_{u.name})"))
    ref_vrs = list(range(vr, vr + len(refs)))
    vr = max(VR_FLAGS, vr + len(refs))
    for u in units:
        out(f"lim_{u.name}", f"lim[{idx[u.name]}]", None,
            f"{label(u)} power limiter active" if u.kind == "fc" else
            f"{label(u)} power or energy limiter active", type_="Boolean")
    for b in bats:
        out(f"lim_soc_{b.name}", f"lim_soc[{bidx[b.name]}]", None,
            f"Energy of battery {b.name} within x_band of x_min_{b.name} or "
            f"x_max_{b.name}", type_="Boolean")
    out("shedding", "shedding", None, "Load shedding or extra curtailment active",
        type_="Boolean")
    vr = max(VR_COUNTER, vr)
    out("n_steps", "n_steps", None, "Accepted internal solver steps since start",
        type_="Integer")
    t.add("T_ramp", t_ramp_vr, "parameter", "T_ramp", unit="s", lo=0, hi=1800,
          start=shared.T_ramp,
          description="Ramp time of every reference change (setpoints, gains); 0 steps them")
    for (name, field, unit, description), v in zip(refs, ref_vrs, strict=True):
        t.add(name, v, "output", field, unit=unit, description=description,
              variability="continuous")
    return t


def _num(v) -> str:
    """A number as the model description writes ranges (shortest %g form)."""
    return f"{v:g}"


def _start(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(float(v))


def _xml_escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace('"', "&quot;")


def guid(units, shared: Shared) -> str:
    """The FMU's GUID: a name-based UUID of everything the sources are made from, so
    two different microgrids never share one and the same one always gets it."""
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "droopmpc:" +
                                topology_digest(units, shared))) + "}"


def model_description(units, shared: Shared) -> str:
    units = _order(units)
    t = _variables(units, shared)
    fcs = [u for u in units if u.kind == "fc"]
    bats = [u for u in units if u.kind == "battery"]
    what = (f"{len(fcs)} droop-controlled fuel cell{'s' if len(fcs) > 1 else ''} "
            f"({', '.join(u.name for u in fcs)}) and {len(bats)} "
            f"batter{'ies' if len(bats) > 1 else 'y'} ({', '.join(u.name for u in bats)})")
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<fmiModelDescription",
             '  fmiVersion="2.0"', '  modelName="DroopMicrogrid"',
             f'  guid="{guid(units, shared)}"',
             f'  description="Standalone microgrid: {what}, curtailable PV, load (droopmpc)"',
             '  generationTool="droopmpc (model.c; config.h and this file from '
             'plant/generate.py)"',
             '  variableNamingConvention="flat"', '  numberOfEventIndicators="0">',
             "  <CoSimulation", '    modelIdentifier="DroopMicrogrid"',
             '    canHandleVariableCommunicationStepSize="true"',
             '    canGetAndSetFMUstate="true"', '    canSerializeFMUstate="true"',
             '    canNotUseMemoryManagementFunctions="false">', "    <SourceFiles>",
             '      <File name="model.c"/>', '      <File name="solver.c"/>',
             '      <File name="fmi2Functions.c"/>', "    </SourceFiles>", "  </CoSimulation>",
             "  <UnitDefinitions>", '    <Unit name="1"></Unit>',
             '    <Unit name="1/s"><BaseUnit s="-1"/></Unit>', '    <Unit name="pu"></Unit>',
             '    <Unit name="pu.h"></Unit>', '    <Unit name="rad"><BaseUnit rad="1"/></Unit>',
             '    <Unit name="rad/(s.pu)"></Unit>',
             '    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>',
             '    <Unit name="s"><BaseUnit s="1"/></Unit>', "  </UnitDefinitions>",
             "  <LogCategories>",
             '    <Category name="logStatusError" description="Every call that returns '
             'fmi2Error says why"/>', "  </LogCategories>",
             '  <DefaultExperiment startTime="0" stopTime="3600" stepSize="1"/>',
             "  <ModelVariables>"]
    outputs = []
    for n, r in enumerate(t.rows, start=1):
        c = r["causality"]
        var = r["variability"] or ("fixed" if c == "parameter" else "continuous")
        init = {"parameter": ' initial="exact"', "output": ' initial="calculated"'}.get(c, "")
        lines.append(f'    <!-- index {n} --><ScalarVariable name="{r["name"]}" '
                     f'valueReference="{r["vr"]}" causality="{c}" variability="{var}"'
                     f'{init} description="{_xml_escape(r["description"])}">')
        if r["type"] == "Real":
            attrs = f'unit="{r["unit"]}"'
            if c != "output":
                attrs += (f' min="{_num(r["lo"])}" max="{_num(r["hi"])}" '
                          f'start="{_start(r["start"])}"')
            lines.append(f"      <Real {attrs}/>")
        elif r["type"] == "Boolean":
            lines.append(f'      <Boolean start="{_start(r["start"])}"/>' if c == "input"
                         else "      <Boolean/>")
        else:
            lines.append("      <Integer/>")
        lines.append("    </ScalarVariable>")
        if c == "output":
            outputs.append(n)
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    lines += [f'      <Unknown index="{n}" dependencies=""/>' for n in outputs]
    lines += ["    </Outputs>", "    <InitialUnknowns>"]
    lines += [f'      <Unknown index="{n}"/>' for n in outputs]
    lines += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>"]
    return "\n".join(lines) + "\n"


def _c_list(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def _c_number(v: float) -> str:
    """A C literal of ``v``, exponent unpadded (1e-9, not 1e-09)."""
    return f"{v:g}".replace("e-0", "e-").replace("e+0", "e+")


# config.h with ${name} placeholders (string.Template: C braces need no escaping)
CONFIG_TEMPLATE = string.Template(
    (Path(__file__).parent / "templates" / "config.h.in").read_text())


def _c_names(names) -> str:
    return "{" + ", ".join(f'"{n}"' for n in names) + "}"


def config_header(units, shared: Shared) -> str:
    """``config.h`` of the topology: ``plant/templates/config.h.in`` filled in with
    its unit counts, value references, variable table, defaults and names."""
    units = _order(units)
    t = _variables(units, shared)
    fcs = [u for u in units if u.kind == "fc"]
    bats = [u for u in units if u.kind == "battery"]
    n_states = 5 * len(units) + len(bats) + 5
    if n_states > MAX_STATES:
        raise ValueError(f"the plant of {len(units)} units has {n_states} states, more than "
                         f"the solver's {MAX_STATES} (fmu/include/solver.h)")
    enum_rows = []
    for r in t.rows:
        enum_rows.append(f"    vr_{r['name']} = {r['vr']},")
    enum_rows[-1] = enum_rows[-1].rstrip(",")
    var_rows = []
    for r in sorted(t.rows, key=lambda r: r["vr"]):
        kind = {"input": "K_INPUT", "parameter": "K_PARAMETER", "output": "K_OUTPUT"}[
            r["causality"]]
        typ = {"Real": "T_REAL", "Boolean": "T_BOOLEAN", "Integer": "T_INTEGER"}[r["type"]]
        lo = repr(float(r["lo"])) if r["lo"] is not None else "0"
        hi = repr(float(r["hi"])) if r["hi"] is not None else "0"
        if r["type"] == "Boolean" and r["causality"] == "input":
            lo, hi = "0.0", "1.0"
        var_rows.append(f'    ENTRY(vr_{r["name"]}, "{r["name"]}", {typ}, {kind}, {r["field"]}, '
                        f'{lo}, {hi})')
    var_block = " \\\n".join(var_rows)
    weights = ["1"] * n_states
    weights[len(fcs)] = "0"   # the reference battery's absolute angle
    names = [u.name for u in units]
    return CONFIG_TEMPLATE.substitute(
        topology=", ".join(f"{u.name}: {u.kind}" for u in units), guid=guid(units, shared),
        n_fc=len(fcs), n_bat=len(bats), vr_inputs=VR_INPUTS, vr_parameters=VR_PARAMETERS,
        vr_outputs=VR_OUTPUTS, value_references="\n".join(enum_rows), variables=var_block,
        error_weights=", ".join(weights),
        default_tau=_c_list(u.tau for u in units), default_x=_c_list(u.X for u in units),
        default_v=_c_list(u.V for u in units), default_p_min=_c_list(u.p_min for u in units),
        default_p_max=_c_list(u.p_max for u in units),
        default_x_0=_c_list(b.x_0 for b in bats), default_x_min=_c_list(b.x_min for b in bats),
        default_x_max=_c_list(b.x_max for b in bats),
        **{f"default_{f.name.lower()}": repr(getattr(shared, f.name)) for f in fields(Shared)},
        names_p=_c_names(f"p_{n}" for n in names), names_chi=_c_names(f"chi_{n}" for n in names),
        names_p_min=_c_names(f"p_min_{n}" for n in names),
        names_p_max=_c_names(f"p_max_{n}" for n in names),
        names_x_0=_c_names(f"x_0_{b.name}" for b in bats),
        names_x_min=_c_names(f"x_min_{b.name}" for b in bats),
        names_x_max=_c_names(f"x_max_{b.name}" for b in bats),
        tau_names=", ".join(f"tau_{n}" for n in names),
        pin_depth=_c_number(PIN_DEPTH), limiter_active=_c_number(LIMITER_ACTIVE))


def write_sources(folder, units, shared: Shared) -> None:
    """Write ``config.h`` and ``modelDescription.xml`` of the topology into ``folder``
    (for the paper's: ``fmu/DroopMicrogrid``, by scripts/regenerate_fmu_sources.py)."""
    folder = Path(folder)
    (folder / "config.h").write_text(config_header(units, shared))
    (folder / "modelDescription.xml").write_text(model_description(units, shared))
