"""The configuration reference (docs) lists exactly the keys ``droopmpc config`` prints,
with the defaults of the dataclasses and ranges the checks enforce."""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import MISSING

import pytest
from cli_inprocess import droopmpc

from cosim.config import ConfigError, ExperimentConfig
from cosim.reference import Key, keys, markdown

PRINTED = tomllib.loads(droopmpc("config").stdout)
UNITS = {u["kind"]: u for u in PRINTED["microgrid"].pop("unit")}
RANGE = re.compile(r"^([\[(])(.+), (.+)([\])])$")


def test_the_reference_lists_exactly_the_keys_droopmpc_config_prints():
    listed: dict[str, set[str]] = {}
    for k in keys():
        listed.setdefault(k.section, set()).add(k.name)
    printed = {s: set(t) for s, t in PRINTED.items()}
    printed |= {f"microgrid.unit ({kind})": set(t) for kind, t in UNITS.items()}
    assert listed == printed


def test_the_defaults_are_those_printed():
    for k in keys():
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
    _config(k, k.default if k.default is not MISSING else UNITS[k.kind][k.name])
