"""The configuration reference (docs) lists exactly the keys ``droopmpc config`` prints,
with the defaults of the dataclasses and ranges the checks enforce."""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import MISSING, fields

import pytest
from cli_inprocess import droopmpc

from cosim.config import ConfigError, DataSettings, ExperimentConfig
from cosim.reference import LOAD_SKIPS, Key, keys, markdown
from microgrid import KINDS, Diesel, Topology, paper

PRINTED = tomllib.loads(droopmpc("config").stdout)
UNITS = {u["kind"]: u for u in PRINTED["microgrid"].pop("unit")}
# a kind the default microgrid has no unit of: an example unit's table, every field
# written out as droopmpc config writes a unit's
EXAMPLES = {"diesel": Topology((Diesel("D", p_min=0.1, p_max=1.0, c_Fru=0.05, c_Fru_lin=1.9,
                                       c_Fsw=0.4, up_time=2.0),
                                paper().unit("B"))).to_tables()[0]}
UNITS.update({k: v for k, v in EXAMPLES.items() if k not in UNITS})
assert set(UNITS) == set(KINDS), "every kind of unit needs an example table here"
RANGE = re.compile(r"^([\[(])(.+), (.+)([\])])$")


# the optional tables of [data]: absent from the defaults, so not printed; listed
# with the keys of their records
OPTIONAL = {f"data.{n}": {f.name for f in fields(cls)} for n, cls in DataSettings.TABLES.items()}
OPTIONAL["data.load"] -= set(LOAD_SKIPS)
# what each optional table needs beside the key probed
NEEDS = {"data.pv": {"pv": {"file": "pv.csv", "value_column": "P"}},
         "data.load": {"load": {"file": "load.csv", "value_column": "P"}},
         "data.pv_system": {"pv": {"file": "pv.csv", "value_column": "G",
                                   "quantity": "irradiance", "unit": "W/m2",
                                   "model": "pvwatts"},
                            "pv_system": {"latitude": 36.0, "longitude": -80.0}}}


def test_the_reference_lists_exactly_the_keys_droopmpc_config_prints():
    listed: dict[str, set[str]] = {}
    for k in keys():
        listed.setdefault(k.section, set()).add(k.name)
    printed = {s: set(t) for s, t in PRINTED.items()}
    printed |= {f"microgrid.unit ({kind})": set(t) for kind, t in UNITS.items()}
    for kind in EXAMPLES:   # not printed by default: the record's fields
        assert printed[f"microgrid.unit ({kind})"] == {"kind", *(f.name for f in
                                                                 fields(KINDS[kind]))}
    assert {s: v for s, v in listed.items() if s not in OPTIONAL} == printed
    assert {s: v for s, v in listed.items() if s in OPTIONAL} == OPTIONAL
    # a configuration that sets them prints them as its tables
    text = ExperimentConfig.from_dict({"data": NEEDS["data.pv_system"]}).to_toml()
    assert set(tomllib.loads(text)["data"]["pv_system"]) == OPTIONAL["data.pv_system"]


def test_the_defaults_are_those_printed():
    for k in keys():
        if k.section in OPTIONAL:
            continue  # not printed by default; its defaults are the record's
        table = UNITS[k.kind] if k.kind else PRINTED[k.section]
        if k.default is MISSING:
            continue  # a required unit key: the printed value is the paper's unit's
        printed = table[k.name]
        want = list(k.default) if isinstance(k.default, tuple) else k.default
        assert printed == want, (k.section, k.name)
    assert "| `gamma` | 1 | `0.2` | (0, 1] |" in markdown()


def _config(k: Key, value) -> ExperimentConfig:
    if k.kind:
        units = [dict(u) for u in UNITS.values()]
        next(u for u in units if u["kind"] == k.kind)[k.name] = value
        return ExperimentConfig.from_dict({"microgrid": {"unit": units}})
    if k.section in OPTIONAL:
        data = {t: dict(v) for t, v in NEEDS[k.section].items()}
        data[k.section[5:]][k.name] = value
        return ExperimentConfig.from_dict({"data": data})
    return ExperimentConfig.from_dict({k.section: {k.name: value}})


def _end(k: Key, text: str) -> float:
    if text in ("inf", "-inf"):
        return float(text)
    try:
        return float(text)
    except ValueError:  # another key of the same table: its default
        table = UNITS[k.kind] if k.kind else PRINTED[k.section]
        return float(table[text])


INTEGER = {"J", "n_scenarios", "seed", "threads", "windows", "bootstrap_seed", "delta_0"}
NUMERIC = [k for k in keys() if RANGE.match(k.range)]


@pytest.mark.parametrize("k", NUMERIC, ids=[f"{k.section}.{k.name}" for k in NUMERIC])
def test_a_value_just_outside_the_documented_range_is_refused(k):
    opening, lo_text, hi_text, closing = RANGE.match(k.range).groups()
    lo, hi = _end(k, lo_text), _end(k, hi_text)
    step = (lambda v: 1) if k.name in INTEGER else (lambda v: max(abs(v), 1.0) * 1e-6)
    for end, outside, closed in ((lo, lo - step(lo), opening == "["),
                                 (hi, hi + step(hi), closing == "]")):
        if math.isinf(end):
            continue
        value = round(outside) if k.name in INTEGER else outside
        with pytest.raises(ConfigError):
            _config(k, value)
        if not closed:  # the open end itself is refused as well
            with pytest.raises(ConfigError):
                _config(k, round(end) if k.name in INTEGER else end)
    inside = (k.default if k.default is not MISSING else
              NEEDS[k.section][k.section[5:]][k.name] if k.section in OPTIONAL else
              UNITS[k.kind][k.name])
    _config(k, inside)
