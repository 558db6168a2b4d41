"""A plant's signals over OPC UA: :class:`OpcUaLink`, an asyncua client.

Each signal is one variable node (:attr:`plant.signalmap.Register.node_id`,
``ns=2;s=<name>`` on the virtual lab) holding a Double in the signal's own unit;
a step's reads are one Read service call for all nodes and its writes one Write
call, and every value comes with the server's source timestamp, so the
controller can tell a stale value from a fresh one signal by signal.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping

from asyncua import ua
from asyncua.sync import Client

from .link import LinkError, Reading
from .signalmap import SignalMap

# asyncua warns on every connection of an unencrypted loopback session
logging.getLogger("asyncua").setLevel(logging.ERROR)


class OpcUaLink:
    """The signals of ``smap`` on the OPC UA server at ``url``; every request waits
    at most ``timeout`` s."""

    protocol = "opcua"

    def __init__(self, smap: SignalMap, url: str, timeout: float = 1.0):
        self.map, self.address, self.timeout = smap, url, timeout
        self.client: Client | None = None
        self.nodes: dict = {}

    def _connected(self) -> Client:
        if self.client is None:
            client = Client(self.address, timeout=self.timeout)
            try:
                client.connect()
            except (OSError, TimeoutError, ua.UaError) as exc:
                client.tloop.stop()  # the client's own thread: never leave it running
                raise LinkError(f"{self.address}: cannot connect: {exc or type(exc).__name__}"
                                ) from None
            self.client = client
            self.nodes = {n: client.get_node(r.node_id) for n, r in self.map.registers.items()}
        return self.client

    def _lost(self, what: str, exc: BaseException) -> LinkError:
        self.close()  # the next request reconnects
        return LinkError(f"{self.address}: {what}: {exc or type(exc).__name__}")

    def read(self, names: tuple[str, ...]) -> dict[str, Reading]:
        c = self._connected()
        try:
            values = c.read_attributes([self.nodes[n] for n in names])
        except (OSError, TimeoutError, ua.UaError, ConnectionError) as exc:
            raise self._lost(f"read {', '.join(names)}", exc) from None
        now = time.time()
        out = {}
        for n, dv in zip(names, values, strict=True):
            if not dv.StatusCode.is_good():
                raise LinkError(f"{self.address}: read {n}: {dv.StatusCode.name}")
            v = dv.Value.Value if dv.Value is not None else None
            value = (float(v) if isinstance(v, int | float) and not isinstance(v, bool)
                     else float(bool(v)) if isinstance(v, bool) else math.nan)
            src = dv.SourceTimestamp.timestamp() if dv.SourceTimestamp is not None else None
            out[n] = Reading(value, now, src)
        return out

    def write(self, values: Mapping[str, float]) -> None:
        c = self._connected()
        names = list(values)
        try:
            c.write_values([self.nodes[n] for n in names],
                           [ua.DataValue(ua.Variant(float(values[n]), ua.VariantType.Double))
                            for n in names])
        except (OSError, TimeoutError, ua.UaError, ConnectionError) as exc:
            raise self._lost(f"write {', '.join(names)}", exc) from None

    def close(self) -> None:
        if self.client is not None:
            client, self.client = self.client, None
            try:
                client.disconnect()
            except Exception:  # noqa: BLE001 - a lost link cannot be closed politely
                client.tloop.stop()
