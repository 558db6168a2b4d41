"""A plant on a bench: the bench file, its link and its fault policy.

A bench file is a signal map (:mod:`plant.signalmap`, the ``[[signal]]`` tables)
with two optional tables, each key with the default shown:

    [link]
    protocol = "modbus"     # modbus | opcua
    host = "127.0.0.1"      # a bench's address is the user's to give
    port = 5020             # Modbus' own is 502 (root on most systems); OPC UA's 4840
    device_id = 1           # the Modbus unit (device) id
    timeout_s = 1.0         # the longest a request waits for its answer

    [serve]
    speed = 1.0             # plant seconds per wall second (a virtual lab's --speed)
    deadline = 0.25         # the share of an interval for reading, solving and writing
    max_age_s = 60.0        # plant seconds: an older measurement is stale
    poll_s = 0.005          # wall seconds between reads of the plant's clock
    readback_tol = 1.0      # a read-back more register steps off is a mismatch
    clock_tolerance_s = 60.0  # plant s a clock reading may run ahead of the wall clock

:func:`open_link` connects to it by the protocol named (``LINKS``: one class per
protocol). Everything is refused in one line before anything connects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path

from microgrid import Topology

from .link import Link
from .modbus import ModbusLink
from .opcua import OpcUaLink
from .signalmap import SignalMap, SignalMapError, read_toml

LINKS = {"modbus": lambda m, s: ModbusLink(m, s.host, s.port, s.device_id, s.timeout_s),
         "opcua": lambda m, s: OpcUaLink(m, f"opc.tcp://{s.host}:{s.port}/droopmpc/",
                                         s.timeout_s)}


class BenchError(ValueError):
    """A bench file or option the controller cannot work with (one line)."""


def _check(obj, rules: dict[str, tuple[float, float]]) -> None:
    for key, (lo, hi) in rules.items():
        v = getattr(obj, key)
        if isinstance(v, bool) or not isinstance(v, int | float) or not (
                math.isfinite(v) and lo <= v <= hi):
            raise BenchError(f"[{obj.SECTION}] {key} = {v!r} must be a number in "
                             f"[{lo:g}, {hi:g}]")


@dataclass(frozen=True)
class LinkSettings:
    SECTION = "link"
    protocol: str = "modbus"
    host: str = "127.0.0.1"
    port: int = 5020
    device_id: int = 1
    timeout_s: float = 1.0

    def __post_init__(self) -> None:
        if self.protocol not in LINKS:
            raise BenchError(f"[link] protocol = {self.protocol!r} must be one of "
                             f"{', '.join(LINKS)}")
        if not isinstance(self.host, str) or not self.host:
            raise BenchError(f"[link] host = {self.host!r} must be a host name or address")
        for key, hi in (("port", 65535), ("device_id", 247)):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi:
                raise BenchError(f"[link] {key} = {v!r} must be an integer in [1, {hi}]")
        _check(self, {"timeout_s": (0.001, 60.0)})


@dataclass(frozen=True)
class ServeSettings:
    SECTION = "serve"
    speed: float = 1.0
    deadline: float = 0.25
    max_age_s: float = 60.0
    poll_s: float = 0.005
    readback_tol: float = 1.0
    clock_tolerance_s: float = 60.0

    def __post_init__(self) -> None:
        _check(self, {"speed": (1e-3, 1e5), "deadline": (0.01, 0.9),
                      "max_age_s": (0.0, 1e6), "poll_s": (1e-4, 10.0),
                      "readback_tol": (0.0, 1e3), "clock_tolerance_s": (0.0, 1e5)})


@dataclass(frozen=True)
class Bench:
    """A bench file read for one microgrid: the link, the fault policy, the map."""

    link: LinkSettings
    serve: ServeSettings
    map: SignalMap
    path: str

    @classmethod
    def load(cls, path: str | Path, topology: Topology, **link: object) -> Bench:
        """The bench file ``path`` for ``topology``; ``link`` overrides keys of
        ``[link]`` (the command line's --protocol, --port)."""
        path = Path(path)
        data = read_toml(path, "bench file", BenchError)
        try:
            parts = {}
            for name, kind in (("link", LinkSettings), ("serve", ServeSettings)):
                table = data.get(name, {})
                known = [f.name for f in fields(kind)]
                if not isinstance(table, dict) or set(table) - set(known):
                    bad = sorted(set(table) - set(known)) if isinstance(table, dict) else [name]
                    raise BenchError(f"[{name}]: unknown key(s) {', '.join(bad)}; allowed: "
                                     f"{', '.join(known)}")
                parts[name] = kind(**table)
            parts["link"] = replace(parts["link"], **{k: v for k, v in link.items()
                                                      if v is not None})
            smap = SignalMap.from_dict(data, topology, other=("link", "serve"))
        except (BenchError, SignalMapError) as exc:
            raise BenchError(f"bench file {path}: {exc}") from None
        except TypeError as exc:  # a wrong type that the dataclass itself meets
            raise BenchError(f"bench file {path}: {exc}") from None
        return cls(parts["link"], parts["serve"], smap, str(path))

    def open(self) -> Link:
        """A link to the bench (nothing is sent until its first request)."""
        return LINKS[self.link.protocol](self.map, self.link)

    def describe(self) -> dict:
        """What a run's provenance records of the bench."""
        return {"file": self.path, "link": vars(self.link).copy(),
                "serve": vars(self.serve).copy()}
