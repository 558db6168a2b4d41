"""The virtual lab's Modbus TCP server: the bank's signals in their mapped registers.

The server speaks the Modbus application protocol (V1.1b3) over TCP itself, in
about a hundred lines of asyncio: read coils (1), discrete inputs (2), holding
(3) and input registers (4), write a coil (5), a register (6), coils (15) and
registers (16). Owning the frame is what lets the lab drop, delay or garble one
answer on purpose (:class:`cosim.bench.bank.Faults`). Addresses no signal uses
read as 0; a write to one is refused with exception 02 (illegal data address),
as a device does; an unknown function code gets exception 01.

A value a register cannot hold is served as a device would: saturated at the
register's end, NaN as the integer type's not-implemented pattern (SunSpec:
0x8000 for int16, 0xFFFF for uint16, 0x80000000 and 0xFFFFFFFF for 32 bits).
"""

from __future__ import annotations

import asyncio
import math
import struct

from plant.signalmap import Register, SignalMap, SignalMapError

from .bank import Bank

NOT_IMPLEMENTED = {"int16": (0x8000,), "uint16": (0xFFFF,), "int32": (0x8000, 0x0000),
                   "uint32": (0xFFFF, 0xFFFF)}
KIND_OF = {1: "coil", 2: "discrete", 3: "holding", 4: "input"}


def served_words(r: Register, value: float) -> tuple[int, ...]:
    """The words a device holds for ``value``: saturated, NaN as not-implemented."""
    if r.dtype == "bool":
        return (int(value >= 0.5) if math.isfinite(value) else 0,)
    if math.isnan(value) and r.dtype in NOT_IMPLEMENTED:
        return NOT_IMPLEMENTED[r.dtype]
    lo, hi = r.holds()
    try:
        return r.encode(min(max(value, lo), hi) if math.isfinite(value) or r.dtype != "float32"
                        else value)
    except SignalMapError:
        return NOT_IMPLEMENTED.get(r.dtype, (0x7FC0, 0x0000))


class ModbusServer:
    """Serves ``bank`` through ``smap`` on ``host:port`` (loopback unless told)."""

    def __init__(self, bank: Bank, smap: SignalMap, host: str, port: int):
        self.bank, self.map, self.host, self.port = bank, smap, host, port
        self.by_kind: dict[str, dict[int, tuple[Register, int]]] = {}
        for r in smap.registers.values():
            for i in range(r.words):
                self.by_kind.setdefault(r.kind, {})[r.address + i] = (r, i)
        self.server: asyncio.AbstractServer | None = None
        self.conns: set[asyncio.StreamWriter] = set()

    async def start(self) -> None:
        self.server = await asyncio.start_server(self._client, self.host, self.port)

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter):
        self.conns.add(writer)
        try:
            while True:
                if self.bank.link_fault("disconnect"):
                    break
                head = await reader.readexactly(7)
                tid, _, length, unit = struct.unpack(">HHHB", head)
                pdu = await reader.readexactly(length - 1)
                if self.bank.link_fault("disconnect"):
                    break
                if self.bank.dropped():
                    continue   # lost: the client's timeout is its only answer
                if (d := self.bank.link_fault("delay")):
                    await asyncio.sleep(d.value)
                reply = self.answer(pdu)
                writer.write(struct.pack(">HHHB", tid, 0, len(reply) + 1, unit) + reply)
                await writer.drain()
        except (asyncio.IncompleteReadError, ConnectionError):
            pass
        finally:
            self.conns.discard(writer)
            writer.close()

    # -- the application protocol ------------------------------------------------------
    def _words(self, kind: str, address: int, count: int) -> list[int]:
        cells = self.by_kind.get(kind, {})
        cache: dict[str, tuple[int, ...]] = {}
        out = []
        for a in range(address, address + count):
            hit = cells.get(a)
            if hit is None:
                out.append(0)
                continue
            r, i = hit
            if r.name not in cache:
                words = served_words(r, self.bank.read(r.name)[0])
                if self.bank.garbled(r.name):
                    words = tuple(w ^ 0xA5A5 for w in words) if r.dtype != "bool" else (
                        1 - words[0],)
                cache[r.name] = words
            out.append(cache[r.name][i])
        return out

    def _store(self, kind: str, address: int, words: list[int]) -> bytes | None:
        cells = self.by_kind.get(kind, {})
        touched: dict[str, Register] = {}
        for a in range(address, address + len(words)):
            if a not in cells:
                return b"\x02"
            touched[cells[a][0].name] = cells[a][0]
        for r in touched.values():
            if r.address < address or r.address + r.words > address + len(words):
                return b"\x02"  # half of a 32-bit value: the device cannot apply it
        for r in touched.values():
            w = words[r.address - address:r.address - address + r.words]
            self.bank.write(r.name, r.decode(w))
        return None

    def answer(self, pdu: bytes) -> bytes:
        fc = pdu[0]
        try:
            if fc in (1, 2, 3, 4):
                address, count = struct.unpack(">HH", pdu[1:5])
                bits = fc in (1, 2)
                if not 1 <= count <= (2000 if bits else 125):
                    return bytes([fc | 0x80, 3])
                if address + count > 65536:
                    return bytes([fc | 0x80, 2])
                words = self._words(KIND_OF[fc], address, count)
                if bits:
                    packed = bytearray((count + 7) // 8)
                    for i, b in enumerate(words):
                        packed[i // 8] |= (1 if b else 0) << (i % 8)
                    return bytes([fc, len(packed)]) + bytes(packed)
                return bytes([fc, 2 * count]) + struct.pack(f">{count}H", *words)
            if fc in (5, 6):
                address, value = struct.unpack(">HH", pdu[1:5])
                if fc == 5 and value not in (0x0000, 0xFF00):
                    return bytes([fc | 0x80, 3])
                err = self._store("coil" if fc == 5 else "holding", address,
                                  [int(value == 0xFF00)] if fc == 5 else [value])
                return bytes([fc | 0x80]) + err if err else pdu[:5]
            if fc in (15, 16):
                address, count, nbytes = struct.unpack(">HHB", pdu[1:6])
                data = pdu[6:6 + nbytes]
                if fc == 15:
                    words = [(data[i // 8] >> (i % 8)) & 1 for i in range(count)]
                else:
                    words = list(struct.unpack(f">{count}H", data))
                err = self._store("coil" if fc == 15 else "holding", address, words)
                return bytes([fc | 0x80]) + err if err else pdu[:5]
        except (struct.error, IndexError):
            return bytes([fc | 0x80, 3])   # illegal data value: a malformed request
        return bytes([fc | 0x80, 1])       # illegal function

    async def stop(self) -> None:
        for w in list(self.conns):
            w.close()
        if self.server is not None:
            self.server.close()
            await self.server.wait_closed()

