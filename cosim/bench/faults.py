"""What the served controller makes of a bench's faults: one rule each.

Every reading is judged before the controller uses it (:meth:`Judge.all`):

- ``no_value``: not a finite number, or the integer type's not-implemented pattern
  (SunSpec: 0x8000 for int16, 0xFFFF for uint16, ...): the device has no value;
- ``out_of_range``: outside the signal's declared range
  (:func:`plant.signalmap.needs`: a state of charge in [0, x_max], a power within
  the plant's input range, ...);
- ``implausible``: a state of charge that moved further since the last
  accepted reading, and since the last reading, than the battery's largest
  power allows in the plant time between. Modbus carries no
  checksum above TCP's, so garbled words are caught where they decode outside
  the range or move a state faster than physics: a garbled value inside both is
  indistinguishable from a true one at this layer;
- ``stale``: a value whose source timestamp (OPC UA) is older than ``max_age_s``
  wall seconds; on Modbus, which has no timestamps, the plant's clock standing
  still for ``max_age_s`` is reported instead (``stale_clock``).

A step with any reading judged so, or with no answer within the deadline
(``missing``), or whose solve overruns the deadline (``deadline``), writes the
previous plan's next step (:func:`plan_step`): the MPC planned J steps ahead
under the same forecast box, so its step j is the input it had chosen for now,
robustly feasible for the box it was planned for when the plant follows it.
Once the plan is used up (J - 1 such steps in a row) the safe state
(:mod:`cosim.bench.safe`) is written, and stays until a step is solved again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.decision import Decision
from plant.bench import Bench
from plant.link import Reading
from plant.signalmap import Need

from .modbus_server import NOT_IMPLEMENTED


@dataclass(frozen=True)
class Verdict:
    kind: str      # ok | no_value | out_of_range | implausible | stale
    detail: str = ""


OK = Verdict("ok")


class Judge:
    """The rules of the module docstring for one bench and microgrid."""

    def __init__(self, bench: Bench, want: dict[str, Need], interval: float,
                 soc_rate: dict[str, float] | None = None):
        self.bench, self.want, self.interval = bench, want, interval
        self.soc_rate = soc_rate or {}   # x_<b> -> the most it can move in one interval
        self.last: dict[str, tuple[float, float]] = {}   # accepted (value, plant time)
        self.seen: dict[str, tuple[float, float]] = {}   # the last reading, accepted or not

    def one(self, name: str, r: Reading, now: float, t: float = 0.0) -> Verdict:
        reg = self.bench.map.registers[name]
        n = self.want[name]
        if not r.finite or (r.raw is not None and reg.dtype in NOT_IMPLEMENTED
                            and tuple(r.raw) == NOT_IMPLEMENTED[reg.dtype]):
            words = f" (words {r.raw})" if r.raw else ""
            return Verdict("no_value", f"reads {r.value!r}{words}")
        if not n.lo <= r.value <= n.hi:
            return Verdict("out_of_range", f"{r.value:.6g} {n.unit} outside its range "
                                           f"[{n.lo:g}, {n.hi:g}]")
        age = self.bench.serve.max_age_s
        if r.source is not None and now - r.source > age:
            return Verdict("stale", f"its value is {now - r.source:.3f} s old (at most "
                                    f"{age:g} s)")
        if name in self.soc_rate:
            # against the last accepted value and the last reading: a garbled word
            # is one jump away from both, a true jump (a bench reset) is consistent
            # with itself at the next step, so it is refused once and then followed
            allowed = [(v, self.soc_rate[name] * max(1.0, (t - t0) / self.interval))
                       for v, t0 in filter(None, (self.last.get(name), self.seen.get(name)))]
            self.seen[name] = (r.value, t)
            if allowed and all(abs(r.value - v) > a for v, a in allowed):
                v, a = allowed[0]
                return Verdict("implausible", f"moved {abs(r.value - v):.4g} {n.unit} since "
                                              f"the last reading; the battery can move {a:.4g}")
        return OK

    def all(self, readings: dict[str, Reading], t: float) -> dict[str, Verdict]:
        out = {}
        for name, r in readings.items():
            if name == "t":
                out[name] = OK if r.finite else Verdict("no_value", f"reads {r.value!r}")
                continue
            out[name] = self.one(name, r, r.received, t)
        if all(v.kind == "ok" for v in out.values()):
            self.last.update({n: (r.value, t) for n, r in readings.items()})
        return out

    def step_of(self, name: str, value: float) -> float:
        """One register step of ``name`` at ``value`` (0 for an OPC UA Double)."""
        reg = self.bench.map.registers[name]
        if self.bench.link.protocol == "opcua":
            return 0.0
        if reg.dtype == "float32":
            return abs(value) * 2.0 ** -23
        return abs(reg.scale) if reg.dtype != "bool" else 0.0

    def same(self, name: str, written: float, read_back: float) -> bool:
        """Whether a read-back is what was written, to ``readback_tol`` register steps."""
        if not math.isfinite(read_back):
            return False
        tol = self.bench.serve.readback_tol * self.step_of(name, written)
        return abs(read_back - written) <= tol + 1e-12 * max(1.0, abs(written))


def plan_step(last: Decision | None, age: int, schema, safe: dict[str, float], microgrid
              ) -> Decision:
    """The inputs of a step without a fresh decision: step ``age`` of the last
    solved plan while it lasts, else the safe state (module docstring)."""
    J = microgrid.J
    tr = last.trajectories if last is not None else {}
    keys = [*(f"u_{u}" for u in schema.units), *(f"chi_{u}" for u in schema.units),
            *(f"delta_{u}" for u in schema.switched), "u_PV"]
    common = dict(objective=math.nan, status="fallback", gap=math.nan, solve_time=0.0)
    if last is not None and age <= J - 1 and all(k in tr and len(tr[k]) > age for k in keys):
        delta = {u: int(tr[f"delta_{u}"][age] > 0.5) for u in schema.switched}
        return Decision(u={u: float(tr[f"u_{u}"][age]) if delta.get(u, 1) else 0.0
                           for u in schema.units},
                        u_PV=float(tr["u_PV"][age]), delta=delta,
                        chi={u: float(tr[f"chi_{u}"][age]) for u in schema.units},
                        path="shifted", message=f"bench: step {age} of the plan solved "
                                                f"{age} step(s) ago", **common)
    return Decision(u={u: safe[f"u_{u}"] for u in schema.units}, u_PV=safe["u_PV"],
                    delta={u: int(safe[f"delta_{u}"]) for u in schema.switched},
                    chi={u: safe[f"chi_{u}"] for u in schema.units}, path="heuristic",
                    message="bench: the safe state" + (
                        f" (the last plan, {age} step(s) old, is used up)" if last is not None
                        else " (no plan solved yet)"), **common)
