"""What a protocol client owes the bench plant: the :class:`Link` protocol.

A link reads and writes a plant's signals by their names (:mod:`plant.signalmap`)
over one industrial protocol: :class:`plant.modbus.ModbusLink` (Modbus TCP,
pymodbus) or :class:`plant.opcua.OpcUaLink` (OPC UA, asyncua). It converts
between the protocol's words or variants and engineering values and says when
each value arrived; it judges nothing. Whether a value is stale, out of range or
garbled is the controller's to decide (:mod:`cosim.bench.faults`), so every
protocol's faults are met by the same rules.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

from .protocol import PlantError


class LinkError(PlantError):
    """A request failed: no connection, a timeout, an exception response, or an
    answer that is not what was asked. The message names the signals."""


@dataclass(frozen=True)
class Reading:
    """One signal's value as it arrived."""

    value: float          # engineering value (NaN when the words do not decode)
    received: float       # time.time() when the answer arrived, s
    source: float | None  # the device's own timestamp of the value (OPC UA), s; None on Modbus
    raw: tuple[int, ...] | None = None  # the register words (Modbus), for the log

    @property
    def finite(self) -> bool:
        return math.isfinite(self.value)


class Link(Protocol):
    """One connection to a plant's signals; it reconnects by itself after a loss."""

    protocol: str   # "modbus" | "opcua"
    address: str    # where it connects, for messages and provenance

    def read(self, names: tuple[str, ...]) -> dict[str, Reading]:
        """The current values of ``names``, in as few requests as the protocol
        allows; LinkError if any request fails."""

    def write(self, values: Mapping[str, float]) -> None:
        """Write the values; LinkError if any request fails (some may have been
        written: read back to know)."""

    def close(self) -> None:
        """Close the connection."""
