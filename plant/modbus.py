"""A plant's signals over Modbus TCP: :class:`ModbusLink`, a pymodbus client.

Each signal sits in the register(s) its map gives (:class:`plant.signalmap.Register`:
kind, address, data type, scale and offset, byte and word order). Reads are
grouped: the signals of one kind whose registers lie close together are read in
one request (at most 125 registers or 2000 bits, Modbus' limits), so a step's
measurements cost one or two round trips. Writes touch only mapped registers:
consecutive ones go in one request, and no gap between them is ever written.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping

from pymodbus.client import ModbusTcpClient
from pymodbus.exceptions import ModbusException

from .link import LinkError, Reading
from .signalmap import BIT_KINDS, Register, SignalMap

# pymodbus logs every timeout itself; a LinkError carries it to whoever decides
logging.getLogger("pymodbus").setLevel(logging.CRITICAL)

# the most a request carries (Modbus application protocol 1.1b3, 6.1-6.4)
MAX_REGISTERS, MAX_BITS = 125, 2000
# registers between two signals read in one request anyway (cheaper than a round trip)
GAP = 16


def blocks(regs: list[Register], limit: int, gap: int = GAP) -> list[tuple[int, int, list]]:
    """(first address, count, registers) of the read requests covering ``regs``
    (one kind): neighbours closer than ``gap`` share a request up to ``limit``."""
    out: list[tuple[int, int, list]] = []
    for r in sorted(regs, key=lambda r: r.address):
        end = r.address + r.words
        if out:
            a, n, members = out[-1]
            if r.address <= a + n + gap and end - a <= limit:
                out[-1] = (a, max(n, end - a), [*members, r])
                continue
        out.append((r.address, r.words, [r]))
    return out


def runs(regs: list[Register]) -> list[list[Register]]:
    """The registers split into runs of exactly consecutive addresses (one write each)."""
    out: list[list[Register]] = []
    for r in sorted(regs, key=lambda r: r.address):
        if out and out[-1][-1].address + out[-1][-1].words == r.address:
            out[-1].append(r)
        else:
            out.append([r])
    return out


class ModbusLink:
    """The signals of ``smap`` on the Modbus TCP server at ``host:port``, device
    ``device_id``; every request waits at most ``timeout`` s and is not retried
    (the controller decides what a failure means)."""

    protocol = "modbus"

    def __init__(self, smap: SignalMap, host: str, port: int, device_id: int = 1,
                 timeout: float = 1.0):
        self.map, self.device_id = smap, device_id
        self.address = f"modbus://{host}:{port}/{device_id}"
        self.client = ModbusTcpClient(host, port=port, timeout=timeout, retries=0,
                                      reconnect_delay=0)

    def _connected(self) -> ModbusTcpClient:
        if not self.client.connected and not self.client.connect():
            raise LinkError(f"{self.address}: cannot connect")
        return self.client

    def _call(self, what: str, fn, *args, **kw):
        try:
            reply = fn(*args, device_id=self.device_id, **kw)
        except (ModbusException, OSError) as exc:
            self.client.close()  # the next request reconnects
            raise LinkError(f"{self.address}: {what}: {exc}") from None
        if reply.isError():
            raise LinkError(f"{self.address}: {what}: exception response {reply}")
        return reply

    def read(self, names: tuple[str, ...]) -> dict[str, Reading]:
        c = self._connected()
        regs = [self.map.registers[n] for n in names]
        readers = {"holding": (c.read_holding_registers, MAX_REGISTERS),
                   "input": (c.read_input_registers, MAX_REGISTERS),
                   "coil": (c.read_coils, MAX_BITS), "discrete": (c.read_discrete_inputs,
                                                                  MAX_BITS)}
        out: dict[str, Reading] = {}
        for kind, (fn, limit) in readers.items():
            for a, n, members in blocks([r for r in regs if r.kind == kind], limit):
                what = f"read {kind} {a}-{a + n - 1} ({', '.join(r.name for r in members)})"
                reply = self._call(what, fn, a, count=n)
                now = time.time()
                words = ([int(b) for b in reply.bits] if kind in BIT_KINDS
                         else list(reply.registers))
                if len(words) < n:
                    raise LinkError(f"{self.address}: {what}: {len(words)} values for {n}")
                for r in members:
                    w = tuple(words[r.address - a:r.address - a + r.words])
                    out[r.name] = Reading(r.decode(w), now, None, w)
        return out

    def write(self, values: Mapping[str, float]) -> None:
        c = self._connected()
        regs = [self.map.registers[n] for n in values]
        for kind, fn in (("holding", c.write_registers), ("coil", c.write_coils)):
            for run in runs([r for r in regs if r.kind == kind]):
                words = [w for r in run for w in r.encode(values[r.name])]
                what = f"write {kind} {run[0].address} ({', '.join(r.name for r in run)})"
                self._call(what, fn, run[0].address,
                           [bool(w) for w in words] if kind == "coil" else words)

    def close(self) -> None:
        self.client.close()
