"""The signal map (plant.signalmap): register words against their closed forms (IEEE
754 bytes, two's complement, the orders), value round trips within the register's
quantisation, the shipped maps for their microgrids, and each refusal in one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.config import ExperimentConfig
from microgrid import paper
from plant.signalmap import DTYPES, ORDERS, Register, SignalMap, SignalMapError, needs

ROOT = Path(__file__).parent.parent
PAPER_MAP = ROOT / "examples" / "bench" / "paper.toml"


@pytest.mark.parametrize("dtype, value, byte_order, word_order, words", [
    ("float32", 1.0, "big", "big", (0x3F80, 0x0000)),        # IEEE 754: 0x3F800000
    ("float32", 1.0, "big", "little", (0x0000, 0x3F80)),
    ("float32", 1.0, "little", "big", (0x803F, 0x0000)),
    ("float32", -2.5, "big", "big", (0xC020, 0x0000)),       # 0xC0200000
    ("int16", -1, "big", "big", (0xFFFF,)),
    ("int16", 258, "little", "big", (0x0201,)),              # 0x0102, bytes swapped
    ("uint16", 65535, "big", "big", (0xFFFF,)),
    ("int32", -2, "big", "big", (0xFFFF, 0xFFFE)),
    ("uint32", 0x12345678, "big", "little", (0x5678, 0x1234)),
    ("uint32", 0x12345678, "little", "little", (0x7856, 0x3412)),
])
def test_register_words_are_the_closed_forms(dtype, value, byte_order, word_order, words):
    r = Register("p_F", 0, dtype=dtype, byte_order=byte_order, word_order=word_order)
    assert r.encode(value) == words
    assert r.decode(words) == value


@pytest.mark.parametrize("dtype", [d for d in DTYPES if d != "bool"])
@pytest.mark.parametrize("byte_order", ORDERS)
@pytest.mark.parametrize("word_order", ORDERS)
def test_a_value_comes_back_within_the_registers_quantisation(dtype, byte_order, word_order):
    scale, offset = (0.001, 0.5) if dtype != "float32" else (1.0, 0.0)
    r = Register("u_F", 7, dtype=dtype, scale=scale, offset=offset, byte_order=byte_order,
                 word_order=word_order)
    lo, hi = r.holds()
    rng = np.random.default_rng(3)
    for v in rng.uniform(max(lo, -10.0), min(hi, 10.0), 200):
        back = r.decode(r.encode(float(v)))
        tol = scale / 2 * (1 + 1e-9) if dtype != "float32" else abs(v) * 2.0**-24
        assert abs(back - v) <= tol, (v, back)


def test_a_value_the_register_cannot_hold_is_refused():
    r = Register("x_B", 0, dtype="uint16", scale=0.0001)
    with pytest.raises(SignalMapError, match=r"x_B = 7.0 is outside what its uint16 register "
                                             r"holds at scale 0.0001: \[0, 6.5535\]"):
        r.encode(7.0)


def test_the_shipped_maps_serve_their_microgrids():
    m = SignalMap.load(PAPER_MAP, paper())
    assert set(m.registers) == set(needs(paper()))
    four = ExperimentConfig.from_toml(ROOT / "examples" / "four_units.toml").topology
    assert set(SignalMap.load(ROOT / "examples" / "bench" / "four_units.toml",
                              four).registers) == set(needs(four))


def test_a_microgrid_with_another_role_needs_its_signals():
    """The diesel set's run timer is a measurement the controller needs."""
    diesel = ExperimentConfig.from_toml(ROOT / "examples" / "diesel.toml").topology
    with pytest.raises(SignalMapError) as err:
        SignalMap.load(ROOT / "examples" / "bench" / "four_units.toml", diesel)
    assert "lacks" in str(err.value) and "which the controller" in str(err.value)


def _with(tmp_path, old: str, new: str) -> Path:
    text = PAPER_MAP.read_text()
    assert old in text, old
    path = tmp_path / "map.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old, new, message", [
    ('name = "u_PV"', 'name = "u_PVX"', "lacks u_PV, the PV curtailment setpoint (pu), "
                                          "which the controller writes"),
    ("scale = 0.001", "scale = 0", "[[signal]] 1 (p_F): scale = 0 must be a nonzero number"),
    ("scale = 0.0001", "scale = 0.00001", "x_B: uint16 at scale 1e-05 and offset 0 holds "
                                          "[0, 0.65535] pu.h; it must hold [0, 3] pu.h"),
    ('kind = "holding"', 'kind = "input"', "u_F is written by the controller, but an input "
                                           "register is read-only"),
    ('address = 1\n', 'address = 0\n', "overlap"),
    ('dtype = "int16"', 'dtype = "int32"', "overlap"),
    ('dtype = "bool"', 'dtype = "int16"', 'a coil holds one bit: dtype = "bool"'),
    ("address = 100\n", "address = 70000\n", "address = 70000 must be an integer in "
                                             "[0, 65535]"),
    ('kind = "input"', 'kind = "inputs"', "kind = 'inputs' must be one of holding, input, "
                                          "coil, discrete"),
    ("scale = 0.001", 'scale = "0.001"', "scale = '0.001' must be a number"),
    ("scale = 0.001", "scale = 0.001\nunit = \"pu\"", "unknown key(s) unit"),
])
def test_a_map_the_controller_cannot_use_is_refused_in_one_line(tmp_path, old, new, message):
    with pytest.raises(SignalMapError) as err:
        SignalMap.load(_with(tmp_path, old, new), paper())
    text = str(err.value)
    assert text.startswith("signal map ") and "\n" not in text
    assert message in text, text


def test_a_signal_mapped_twice_or_unknown_is_refused(tmp_path):
    text = PAPER_MAP.read_text()
    twice = tmp_path / "twice.toml"
    twice.write_text(text + '\n[[signal]]\nname = "mu"\naddress = 500\nkind = "input"\n'
                            'dtype = "int16"\nscale = 0.01\n')
    with pytest.raises(SignalMapError, match="mu is mapped twice"):
        SignalMap.load(twice, paper())
    extra = tmp_path / "extra.toml"
    extra.write_text(text + '\n[[signal]]\nname = "p_G"\naddress = 500\nkind = "input"\n'
                            'dtype = "int16"\nscale = 0.01\n')
    with pytest.raises(SignalMapError, match="p_G is no signal of this microgrid"):
        SignalMap.load(extra, paper())
