"""The virtual lab's OPC UA server: one Double variable per signal of the map.

Every variable reads the bank live (an attribute-value callback), with the
bank's time of the value as its source timestamp, so a frozen signal ages as it
would on a device; a client's write goes to the bank through a value setter, so
a write the lab is told to ignore reads back as what the plant holds. The
variables sit under ``Objects/lab`` in the namespace ``urn:droopmpc:lab``
(index 2 on this server), each ``ns=2;s=<name>`` unless the map names its node.
"""

from __future__ import annotations

import asyncio
import datetime
import logging

from asyncua import Server, ua

from plant.signalmap import SignalMap

from .bank import Bank

logging.getLogger("asyncua").setLevel(logging.CRITICAL)  # the lab reports its own errors


class OpcUaServer:
    """Serves ``bank`` through ``smap`` at ``opc.tcp://host:port/droopmpc/``."""

    def __init__(self, bank: Bank, smap: SignalMap, host: str, port: int, writable):
        self.bank, self.map, self.host, self.port = bank, smap, host, port
        self.writable = set(writable)
        self.server = Server()
        self.watch: asyncio.Task | None = None

    def _value(self, name: str):
        def read(nodeid, attr):
            v, stamp = self.bank.read(name)
            ts = datetime.datetime.fromtimestamp(stamp, datetime.UTC)
            return ua.DataValue(ua.Variant(float(v), ua.VariantType.Double),
                                SourceTimestamp=ts, ServerTimestamp=ts)
        return read

    def _setter(self, name: str):
        def write(node, attr, value):
            v = value.Value.Value if value.Value is not None else None
            if isinstance(v, int | float):
                self.bank.write(name, float(v))
        return write

    async def start(self) -> None:
        s = self.server
        await s.init()
        s.set_endpoint(f"opc.tcp://{self.host}:{self.port}/droopmpc/")
        s.set_server_name("droopmpc virtual lab")
        idx = await s.register_namespace("urn:droopmpc:lab")
        lab = await s.nodes.objects.add_object(ua.NodeId("lab", idx), "lab")
        aspace = s.iserver.aspace
        for name, r in self.map.registers.items():
            nid = ua.NodeId.from_string(r.node_id)
            var = await lab.add_variable(nid, name, 0.0, varianttype=ua.VariantType.Double)
            if name in self.writable:
                await var.set_writable()
                aspace.set_attribute_value_setter(nid, ua.AttributeIds.Value,
                                                  self._setter(name))
            aspace.set_attribute_value_callback(nid, ua.AttributeIds.Value, self._value(name))
        await s.start()
        self.watch = asyncio.create_task(self._cut_while_disconnected())

    async def _cut_while_disconnected(self) -> None:
        # a link loss: every connection closed as soon as it opens, until it is over
        while True:
            if self.bank.link_fault("disconnect"):
                for tr in list(self.server.iserver.asyncio_transports):
                    tr.close()
            await asyncio.sleep(0.005)

    async def stop(self) -> None:
        if self.watch is not None:
            self.watch.cancel()
        await self.server.stop()
