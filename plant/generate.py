"""The FMU's topology-specific sources, generated from one description.

``fmu/DroopMicrogrid/model.c`` is written once for N_FC fuel cells and N_BAT
batteries. What depends on the microgrid (the unit counts, the value
references, the variable table, the model data's parameter fields and their
defaults, the GUID) is generated here into ``config.h`` and
``modelDescription.xml``, both from one :class:`microgrid.Topology` and the
plant's :class:`~plant.parameters.PlantDynamics`, with every parameter as
declared in :mod:`plant.parameters`. The files in ``fmu/DroopMicrogrid/`` are this
generator's output for the paper's microgrid (:func:`microgrid.paper` and the
plant's defaults); ``tests/test_fmu_build.py`` checks that they are up to date.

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
from dataclasses import asdict
from pathlib import Path

from microgrid import Topology, paper
from microgrid.roles import role

from . import models
from .parameters import (
    CHI_START,
    INPUTS,
    LIMITER_ACTIVE,
    PIN_DEPTH,
    ROLE_PLANT,
    UP_TIME_TOL,
    PlantDynamics,
    role_of_parameter,
    unit_parameters,
)
from .resources import FMU_SOURCE_DIR, config_parts

# value references: inputs 1.., parameters 100.., outputs 200.., flags from 230,
# the step counter from 240 (or the next free ones in a larger microgrid)
# (a model's own outputs follow from its Model.vr_outputs, or the next free one)
VR_INPUTS, VR_PARAMETERS, VR_OUTPUTS, VR_FLAGS, VR_COUNTER = 1, 100, 200, 230, 240
# the generic solver's state arrays (fmu/include/solver.h SOLVER_MAX_STATES)
MAX_STATES = 128


def model_name(dynamics: PlantDynamics) -> str:
    """The source folder of the model whose parameters ``dynamics`` are
    (:func:`plant.models.of`): ``DroopMicrogrid``, ``DroopMicrogridEMT``."""
    return models.of(dynamics).folder


def digest(topology: Topology, dynamics: PlantDynamics) -> str:
    """SHA-256 of everything the generated sources are made from."""
    parts = [topology.to_tables(), asdict(dynamics)]
    model = models.of(dynamics)
    if model.tagged:
        parts.append(model.folder)
    text = json.dumps(parts, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def model_identifier(topology: Topology, dynamics: PlantDynamics | None = None) -> str:
    """The FMU's modelIdentifier, and so its binary's name: the model's name
    (``DroopMicrogrid``, ``DroopMicrogridEMT``) for the paper's microgrid and the
    default parameters (the committed sources), ``<name>_<digest>`` for any other.
    Hosts tell FMUs apart by it (FMI++ caches loaded FMUs by it, and source FMUs
    linked into one program need distinct names), so two different microgrids
    never share one."""
    dynamics = dynamics or PlantDynamics()
    name = model_name(dynamics)
    if topology == paper() and dynamics == type(dynamics)():
        return name
    return f"{name}_{digest(topology, dynamics)[:12]}"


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
    """How a description names the unit: "FC F1", "Battery B" ("battery B")."""
    word = u.label if not lower or u.label.isupper() else u.label.lower()
    return f"{word} {u.name}"


def _variables(topology: Topology, dynamics: PlantDynamics) -> _Table:
    units = topology.units
    bats = topology.storage
    idx = {u.name: i for i, u in enumerate(units)}
    bidx = {u.name: i for i, u in enumerate(bats)}
    sidx = {u.name: i for i, u in enumerate(topology.switched)}
    # each unit's index among the units of each role (a role's own arrays)
    ridx = {r: {u.name: i for i, u in enumerate(topology.having(role(r)))} for r in ROLE_PLANT}
    t = _Table()
    vr = VR_INPUTS

    def inp(name, field, declared, **kw):
        nonlocal vr
        t.add(name, vr, "input", field, unit=declared.unit, lo=declared.lo, hi=declared.hi,
              **kw)
        vr += 1

    def text(declared, u) -> str:
        return declared.description.format(unit=_label(u), name=u.name)

    for u in units:
        extra = "; > 0 discharges" if u.stores else ""
        inp(f"u_{u.name}", f"u[{idx[u.name]}]", INPUTS["u"], start=0.0,
            description=text(INPUTS["u"], u) + extra)
    inp("u_PV", "u_PV", INPUTS["u_PV"], start=0.0, description=INPUTS["u_PV"].description)
    for u in units:
        d = INPUTS["chi_switched" if u.switched else "chi_storage"]
        inp(f"chi_{u.name}", f"chi[{idx[u.name]}]", d, start=CHI_START, description=text(d, u))
    for n in ("w_PV", "w_L"):
        inp(n, n, INPUTS[n], start=0.0, description=INPUTS[n].description)
    for u in topology.switched:
        t.add(f"delta_{u.name}", vr, "input", f"delta[{sidx[u.name]}]", type_="Boolean",
              start=False, variability="discrete",
              description=f"{_label(u)} on (true) or disconnected (false)")
        vr += 1

    # parameters: per unit (each in unit order, a storage unit's energy range per
    # storage unit), then the microgrid-wide ones, each as plant.parameters declares it
    vr = VR_PARAMETERS
    fields_of_units = {}
    for u in units:
        for name, d in unit_parameters(u).items():
            fields_of_units.setdefault(name, []).append((u, d))
    for name, rows in fields_of_units.items():
        owner = role_of_parameter(name)
        index = ridx[owner] if owner else idx
        for u, d in rows:
            t.add(f"{name}_{u.name}", vr, "parameter", f"{name}[{index[u.name]}]",
                  unit=d.unit, lo=d.lo, hi=d.hi, start=getattr(u, name),
                  description=text(d, u))
            vr += 1
    for name, d in type(dynamics).declared().items():
        t.add(name, vr, "parameter", name, unit=d.unit, lo=d.lo, hi=d.hi,
              start=getattr(dynamics, name), description=d.description)
        vr += 1

    vr = VR_OUTPUTS

    def out(name, field, unit, description, type_="Real"):
        nonlocal vr
        t.add(name, vr, "output", field, type_=type_, unit=unit, description=description,
              variability="discrete" if type_ != "Real" else "continuous")
        vr += 1

    for u in units:
        out(f"p_{u.name}", f"p[{idx[u.name]}]", "pu",
            f"{_label(u)} power injected at the PCC" +
            (" (> 0 discharging)" if u.stores else ""))
    out("p_PV", "p_PV", "pu", "PV power injected at the PCC (after extra curtailment)")
    for u in units:
        out(f"pm_{u.name}", f"pm[{idx[u.name]}]", "pu",
            f"{_label(u)} measured (filtered) power p_{u.name}^m")
    out("mu", "mu", "rad/s", "Frequency deviation mu = omega_d - omega at the PCC")
    for u in units:
        out(f"mu_{u.name}", f"mu_unit[{idx[u.name]}]", "rad/s",
            f"Frequency deviation of {_label(u, lower=True)}" +
            (" (0 when off)" if u.switched else ""))
    for b in bats:
        out(f"x_{b.name}", f"x[{bidx[b.name]}]", "pu.h",
            f"Energy of battery {b.name} (state of charge)")
    for u in units:
        out(f"E_{u.name}", f"E[{idx[u.name]}]", "pu.h",
            f"{_label(u)} energy since start" if u.switched else
            f"{_label(u)} energy delivered since start (> 0 discharged)")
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
                     f"{_label(u)} power reference the droop follows (ramped u_{u.name})"))
    refs.append(("u_ref_PV", "u_PV_ref", "pu",
                 "PV curtailment limit the PV control follows (ramped u_PV)"))
    for u in units:
        refs.append((f"chi_ref_{u.name}", f"chi_ref[{idx[u.name]}]", "rad/(s.pu)",
                     f"{_label(u)} droop gain in use (ramped chi_{u.name})"))
    ref_vrs = list(range(vr, vr + len(refs)))
    vr = max(VR_FLAGS, vr + len(refs))
    for u in units:
        out(f"lim_{u.name}", f"lim[{idx[u.name]}]", None,
            f"{_label(u)} power limiter active" if u.switched else
            f"{_label(u)} power or energy limiter active", type_="Boolean")
    for b in bats:
        out(f"lim_soc_{b.name}", f"lim_soc[{bidx[b.name]}]", None,
            f"Energy of battery {b.name} within x_band of x_min_{b.name} or "
            f"x_max_{b.name}", type_="Boolean")
    out("shedding", "shedding", None, "Load shedding or extra curtailment active",
        type_="Boolean")
    vr = max(VR_COUNTER, vr)
    out("n_steps", "n_steps", None, "Accepted internal solver steps since start",
        type_="Integer")
    for (name, field, unit, description), v in zip(refs, ref_vrs, strict=True):
        t.add(name, v, "output", field, unit=unit, description=description,
              variability="continuous")
    model = models.of(dynamics)
    if model.outputs:  # the model's own, after the phasor plant's
        vr = max(model.vr_outputs, max(r["vr"] for r in t.rows) + 1)
        for o in model.outputs:
            for u in (units if o.per_unit else (None,)):
                if u is None:
                    out(o.symbol, o.symbol, o.unit, o.description)
                else:
                    out(f"{o.symbol}_{u.name}", f"{o.symbol}[{idx[u.name]}]", o.unit,
                        f"{_label(u)} {o.description}")
    # each role's own outputs, after everything else, for the units that have it
    roles = [r for r in topology.roles if ROLE_PLANT[r.name].outputs]
    if roles:
        vr = max(r["vr"] for r in t.rows) + 1
    for r in roles:
        for symbol, unit, type_, description in ROLE_PLANT[r.name].outputs:
            for u in topology.having(r):
                out(f"{symbol}_{u.name}", f"{symbol}[{ridx[r.name][u.name]}]", unit,
                    description.format(unit=_label(u)), type_=type_)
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


def guid(topology: Topology, dynamics: PlantDynamics) -> str:
    """The FMU's GUID: a name-based UUID of everything the sources are made from, so
    two different microgrids never share one and the same one always gets it."""
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "droopmpc:" +
                                digest(topology, dynamics))) + "}"


def model_description(topology: Topology, dynamics: PlantDynamics | None = None) -> str:
    dynamics = dynamics or PlantDynamics()
    t = _variables(topology, dynamics)
    fcs, bats = topology.switched, topology.storage
    if all(u.kind == "fc" for u in fcs):
        switched = (f"{len(fcs)} droop-controlled fuel cell{'s' if len(fcs) > 1 else ''} "
                    f"({', '.join(u.name for u in fcs)})")
    else:
        switched = (f"{len(fcs)} droop-controlled switched unit{'s' if len(fcs) > 1 else ''} "
                    f"({', '.join(_label(u) for u in fcs)})")
    what = (f"{switched} and {len(bats)} "
            f"batter{'ies' if len(bats) > 1 else 'y'} ({', '.join(u.name for u in bats)})")
    model = models.of(dynamics)
    name = model.folder
    what += model.summary
    solver = f"{model.solver}.c"
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<fmiModelDescription",
             '  fmiVersion="2.0"', f'  modelName="{name}"',
             f'  guid="{guid(topology, dynamics)}"',
             f'  description="Standalone microgrid: {what}, curtailable PV, load (droopmpc)"',
             '  generationTool="droopmpc (model.c; config.h and this file from '
             'plant/generate.py)"',
             '  variableNamingConvention="flat"', '  numberOfEventIndicators="0">',
             "  <CoSimulation", f'    modelIdentifier="{model_identifier(topology, dynamics)}"',
             '    canHandleVariableCommunicationStepSize="true"',
             '    canGetAndSetFMUstate="true"', '    canSerializeFMUstate="true"',
             '    canNotUseMemoryManagementFunctions="false">', "    <SourceFiles>",
             '      <File name="model.c"/>', f'      <File name="{solver}"/>',
             '      <File name="solver_common.c"/>', '      <File name="ramps.c"/>',
             '      <File name="uptime.c"/>',
             '      <File name="fmi2Functions.c"/>', "    </SourceFiles>", "  </CoSimulation>",
             "  <UnitDefinitions>", '    <Unit name="1"></Unit>',
             '    <Unit name="1/s"><BaseUnit s="-1"/></Unit>', '    <Unit name="pu"></Unit>',
             '    <Unit name="pu.h"></Unit>', '    <Unit name="rad"><BaseUnit rad="1"/></Unit>',
             '    <Unit name="rad/(s.pu)"></Unit>',
             '    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>',
             *(f"    {u}" for u in model.unit_definitions),
             *(['    <Unit name="h"><BaseUnit s="1" factor="3600"/></Unit>']
               if any(r["unit"] == "h" for r in t.rows) else []),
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


def _c_number(v: float) -> str:
    """A C literal of ``v``, exponent unpadded (1e-9, not 1e-09)."""
    return f"{v:g}".replace("e-0", "e-").replace("e+0", "e+")


# config.h with ${name} placeholders (string.Template: C braces need no escaping), one
# for every model; what differs between the models (their states, extra outputs and
# constants) is in each model's folder, fmu/<model>/config.parts.in
_TEMPLATES = Path(__file__).parent / "templates"
CONFIG_TEMPLATE = string.Template((_TEMPLATES / "config.h.in").read_text())


def _parts(model: str, source_dir: Path = FMU_SOURCE_DIR) -> dict[str, string.Template]:
    """The model's parts of config.h (in the source tree ``source_dir``): each after
    its ``@@ name`` line."""
    text = (Path(source_dir) / config_parts(model)).read_text()
    chunks = text.split("\n@@ ")[1:]
    return {c.split("\n", 1)[0]: string.Template(c.split("\n", 1)[1] if "\n" in c else "")
            for c in chunks}


def _c_names(names) -> str:
    return "{" + ", ".join(f'"{n}"' for n in names) + "}"


def _parameter_fields(t: _Table) -> tuple[str, str]:
    """The model data's parameter fields (arrays per unit or per storage unit, then
    the scalars) and the statements that set their defaults, from the table."""
    arrays: dict[str, None] = {}
    scalars: list[str] = []
    sets = []
    for r in t.rows:
        if r["causality"] != "parameter":
            continue
        base = r["field"].split("[")[0]
        if "[" in r["field"]:
            arrays[base] = None
        else:
            scalars.append(base)
        sets.append(f"(m)->{r['field']} = {_start(r['start'])};")
    per_unit = ", ".join(f"{n}[N_UNITS]" for n in arrays if role_of_parameter(n) is None)
    lines = ["    /* per unit, in unit order */", f"    double {per_unit};"]
    # a role's own arrays, declared whether or not a unit has the role (model.c
    # loops over none then), with at least one entry
    for r, d in ROLE_PLANT.items():
        if d.parameters:
            size = d.count if r == "storage" else f"{d.count}_ARR"
            lines += [f"    /* per unit with the role {r} */",
                      f"    double {', '.join(f'{n}[{size}]' for n in d.parameters)};"]
    lines += ["    /* the microgrid's */", f"    double {', '.join(scalars)};"]
    return "\n".join(lines), " \\\n".join(f"    {x}" for x in sets)


def n_states(topology: Topology, dynamics: PlantDynamics | None = None) -> int:
    """The FMU's continuous states. The phasor plant: per unit its angle, filtered
    power, two limiter integrals and energy, per battery its SoC, and the PV filter
    and four energies. The detailed plant: per unit 16 (angle, filtered P and Q,
    the voltage and current controllers' integrals, filter current and voltage and
    line current in d and q, two limiter integrals, energy), per battery its SoC,
    and 14 (PV filter, PLL angle and integral, PV current, PCC voltage, the load's
    filtered voltage, six energies)."""
    model = models.of(dynamics or PlantDynamics())
    return model.n_states(len(topology.units), len(topology.storage))


def check_names(topology: Topology) -> None:
    """Refuse, in one line, a unit whose signal names collide with another signal's
    in any plant model (a unit named ``shed`` would make a second ``E_shed``,
    ``pll`` a second ``mu_pll`` in the detailed plant): a run's names must do for
    every plant that may replay it."""
    for m in models.MODELS:
        try:
            check_buildable(topology, m.dynamics(), states=False)
        except ValueError as exc:
            raise ValueError(f"{exc} (in the {m.name} plant)") from None


def check_buildable(topology: Topology, dynamics: PlantDynamics | None = None,
                    table: _Table | None = None, states: bool = True) -> None:
    """Refuse, in one line, a microgrid whose FMU cannot be generated: more states
    than the solver holds (unless ``states`` is false), or a unit whose signal names
    collide with another signal's (a unit named ``shed`` would make a second
    ``E_shed``). ``table``: its variable table, if the caller has built it already."""
    n = n_states(topology, dynamics)
    if states and n > MAX_STATES:
        model = models.of(dynamics or PlantDynamics())
        u, b, o = model.states
        one = max(k for k in range(1, MAX_STATES + 1) if model.n_states(k, 1) <= MAX_STATES)
        every = max(k for k in range(1, MAX_STATES + 1) if model.n_states(k, k) <= MAX_STATES)
        per = (f"{u} per unit, {b} per battery and {o} more: {one} units with one battery, "
               f"{every} if all are batteries")
        raise ValueError(f"a plant of {len(topology.units)} units ({len(topology.switched)} "
                         f"fuel cells, {len(topology.storage)} batteries) has {n} states, "
                         f"more than the FMU's solver holds ({MAX_STATES}: {per})")
    seen: dict[str, str] = {}
    for row in (table or _variables(topology, dynamics or PlantDynamics())).rows:
        if row["name"] in seen:
            raise ValueError(f"the FMU variable {row['name']} would be declared twice ("
                             f"{seen[row['name']]} and {row['description'][:60]}): rename the "
                             "unit whose name makes it")
        seen[row["name"]] = row["description"][:60]


def config_header(topology: Topology, dynamics: PlantDynamics | None = None,
                  source_dir: Path = FMU_SOURCE_DIR) -> str:
    """``config.h`` of the microgrid: ``plant/templates/config.h.in`` filled in with
    its unit counts, value references, variable table, parameter fields, defaults
    and names, and the model's own parts (``fmu/<model>/config.parts.in``)."""
    dynamics = dynamics or PlantDynamics()
    units, fcs, bats = topology.units, topology.switched, topology.storage
    t = _variables(topology, dynamics)
    check_buildable(topology, dynamics, t)
    count = n_states(topology, dynamics)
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
    ref = units.index(bats[0])  # the first storage unit carries the absolute angle
    weights = ["1"] * count
    weights[ref] = "0"   # the reference battery's absolute angle
    names = [u.name for u in units]
    switch, store = [-1] * len(units), [-1] * len(units)
    for f, u in enumerate(fcs):
        switch[units.index(u)] = f
    for b, u in enumerate(bats):
        store[units.index(u)] = b
    parameter_fields, parameter_defaults = _parameter_fields(t)
    values = dict(
        topology=", ".join(f"{u.name}: {u.kind}" for u in units),
        guid=guid(topology, dynamics), model_identifier=model_identifier(topology, dynamics),
        n_fc=len(fcs), n_bat=len(bats), ref=ref, unit_switch=", ".join(map(str, switch)),
        unit_store=", ".join(map(str, store)),
        switched_units=", ".join(str(units.index(u)) for u in fcs),
        storage_units=", ".join(str(units.index(u)) for u in bats),
        n_up=len(topology.having(role("up_time"))),
        n_up_arr=max(1, len(topology.having(role("up_time")))),
        up_time_units=", ".join(str(fcs.index(u)) for u in topology.having(role("up_time")))
        or "-1", vr_inputs=VR_INPUTS,
        vr_parameters=VR_PARAMETERS,
        vr_outputs=VR_OUTPUTS, value_references="\n".join(enum_rows), variables=var_block,
        error_weights=", ".join(weights), parameter_fields=parameter_fields,
        parameter_defaults=parameter_defaults, default_chi=repr(float(CHI_START)),
        names_p=_c_names(f"p_{n}" for n in names), names_chi=_c_names(f"chi_{n}" for n in names),
        names_p_min=_c_names(f"p_min_{n}" for n in names),
        names_p_max=_c_names(f"p_max_{n}" for n in names),
        names_x_0=_c_names(f"x_0_{b.name}" for b in bats),
        names_x_min=_c_names(f"x_min_{b.name}" for b in bats),
        names_x_max=_c_names(f"x_max_{b.name}" for b in bats),
        names_x=_c_names(f"X_{n}" for n in names),
        tau_names=", ".join(f"tau_{n}" for n in names),
        pin_depth=_c_number(PIN_DEPTH), limiter_active=_c_number(LIMITER_ACTIVE),
        up_time_tol=_c_number(UP_TIME_TOL))
    for name, part in _parts(model_name(dynamics), source_dir).items():
        values[name] = part.substitute(values)
    return CONFIG_TEMPLATE.substitute(values)


def write_sources(folder, topology: Topology, dynamics: PlantDynamics | None = None,
                  source_dir: Path = FMU_SOURCE_DIR) -> None:
    """Write ``config.h`` and ``modelDescription.xml`` of the microgrid into ``folder``
    (for the paper's: ``fmu/DroopMicrogrid``, by scripts/regenerate_fmu_sources.py)."""
    folder = Path(folder)
    (folder / "config.h").write_text(config_header(topology, dynamics, source_dir))
    (folder / "modelDescription.xml").write_text(model_description(topology, dynamics))
