"""Where a plant's signals sit in a device's Modbus registers: the signal map.

A plant on a bench (converters behind a PLC, a real-time simulator) is reached
through registers, not through an FMU's value references. The map names, for
every signal the closed loop reads or writes, its register: the address, the
register kind, the data type, the scale and offset from the register's raw
integer (or float) to the engineering value in the plant's own units (pu, pu h,
rad/s, s), and the byte and word order. The signals are the FMU's names
(``p_F``, ``x_B``, ``u_F``, ``chi_B``, ``delta_F``, ``mu``, ...), so one map
serves a lab's devices and the project's virtual lab alike.

A map is a TOML file of ``[[signal]]`` tables:

    [[signal]]
    name = "x_B"          # the battery's state of charge, pu h
    address = 100
    kind = "input"        # holding | input | coil | discrete
    dtype = "uint16"      # int16 | uint16 | int32 | uint32 | float32 (bool for coils)
    scale = 0.0001        # value = raw * scale + offset
    offset = 0.0
    byte_order = "big"    # within a register: big (Modbus' own) or little
    word_order = "big"    # of a 32-bit value's two registers: big (high first)

:meth:`SignalMap.load` refuses in one line, before anything connects, a map a
controller of the microgrid cannot work with: a signal it needs and the map
lacks, a written signal in a read-only kind, a scale of 0, a data type that
cannot hold the signal's range at that scale, two signals in overlapping
registers, an unknown key or value. :meth:`Register.encode` and
:meth:`Register.decode` turn values into register words and back.
"""

from __future__ import annotations

import math
import struct
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from microgrid import Topology
from microgrid.roles import SWITCHED

from .parameters import INPUTS

KINDS = ("holding", "input", "coil", "discrete")
WRITABLE = ("holding", "coil")       # Modbus' input registers and discrete inputs are read-only
BIT_KINDS = ("coil", "discrete")
ORDERS = ("big", "little")
# data type -> (registers, struct code of its big-endian bytes, least, greatest raw value)
DTYPES = {
    "int16": (1, ">h", -2**15, 2**15 - 1),
    "uint16": (1, ">H", 0, 2**16 - 1),
    "int32": (2, ">i", -2**31, 2**31 - 1),
    "uint32": (2, ">I", 0, 2**32 - 1),
    "float32": (2, ">f", -3.4028234663852886e38, 3.4028234663852886e38),
    "bool": (1, "", 0, 1),
}
MAX_ADDRESS = 65535


class SignalMapError(ValueError):
    """A map a controller cannot work with; the message names the file and signal."""


def read_toml(path: Path, what: str, error: type[Exception]) -> dict:
    """The TOML file ``path`` (a ``what``: "signal map", "bench file", ...), or
    ``error`` in one line naming it when it cannot be read or is not TOML."""
    try:
        return tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise error(f"{what} {path}: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{what} {path} is not TOML: {exc}") from None


@dataclass(frozen=True)
class Need:
    """A signal the closed loop needs of the plant: read or written, and the range
    of its engineering value (the register must hold all of it)."""

    name: str
    access: str          # "read" | "write"
    lo: float
    hi: float
    unit: str
    meaning: str
    required: bool = True   # False: used where the bench has it (the plant's clock)


def needs(topology: Topology) -> dict[str, Need]:
    """Every signal a controller of ``topology`` reads (the measurements) or writes
    (setpoints, gains, on/off bits), with the range its register must hold: the
    FMU's declared input ranges for the written ones, physical bounds for the
    measured ones."""
    u, pv = INPUTS["u"], INPUTS["w_PV"]
    out: dict[str, Need] = {}

    def add(name, access, lo, hi, unit, meaning):
        out[name] = Need(name, access, lo, hi, unit, meaning)

    for U in topology.units:
        chi = INPUTS["chi_switched" if U.has(SWITCHED) else "chi_storage"]
        add(f"p_{U.name}", "read", u.lo, u.hi, "pu", f"{U.name}'s active power")
        add(f"u_{U.name}", "write", u.lo, u.hi, "pu", f"{U.name}'s power setpoint")
        add(f"chi_{U.name}", "write", 0.0, chi.hi, "rad/(s.pu)", f"{U.name}'s droop gain")
        if U.has(SWITCHED):
            add(f"delta_{U.name}", "write", 0.0, 1.0, "-", f"{U.name}'s on/off bit")
    for role in topology.roles:
        s = role.state
        if s.source is None:
            continue
        for U in topology.having(role):
            hi = (getattr(U, "x_max", 1000.0) if s.source == "x" else 1e7)
            add(f"{s.source}_{U.name}", "read", 0.0, hi,
                "pu.h" if s.source == "x" else "s", f"{U.name}'s {s.meaning}")
    add("mu", "read", -100.0, 100.0, "rad/s", "the PCC frequency deviation")
    add("w_PV", "read", 0.0, pv.hi, "pu", "the available PV power")
    add("w_L", "read", 0.0, INPUTS["w_L"].hi, "pu", "the load")
    add("u_PV", "write", 0.0, INPUTS["u_PV"].hi, "pu", "the PV curtailment setpoint")
    # a real-time simulator's clock and the controller's commit counter: with both,
    # the controller steps on the plant's time and a virtual lab can hold each
    # interval's boundary until the step's writes are complete (cosim.bench)
    out["t"] = Need("t", "read", 0.0, 4.0e8, "s", "the plant's clock", False)
    out["step"] = Need("step", "write", 0.0, 1.0e6, "-",
                       "the number of steps the controller has committed", False)
    return out


@dataclass(frozen=True)
class Register:
    """One signal's register(s); ``value = raw * scale + offset``."""

    name: str
    address: int
    kind: str = "holding"
    dtype: str = "float32"
    scale: float = 1.0
    offset: float = 0.0
    byte_order: str = "big"
    word_order: str = "big"
    node: str = ""        # its OPC UA node id; "" is the virtual lab's ns=2;s=<name>

    @property
    def node_id(self) -> str:
        """The OPC UA node id of the signal."""
        return self.node or f"ns=2;s={self.name}"

    @property
    def words(self) -> int:
        """How many consecutive 16-bit registers (or bits) it takes."""
        return DTYPES[self.dtype][0]

    def holds(self) -> tuple[float, float]:
        """The least and greatest engineering value its raw type can carry."""
        _, _, lo, hi = DTYPES[self.dtype]
        a, b = lo * self.scale + self.offset, hi * self.scale + self.offset
        return min(a, b), max(a, b)

    def raw(self, value: float) -> float:
        """The raw number for ``value``: an integer type rounds it to its step."""
        r = (value - self.offset) / self.scale
        return r if self.dtype == "float32" else round(r)

    def encode(self, value: float) -> tuple[int, ...]:
        """The register words (0..65535) of ``value``; a coil or discrete input gives
        (0,) or (1,). Refuses a value the register cannot hold."""
        if self.dtype == "bool":
            if value not in (0, 1):
                raise SignalMapError(f"{self.name} = {value!r} is not 0 or 1")
            return (int(value),)
        lo, hi = self.holds()
        if not (math.isfinite(value) and lo <= value <= hi):
            raise SignalMapError(f"{self.name} = {value!r} is outside what its {self.dtype} "
                                 f"register holds at scale {self.scale:g}: [{lo:g}, {hi:g}]")
        data = struct.pack(DTYPES[self.dtype][1], self.raw(value))
        words = [data[i:i + 2] for i in range(0, len(data), 2)]  # high word first
        if self.word_order == "little":
            words.reverse()
        if self.byte_order == "little":
            words = [w[::-1] for w in words]
        return tuple(int.from_bytes(w, "big") for w in words)

    def decode(self, words) -> float:
        """The engineering value of the register words (as :meth:`encode` gives them)."""
        words = list(words)
        if len(words) != self.words or any(not 0 <= int(w) <= 0xFFFF for w in words):
            raise SignalMapError(f"{self.name}: {words!r} are not {self.words} register "
                                 "word(s) of 0..65535")
        if self.dtype == "bool":
            return float(bool(words[0]))
        parts = [int(w).to_bytes(2, "big") for w in words]
        if self.byte_order == "little":
            parts = [p[::-1] for p in parts]
        if self.word_order == "little":
            parts.reverse()
        raw = struct.unpack(DTYPES[self.dtype][1], b"".join(parts))[0]
        return raw * self.scale + self.offset


@dataclass(frozen=True)
class SignalMap:
    """The registers of every signal, by name."""

    registers: dict[str, Register]

    @classmethod
    def load(cls, path: str | Path, topology: Topology) -> SignalMap:
        """The map of the TOML file ``path`` for ``topology``, checked (module
        docstring); SignalMapError in one line naming the file otherwise."""
        path = Path(path)
        data = read_toml(path, "signal map", SignalMapError)
        try:
            return cls.from_dict(data, topology)
        except SignalMapError as exc:
            raise SignalMapError(f"signal map {path}: {exc}") from None

    def has(self, name: str) -> bool:
        return name in self.registers

    def mapped(self, topology: Topology, access: str) -> tuple[str, ...]:
        """The signals of ``topology`` the map holds that the controller reads
        (``access = "read"``) or writes (``"write"``), the commit counter ``step``
        apart: the plant's own inputs and outputs."""
        return tuple(n for n, w in needs(topology).items()
                     if w.access == access and n in self.registers and n != "step")

    @classmethod
    def from_dict(cls, data: dict, topology: Topology, other: tuple[str, ...] = ()
                  ) -> SignalMap:
        """The map of a parsed TOML file's ``[[signal]]`` tables; ``other``: the
        file's other tables, which belong to its reader (plant.bench)."""
        extra = sorted(set(data) - {"signal", *other})
        if extra:
            raise SignalMapError(f"unknown key(s) {', '.join(extra)}; a map holds "
                                 "[[signal]] tables")
        tables = data.get("signal", [])
        if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
            raise SignalMapError("[[signal]] must be an array of tables")
        regs = [_register(i, t) for i, t in enumerate(tables, 1)]
        by_name: dict[str, Register] = {}
        for r in regs:
            if r.name in by_name:
                raise SignalMapError(f"{r.name} is mapped twice")
            by_name[r.name] = r
        want = needs(topology)
        for n in want.values():
            r = by_name.get(n.name)
            if r is None and not n.required:
                continue
            if r is None:
                raise SignalMapError(f"lacks {n.name}, {n.meaning} ({n.unit}), which the "
                                     f"controller {'reads' if n.access == 'read' else 'writes'}")
            _fits(r, n)
        unknown = sorted(set(by_name) - set(want))
        if unknown:
            raise SignalMapError(f"{unknown[0]} is no signal of this microgrid (its signals: "
                                 f"{', '.join(want)})")
        _no_overlap(regs)
        return cls(by_name)


def _register(i: int, t: dict) -> Register:
    where = f"[[signal]] {i}" + (f" ({t['name']})" if isinstance(t.get("name"), str) else "")
    known = {f.name: f for f in fields(Register)}
    bad = sorted(set(t) - set(known))
    if bad:
        raise SignalMapError(f"{where}: unknown key(s) {', '.join(bad)}; allowed: "
                             f"{', '.join(known)}")
    for key in ("name", "address"):
        if key not in t:
            raise SignalMapError(f"{where} needs {key}")
    for key, v in t.items():
        text = key in ("name", "kind", "dtype", "byte_order", "word_order", "node")
        ok = isinstance(v, str) if text else (isinstance(v, int | float)
                                              and not isinstance(v, bool))
        if not ok:
            raise SignalMapError(f"{where}: {key} = {v!r} must be "
                                 f"{'a string' if text else 'a number'}")
    r = Register(**t)
    choices = (("kind", KINDS), ("dtype", tuple(DTYPES)), ("byte_order", ORDERS),
               ("word_order", ORDERS))
    for key, allowed in choices:
        if getattr(r, key) not in allowed:
            raise SignalMapError(f"{where}: {key} = {getattr(r, key)!r} must be one of "
                                 f"{', '.join(allowed)}")
    if r.kind in BIT_KINDS and r.dtype != "bool":
        raise SignalMapError(f'{where}: a {r.kind} holds one bit: dtype = "bool"')
    if r.kind not in BIT_KINDS and r.dtype == "bool":
        raise SignalMapError(f"{where}: a {r.kind} register holds no bool (a coil or a "
                             "discrete input does): give its dtype")
    if not (isinstance(r.address, int) and 0 <= r.address <= MAX_ADDRESS - r.words + 1):
        raise SignalMapError(f"{where}: address = {r.address!r} must be an integer in "
                             f"[0, {MAX_ADDRESS - r.words + 1}]")
    if not (math.isfinite(r.scale) and r.scale != 0.0):
        raise SignalMapError(f"{where}: scale = {r.scale!r} must be a nonzero number")
    if not math.isfinite(r.offset):
        raise SignalMapError(f"{where}: offset = {r.offset!r} must be a finite number")
    return r


def _fits(r: Register, n: Need) -> None:
    if n.access == "write" and r.kind not in WRITABLE:
        what = {"input": "an input register", "discrete": "a discrete input"}[r.kind]
        raise SignalMapError(f"{r.name} is written by the controller, but {what} is "
                             f"read-only: use one of {', '.join(WRITABLE)}")
    if r.dtype == "bool":
        if (n.lo, n.hi) != (0.0, 1.0):
            raise SignalMapError(f"{r.name} ({n.unit}) is a number, not one bit")
        return
    lo, hi = r.holds()
    if not (lo <= n.lo and n.hi <= hi):
        raise SignalMapError(f"{r.name}: {r.dtype} at scale {r.scale:g} and offset "
                             f"{r.offset:g} holds [{lo:.6g}, {hi:.6g}] {n.unit}; it must hold "
                             f"[{n.lo:g}, {n.hi:g}] {n.unit} ({n.meaning})")


def _no_overlap(regs: list[Register]) -> None:
    # coils and discrete inputs, holding and input registers: four address spaces
    for kind in KINDS:
        spans = sorted(((r.address, r.address + r.words - 1, r) for r in regs
                        if r.kind == kind), key=lambda s: s[:2])
        reach = None  # the span reaching furthest so far
        for b0, b1, rb in spans:
            if reach is not None and b0 <= reach[1]:
                a0, a1, ra = reach
                raise SignalMapError(f"{ra.name} ({kind} {a0}-{a1}) and {rb.name} ({kind} "
                                     f"{b0}-{b1}) overlap")
            if reach is None or b1 > reach[1]:
                reach = (b0, b1, rb)
