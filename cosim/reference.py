"""The configuration reference: every key of an experiment TOML with its unit,
default, allowed range and meaning.

The keys and their defaults are read from the settings dataclasses
(:func:`cosim.config.sections` and the unit records of :data:`microgrid.KINDS`),
the plant's units, ranges and descriptions from the FMU's declarations
(:mod:`plant.parameters`), a controller's keys from its own declaration
(:class:`controller.registry.Section`). What is written here is the rest: each other key's
unit, its range as the checks enforce it and its meaning. ``tests/test_reference.py``
holds the two together: the keys listed are exactly those ``droopmpc config``
prints, and every range is probed against the checks (values just outside are
refused, the default inside is taken).

A range is ``[lo, hi]`` with ``(`` or ``)`` for an open end; an end is a number,
``inf``, or another key of the same table (its default is used when probing).
``choice: a | b`` lists the allowed strings; ``-`` means no range applies.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, fields

from controller.registry import registry
from microgrid import KINDS
from plant.parameters import PlantDynamics, unit_parameters

from .config import DataSettings, ExperimentConfig, configurations, sections

UNIT_SECTION = "microgrid.unit"
# the keys of a PV file that a load file does not have
LOAD_SKIPS = ("model", "p_peak", "clear_sky_column", "temperature_column", "wind_column",
              "dni_column", "dhi_column")  # a unit table's keys: section "microgrid.unit (<kind>)"


@dataclass(frozen=True)
class Key:
    """One key of the reference: where it lives, its unit, range and meaning."""

    section: str      # "run", ..., or "microgrid.unit (fc)" for a unit table's key
    name: str
    default: object   # MISSING where a unit table must give it
    unit: str
    range: str
    meaning: str

    @property
    def kind(self) -> str | None:
        """The unit kind of a unit table's key (``fc``, ``battery``), else None."""
        return self.section[len(UNIT_SECTION) + 2:-1] if self.section.startswith(
            UNIT_SECTION) else None


# unit, range, meaning of each key the FMU's declarations do not describe
_TEXT: dict[str, dict[str, tuple[str, str, str]]] = {
    "run": {
        "hours": ("h", "(0, 87600]", "Length of a run, a whole number of MPC intervals "
                  "inside the data (the shipped irradiance spans 2011-2013)"),
        "comm_step": ("s", "[0.01, 86400]", "Plant communication step: the master holds "
                      "the FMU's inputs over it; must divide the MPC interval"),
        "fine_step": ("s", "[0.001, comm_step]", "Communication step right after each MPC "
                      "update, to record the transient"),
        "fine_window": ("s", "[0, 86400]", "How long after an update the fine step is used"),
    },
    "microgrid": {
        "p_PV_min": ("pu", "[0, p_PV_max)", "Lower PV power limit, eq. (1)"),
        "p_PV_max": ("pu", "(p_PV_min, inf)", "Upper PV power limit, eq. (1)"),
        "mu_min": ("rad/s", "(-inf, 0]", "Lower bound of the frequency deviation, eq. (13)"),
        "mu_max": ("rad/s", "[0, inf)", "Upper bound of the frequency deviation, eq. (13)"),
        "chi_min": ("rad/(s pu)", "(0, chi_max]", "Smallest droop gain, eq. (12)"),
        "chi_max": ("rad/(s pu)", "[chi_min, inf)", "Largest droop gain, eq. (12)"),
        "chi_fixed": ("rad/(s pu)", "[chi_min, chi_max]", "Every unit's gain in the fixed "
                      "configuration"),
        "c_PV": ("1", "[0, inf)", "Weight of PV curtailment, c''_PV of eq. (17)"),
        "gamma": ("1", "(0, 1]", "Weight of the worst case against the best case in the "
                  "minmax cost, eq. (18)"),
        "J": ("steps", "[1, 48]", "MPC horizon; J steps of dT may not exceed one day"),
        "dT": ("h", "(0, 24]", "MPC interval; must divide 24 h (the forecasts' season)"),
    },
    "data": {
        "start": ("date", "train_days after the data's start to their end",
                  "First instant of a run, local standard time at the PV site; the "
                  "forecasts train on the train_days before it"),
        "load_scale": ("1", "(0, 100]", "Factor on the shipped load profile (pu of the 10 kW "
                       "base)"),
        "p_PV_peak": ("pu", "(0, 100]", "Shipped irradiance: PV power at 1000 W/m2"),
        "base_kW": ("kW", "(0, 1000000]", "The study's base power: a file's kW, W and MW "
                    "values are divided by it"),
        "utc_offset": ("-", "empty or +HH:MM", "The run's clock (start and simulated time); "
                       "empty: the PV site's standard time (UTC-7 for the shipped data, the "
                       "PV file's zone otherwise)"),
    },
    "data.pv": {
        "file": ("-", "a CSV (.csv, .csv.gz) or Parquet file", "The PV series; a relative "
                 "path is found beside the configuration file"),
        "value_column": ("-", "a column of the file", "Column of the values"),
        "time_column": ("-", "a column of the file", "ISO 8601 times, or a Parquet timestamp "
                        "column; regular steps of 1 min to 1 h"),
        "time_zone": ("-", "empty, an IANA zone, UTC or +HH:MM", "Zone of times written "
                      "without an offset (local clock time, daylight saving placed by order);"
                      " empty: every time carries its offset"),
        "quantity": ("-", "choice: power | irradiance", "What the values are"),
        "unit": ("-", "choice: pu | W | kW | MW | W/m2", "Power in pu or in W, kW, MW of "
                 "base_kW; irradiance in W/m2"),
        "scale": ("1", "(0, 1000000]", "Factor on the values, after the unit"),
        "max_gap_minutes": ("min", "[0, 10080]", "Longest gap (missing rows or empty cells) "
                            "filled by linear interpolation; a longer one is refused"),
        "stamp": ("-", "choice: instant | start | end", "A value is the instant's, or the "
                  "mean over the step its time opens (start) or closes (end)"),
        "align": ("-", "choice: instant | day_of_year", "Read at the simulated instant, or "
                  "at the same day of year and time of day of a one-year profile"),
        "model": ("-", "choice: linear | pvwatts", "Irradiance to PV power: p_peak G / 1000, "
                  "or pvlib's PVWatts model of [data.pv_system]"),
        "p_peak": ("pu", "(0, 100]", "Linear model: PV power at 1000 W/m2"),
        "clear_sky_column": ("-", "empty or a column", "Clear-sky irradiance: the forecasts "
                             "set PV to zero where it is 0"),
        "temperature_column": ("-", "empty or a column", "pvwatts: air temperature, deg C "
                               "(without it the cell is at 25 deg C)"),
        "wind_column": ("-", "empty or a column", "pvwatts: wind speed, m/s (without it "
                        "1 m/s)"),
        "dni_column": ("-", "empty or a column", "pvwatts: beam irradiance, W/m2 (without it "
                       "and dhi_column: Erbs from GHI)"),
        "dhi_column": ("-", "empty or a column", "pvwatts: diffuse irradiance, W/m2"),
    },
    "data.pv_system": {
        "latitude": ("deg", "[-90, 90]", "Site latitude, north positive"),
        "longitude": ("deg", "[-180, 180]", "Site longitude, east positive"),
        "altitude": ("m", "[-500, 9000]", "Site altitude"),
        "tilt": ("deg", "[0, 90]", "Module tilt from horizontal"),
        "azimuth": ("deg", "[0, 360]", "Module azimuth, east of north (180: south)"),
        "dc_kW": ("kW", "(0, 1000000]", "DC rating at 1000 W/m2 and 25 deg C"),
        "ac_kW": ("kW", "(0, 1000000]", "Inverter AC rating"),
        "gamma_pdc": ("1/K", "[-0.02, 0]", "Temperature coefficient of DC power"),
        "losses_percent": ("%", "[0, 99]", "PVWatts system losses"),
        "eta_inverter": ("1", "[0.5, 1]", "Inverter nominal efficiency"),
        "albedo": ("1", "[0, 1]", "Ground reflectance"),
    },
    "forecast": {
        "n_scenarios": ("1", "[1, 100000]", "ARIMA scenarios drawn for the forecast "
                        "intervals"),
        "train_days": ("d", "[2.1, 365]", "Length of the history the forecast models "
                       "are fitted on"),
        "seed": ("1", "[0, 9223372036854775807]", "Seed of the scenario draws (the window's "
                 "start enters it too)"),
    },
    "solver": {
        "backend": ("-", "choice: scip | bonmin | gurobi", "Solver of Problem 1"),
        "formulation": ("-", "choice: shares | paper", "Statement of the droop sharing: "
                        "the exact convex projection or the paper's bilinear form"),
        "time_limit": ("s", "(0, inf)", "Time limit per solve; a solve cut short applies "
                       "its best point if it is robustly feasible"),
        "gap": ("1", "[0, 1]", "Relative optimality gap that counts as optimal"),
        "soft_penalty": ("1", "(0, inf)", "Exact L1 penalty on softened bounds in the "
                         "fallback problem"),
        "shed_penalty": ("1", "(0, inf)", "Penalty on unserved load in the fallback "
                         "problem"),
        "threads": ("1", "[1, 64]", "Solver threads"),
        "warm_start": ("-", "choice: true | false", "Give the previous plan to the solver "
                       "as a partial start"),
        "tie_break": ("-", "choice: true | false", "Apply a Pareto robustly optimal plan "
                      "among the optima with the same FC commitment"),
        "options": ("-", "-", "A table of options passed to the backend, checked by it; "
                    "settings known to crash SCIP are refused "
                    "(controller.backends.SCIP_CRASHES: presolving/maxrounds = 0)"),
    },
    "campaign": {
        "start": ("date", "a whole minute inside the data", "Start of the first window"),
        "windows": ("1", "[1, 10000]", "Number of windows"),
        "window_hours": ("h", "(0, 87600]", "Length of each window, a whole number of MPC "
                         "intervals"),
        "stride_hours": ("h", "(0, 87600]", "Time from one window's start to the next, a "
                         "whole number of minutes"),
        "configurations": ("-", "list of the registered configurations",
                           "The configurations run in every window"),
        "bootstrap_seed": ("1", "[0, 9223372036854775807]", "Seed of the bootstrap "
                           "resampling of the summary's intervals"),
        "starts": ("-", "list of distinct whole-minute dates", "One window at each start "
                   "(months, chosen events), in place of start, windows and stride_hours"),
    },
}

_UNITS: dict[str, tuple[str, str, str]] = {
    "name": ("-", "a letter and up to 15 letters or digits; not PV or L",
             "Names the unit's signals (u_F1, chi_F1, ...)"),
    "c_Fru": ("1", "[0, inf)", "Cost of running, eq. (16)"),
    "c_Fru_lin": ("1/pu", "[0, inf)", "Cost per pu of power, eq. (16)"),
    "c_Fsw": ("1", "[0, inf)", "Cost of a switch on or off, eq. (15)"),
    "delta_0": ("-", "[0, 1]", "On (1) or off (0) before the first MPC step"),
    "c_B": ("1/pu^2", "[0, inf)", "Cost per pu squared of battery power, eq. (17)"),
}
# limits whose range the MPC's own check narrows further than the FMU's declaration
_UNIT_RANGES = {
    ("fc", "p_min"): "(0, p_max)",
    ("fc", "p_max"): "(p_min, 10]",
    ("diesel", "p_min"): "(0, p_max)",
    ("diesel", "p_max"): "(p_min, 10]",
    ("diesel", "up_time"): "(0, 24]",
    ("battery", "p_min"): "[-10, 0)",
    ("battery", "p_max"): "(0, 10]",
    ("battery", "x_min"): "(0, x_max)",
    ("battery", "x_max"): "(x_min, 1000]",
    ("battery", "x_0"): "[x_min, x_max]",
}


def _from_declared(d, meaning: str) -> tuple[str, str, str]:
    """Unit, range and meaning of a key the FMU declares (plant.parameters.Declared)."""
    return d.unit, f"[{d.lo:g}, {d.hi:g}]", meaning


def _plant_unit(kind: type, name: str) -> tuple[str, str, str] | None:
    """Unit, range and meaning of a unit table's key as the FMU declares it."""
    d = unit_parameters(kind).get(name)
    if d is None:
        return None
    text = d.description.replace("{unit}", "the unit").replace("{name}", "<name>")
    return _from_declared(d, text[:1].upper() + text[1:])


def keys() -> list[Key]:
    """Every key of an experiment TOML, section by section, then the unit tables'."""
    cfg = ExperimentConfig()
    out: list[Key] = []
    declared = PlantDynamics.declared()
    own = registry().sections
    for section, cls in sections().items():
        value = cfg.section(section)
        for f in fields(cls):
            if section == "data" and f.name in DataSettings.TABLES:
                continue  # its own table, listed below
            if section == "plant":
                d = declared[f.name]
                unit, rng, meaning = _from_declared(d, d.description)
            elif section in own:
                unit, rng, meaning = own[section].keys[f.name]
            else:
                unit, rng, meaning = _TEXT[section][f.name]
            if (section, f.name) == ("campaign", "configurations"):
                rng = "list of: " + " | ".join(configurations())
            out.append(Key(section, f.name, getattr(value, f.name), unit, rng, meaning))
    for name, cls in DataSettings.TABLES.items():
        section = f"data.{name}"
        text = _TEXT["data.pv" if name == "load" else section]
        for f in fields(cls):
            if name == "load" and f.name in LOAD_SKIPS:
                continue
            unit, rng, meaning = text[f.name]
            if name == "load" and f.name in ("quantity", "unit"):
                rng = {"quantity": "choice: power", "unit": "choice: pu | W | kW | MW"}[f.name]
            out.append(Key(section, f.name, f.default, unit, rng,
                           meaning.replace("The PV series", "The load series")))
    for kind_name, kind in KINDS.items():
        where = f"{UNIT_SECTION} ({kind_name})"
        out.append(Key(where, "kind", kind_name, "-", f"choice: {' | '.join(KINDS)}",
                       "The unit's record type"))
        for f in sorted(fields(kind), key=lambda f: f.name != "name"):
            unit, rng, meaning = _plant_unit(kind, f.name) or _UNITS[f.name]
            rng = _UNIT_RANGES.get((kind_name, f.name), rng)
            out.append(Key(where, f.name, f.default, unit, rng, meaning))
    return out


def _cell(v: object) -> str:
    if v is MISSING:
        return "required"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, tuple):
        return "[" + ", ".join(f'"{x}"' for x in v) + "]"
    if isinstance(v, dict):
        return "{}" if not v else str(v)
    return f"{v:g}" if isinstance(v, float) else str(v)


def markdown() -> str:
    """The reference as Markdown tables, one per section and unit kind."""
    lines: list[str] = []
    section = None
    for k in keys():
        if k.section != section:
            section = k.section
            title = (f"`[[{UNIT_SECTION}]]` with `kind = \"{k.kind}\"`" if k.kind
                     else f"`[{section}]`")
            lines += ["", f"### {title}", "", "| key | unit | default | range | meaning |",
                      "|---|---|---|---|---|"]
        rng = k.range.replace("|", "\\|")
        lines.append(f"| `{k.name}` | {k.unit} | `{_cell(k.default)}` | {rng} | "
                     f"{k.meaning} |")
    return "\n".join(lines).lstrip() + "\n"
