"""The virtual lab's signals, shared by its plant loop and its protocol servers.

:class:`Bank` holds every mapped signal's engineering value and when it last
changed: the plant loop publishes the measurements, a server stores what a
client writes, and each side reads the other's under one lock. :class:`Faults`
is what the lab is told to get wrong and when (``plant-serve --faults F``), so a
controller's fault handling can be tested against the same lab that serves a
clean run.

A fault file holds ``[[fault]]`` tables, each active while the plant's time is in
``[from_s, to_s)``:

    [[fault]]
    kind = "stale"        # see KINDS
    signals = ["x_B"]     # the signals it touches (value faults; all if omitted)
    from_s = 3600.0
    to_s = 5400.0
    value = 0.0           # drop: the share of requests lost; delay: s per request;
                          # out_of_range: the value served; clock_jump: the jump, s
"""

from __future__ import annotations

import math
import random
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from plant.signalmap import read_toml

from ..errors import ConfigError

KINDS = {
    "stale": "the signals stop updating (their value and timestamp freeze)",
    "nan": "the signals read NaN (an integer register: its not-implemented pattern)",
    "out_of_range": "the signals read `value`, outside their declared range",
    "garbled": "the signals' register words are scrambled",
    "ignore_write": "writes to the signals are acknowledged and not applied",
    "drop": "a share `value` of requests is never answered",
    "delay": "every answer waits `value` s",
    "disconnect": "the server closes every connection and refuses new ones",
    "clock_jump": "the plant's clock reads `value` s ahead",
}


@dataclass(frozen=True)
class Fault:
    kind: str
    from_s: float
    to_s: float
    signals: tuple[str, ...] = ()
    value: float = 0.0

    def touches(self, name: str) -> bool:
        return not self.signals or name in self.signals


@dataclass
class Faults:
    """The scheduled faults; :meth:`active` those at a plant time."""

    faults: tuple[Fault, ...] = ()
    rng: random.Random = field(default_factory=lambda: random.Random(0))

    @classmethod
    def load(cls, path: str | Path | None, signals: tuple[str, ...]) -> Faults:
        if path is None:
            return cls()
        where = f"fault file {path}"
        data = read_toml(Path(path), "fault file", ConfigError)
        extra = sorted(set(data) - {"fault", "seed"})
        if extra:
            raise ConfigError(f"{where}: unknown key(s) {', '.join(extra)}; a fault file "
                              "holds [[fault]] tables and a seed")
        out = []
        for i, t in enumerate(data.get("fault", []), 1):
            at = f"{where}: [[fault]] {i}"
            bad = sorted(set(t) - {"kind", "signals", "from_s", "to_s", "value"})
            if bad:
                raise ConfigError(f"{at}: unknown key(s) {', '.join(bad)}")
            if t.get("kind") not in KINDS:
                raise ConfigError(f"{at}: kind = {t.get('kind')!r} must be one of "
                                  f"{', '.join(KINDS)}")
            for key in ("from_s", "to_s", "value"):
                v = t.get(key, 0.0 if key != "to_s" else math.inf)
                if isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v):
                    raise ConfigError(f"{at}: {key} = {v!r} must be a number")
            f = Fault(t["kind"], float(t.get("from_s", 0.0)), float(t.get("to_s", math.inf)),
                      tuple(t.get("signals", ())), float(t.get("value", 0.0)))
            if not f.from_s < f.to_s:
                raise ConfigError(f"{at}: from_s = {f.from_s:g} must be below to_s = {f.to_s:g}")
            unknown = [s for s in f.signals if s not in signals]
            if unknown:
                raise ConfigError(f"{at}: {unknown[0]} is not a signal of the map "
                                  f"({', '.join(signals)})")
            if f.kind == "drop" and not 0.0 <= f.value <= 1.0:
                raise ConfigError(f"{at}: value = {f.value:g} (the share of requests "
                                  "dropped) must be in [0, 1]")
            if f.kind == "delay" and not 0.0 <= f.value <= 60.0:
                raise ConfigError(f"{at}: value = {f.value:g} (s per answer) must be in [0, 60]")
            out.append(f)
        seed = data.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"{where}: seed = {seed!r} must be an integer >= 0")
        return cls(tuple(out), random.Random(seed))

    def active(self, t: float, kind: str, name: str | None = None) -> Fault | None:
        for f in self.faults:
            if f.kind == kind and f.from_s <= t < f.to_s and (name is None or f.touches(name)):
                return f
        return None


class Bank:
    """Every mapped signal's value and the wall time it last changed."""

    def __init__(self, values: dict[str, float], faults: Faults | None = None):
        self.lock = threading.Lock()
        self.values = dict(values)
        now = time.time()
        self.stamps = dict.fromkeys(values, now)
        self.faults = faults or Faults()
        self.t = 0.0          # the plant's time, s (what fault schedules are read against)
        self.done = False     # the plant has stepped its last interval

    def publish(self, values: dict[str, float], t: float, faults: bool = True) -> None:
        """The plant loop's new values at plant time ``t`` (``faults=False``: as they
        are, e.g. the written values a restarted lab takes back from its checkpoint)."""
        now = time.time()
        with self.lock:
            self.t = t
            for name, v in values.items():
                if faults and self.faults.active(t, "stale", name):
                    continue  # frozen: neither value nor timestamp moves
                self.values[name], self.stamps[name] = v, now

    def refresh(self, names: tuple[str, ...]) -> None:
        """Sample ``names`` again unchanged (a plant holding at a boundary is still
        there: its measurements are as current as the clock says)."""
        with self.lock:
            values = {n: self.values[n] for n in names if n in self.values}
            t = self.t
        self.publish(values, t)

    def read(self, name: str) -> tuple[float, float]:
        """(value, timestamp) as a client sees it, with the value faults applied."""
        with self.lock:
            v, stamp, t = self.values[name], self.stamps[name], self.t
        f = self.faults
        if name == "t" and (j := f.active(t, "clock_jump")):
            v += j.value
        if f.active(t, "nan", name):
            v = math.nan
        if (o := f.active(t, "out_of_range", name)):
            v = o.value
        return v, stamp

    def garbled(self, name: str) -> bool:
        return self.faults.active(self.t, "garbled", name) is not None

    def write(self, name: str, value: float) -> None:
        """A client's write; ignored while an ``ignore_write`` fault holds it."""
        with self.lock:
            if self.faults.active(self.t, "ignore_write", name):
                return
            self.values[name], self.stamps[name] = value, time.time()

    def get(self, names: tuple[str, ...]) -> dict[str, float]:
        """What the plant loop takes: the current values of ``names``."""
        with self.lock:
            return {n: self.values[n] for n in names}

    def link_fault(self, kind: str) -> Fault | None:
        """The active link fault of ``kind`` (drop, delay, disconnect), if any."""
        return self.faults.active(self.t, kind)

    def dropped(self) -> bool:
        f = self.link_fault("drop")
        return f is not None and self.faults.rng.random() < f.value
