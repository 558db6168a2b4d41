"""``droopmpc serve``: a configured controller on the wall clock, driving a plant
through a bench link (:mod:`plant.bench`), one MPC interval at a time.

At each interval boundary k (the plant's clock ``t`` reaching k dT when the map
has it; else the wall clock, started at the run's first boundary) it reads every
measurement the controller needs, judges each (:mod:`cosim.bench.faults`),
forecasts and solves within the deadline, writes the step's setpoints, gains
and on/off bits, reads them back, and commits the step (the map's ``step``
counter). Whatever fails, a unit is never left without a setpoint: the bench
holds the last written values, and a step without a fresh decision writes the
previous plan's next step, then the safe state (:mod:`cosim.bench.safe`).

The run folder (:class:`ServeFolder`) holds ``steps.csv`` in the closed loop's
columns, ``measurements.csv`` (every reading as received, with its times and
verdict), ``writes.csv`` (every write and its read-back), ``events.csv`` (every
fault and what was done), ``metrics.json`` (the faults counted) and
``provenance.json``. A kill -9 leaves it resumable: started again on the same
folder, ``serve`` checks its checkpoint against the tables, cuts what a kill
left beyond it, and continues at the next interval the plant reaches, from the
measured state.
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import io
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controller.decision import Decision
from plant.bench import Bench
from plant.link import Link, LinkError, Reading
from plant.signalmap import needs

from ..config import ExperimentConfig
from ..engine.folders import OwnedFolder, atomic_write, csv_bytes, io_message
from ..engine.loop import forecast_of, prepare_controller, step_row
from ..engine.policy import made_with, sha256_text
from ..engine.schema import RunSchema
from ..engine.signals import stop_on_signals
from ..errors import Interrupted, RunFolderError
from .faults import Judge, Verdict, plan_step
from .safe import safe_inputs

TABLES = {
    "measurements.csv": ("k", "name", "value", "raw", "received", "source", "t_plant",
                         "verdict"),
    "writes.csv": ("k", "name", "written", "read_back", "verdict"),
    "events.csv": ("k", "wall", "t_plant", "kind", "detail"),
}
FORMAT = 1


class ServeFolder(OwnedFolder):
    """A served run's folder: the closed loop's steps.csv and the bench's tables."""

    MARKER = "serve.json"
    WHAT = "served run"
    ALL = ("steps.csv", *TABLES)

    def __init__(self, path):
        super().__init__(path)
        self.hash = {n: hashlib.sha256() for n in self.ALL}

    def append(self, name: str, rows: list[dict], columns: tuple[str, ...]) -> None:
        if not rows:
            return
        f = self.path / name
        data = csv_bytes(rows, columns, header=not f.exists() or f.stat().st_size == 0)
        with open(f, "ab") as fh:
            fh.write(data)
        self.hash[name].update(data)

    def checkpoint(self, k_done: int, mpc_state: dict, extra: dict) -> None:
        d = self.path / "checkpoint"
        d.mkdir(exist_ok=True)
        buf = io.BytesIO()
        np.savez(buf, **mpc_state)
        atomic_write(d / f"mpc_{k_done}.npz", buf.getvalue())
        meta = {"k_done": k_done, **extra,
                **{f"{n}_bytes": (self.path / n).stat().st_size if (self.path / n).exists()
                   else 0 for n in self.ALL},
                **{f"{n}_sha256": self.hash[n].hexdigest() for n in self.ALL}}
        atomic_write(d / "checkpoint.json", json.dumps(meta).encode())
        for old in d.glob("mpc_*.npz"):
            if old.name != f"mpc_{k_done}.npz":
                old.unlink(missing_ok=True)

    def resume_point(self) -> tuple[dict, dict] | None:
        """(checkpoint meta, MPC plan state) after checking and cutting the tables to
        the checkpoint; None before the first one (the tables are then removed)."""
        d = self.path / "checkpoint"
        if not (d / "checkpoint.json").is_file():
            for n in self.ALL:
                (self.path / n).unlink(missing_ok=True)
            return None
        try:
            meta = json.loads((d / "checkpoint.json").read_text())
            with np.load(io.BytesIO((d / f"mpc_{meta['k_done']}.npz").read_bytes()),
                         allow_pickle=False) as npz:
                plan = {name: npz[name] for name in npz.files}
        except (OSError, KeyError, ValueError) as exc:
            raise RunFolderError(f"the checkpoint in {d} is missing or damaged ({exc}); "
                                 "nothing was changed") from None
        kept = {}
        for n in self.ALL:
            size = int(meta[f"{n}_bytes"])
            f = self.path / n
            data = f.read_bytes()[:size] if f.exists() else b""
            h = hashlib.sha256(data)
            if len(data) < size or h.hexdigest() != meta[f"{n}_sha256"]:
                raise RunFolderError(f"{f} does not match the checkpoint of {self.path} (it "
                                     "was changed or cut); nothing was changed")
            kept[n] = (size, h)
        for n, (size, h) in kept.items():
            if (self.path / n).exists():
                with open(self.path / n, "r+b") as fh:
                    fh.truncate(size)
            self.hash[n] = h
        return meta, plan


@dataclass
class Clock:
    """The controller's view of the plant's time (module docstring of faults.py:
    a reading ahead of what the wall clock allows is a clock jump and not used)."""

    speed: float
    slack: float                 # plant s a reading may run ahead of the estimate
    t: float | None = None       # the last trusted plant time, s
    wall: float = 0.0            # time.monotonic() of it

    def estimate(self) -> float | None:
        if self.t is None:
            return None
        return self.t + (time.monotonic() - self.wall) * self.speed

    def trust(self, reading: float) -> bool:
        """Take a reading of the plant's clock; False if it is a forward jump. The
        estimate runs from when a value was first seen: a clock that has not moved
        since was at that value then, not now."""
        est = self.estimate()
        if est is not None and reading > est + self.slack:
            return False
        if reading != self.t:
            self.t, self.wall = reading, time.monotonic()
        return True


class Server:
    """One served run (:func:`serve`)."""

    def __init__(self, cfg: ExperimentConfig, configuration: str, bench: Bench,
                 out: str | Path, quiet: bool = False):
        c = prepare_controller(cfg, configuration)
        self.cfg, self.name, self.bench, self.quiet = cfg, configuration, bench, quiet
        self.conf, self.data, self.forecaster = c.configuration, c.data, c.forecaster
        self.mpc, self.K_scen = c.mpc, c.scenarios
        mg, topo = cfg.microgrid, cfg.topology
        self.schema = RunSchema.of(topo)
        want = needs(topo)
        mapped = bench.map.registers
        self.reads, self.writes = bench.map.mapped(topo, "read"), bench.map.mapped(topo, "write")
        # a state of charge moves at most by its largest power over one interval
        # (a quarter more for the efficiencies, two register steps for the rounding)
        rate = {f"x_{U.name}": 1.25 * max(abs(U.p_min), abs(U.p_max)) * mg.dT
                + 2 * abs(mapped[f"x_{U.name}"].scale) for U in topo.storage
                if f"x_{U.name}" in mapped}
        self.judge = Judge(bench, want, interval=mg.interval_s, soc_rate=rate)
        self.safe = safe_inputs(topo, mg)
        self.folder = ServeFolder(out)
        self.L = mg.interval_s
        s = bench.serve
        self.deadline_wall = s.deadline * self.L / s.speed
        # a device updates its clock register in steps of its own: a reading may be
        # that much old, so the next one runs ahead of the estimate by as much
        self.clock = Clock(s.speed, slack=max(2 * s.poll_s * s.speed, s.clock_tolerance_s))
        self.counts: dict[str, int] = {}
        self.down_since: float | None = None      # since when requests fail (monotonic)
        self.announced = False                    # link_lost said for this outage
        self.still: tuple[float, float] = (math.nan, 0.0)  # (clock reading, since when)
        self.clock_stale = False
        self.requests = 0                          # every request sent, answered or not
        self._lost = ""                            # the last read error, for the record

    # -- the record ----------------------------------------------------------------------
    def _tally(self, kind: str) -> None:
        self.counts[kind] = self.counts.get(kind, 0) + 1

    def event(self, k: int, kind: str, detail: str, t: float | None = None) -> None:
        self._tally(kind)
        self._events.append({"k": k, "wall": f"{time.time():.6f}", "t_plant":
                             "" if t is None else repr(float(t)), "kind": kind,
                             "detail": detail})
        if not self.quiet:
            print(f"serve: k = {k}: {kind}: {detail}", flush=True)

    # -- the link, with retries until a wall-clock end -----------------------------------
    def _until(self, call, until: float):
        """``call()`` again every poll until it answers or the wall-clock ``until``
        passes: (its answer, None), or (None, the last error). Every request and
        every failed one is counted."""
        while True:
            self.requests += 1
            try:
                return call(), None
            except LinkError as exc:
                err = str(exc)
                self._tally("requests_lost")
            if time.monotonic() >= until:
                return None, err
            time.sleep(self.bench.serve.poll_s)

    def _read(self, link: Link, names, until: float) -> dict[str, Reading] | None:
        readings, err = self._until(lambda: link.read(names), until)
        if readings is None:
            self._lost = err
        return readings

    def _write(self, link: Link, values: dict, until: float) -> str | None:
        """None when written; else the last error."""
        return self._until(lambda: link.write(values), until)[1]

    def _boundary(self, link: Link, k: int, stop, reported: set) -> tuple[int, float]:
        """Wait for boundary ``k`` (or a later one); (the interval the plant is in, t).
        While the link is down there is nothing to write to, so the controller waits
        (the bench holds the last setpoints) and continues with the interval the plant
        is in when the link is back; with a clock that cannot be trusted (none mapped,
        a jump, a frozen clock) the controller's own estimate decides."""
        while True:
            stop.check()
            t = self._plant_time(link, k, reported)
            if t is not None and t >= k * self.L - 1e-6:
                return max(k, int(math.floor(t / self.L + 1e-9))), t
            time.sleep(self.bench.serve.poll_s)

    def _request_lost(self, k: int, exc: LinkError) -> None:
        """A failed request: counted; two timeouts' worth in a row is a lost link."""
        self._tally("requests_lost")
        now = time.monotonic()
        if self.down_since is None:
            self.down_since = now
        if not self.announced and now - self.down_since >= 2 * self.bench.link.timeout_s:
            self.announced = True
            self.event(k, "link_lost", f"no answer for {now - self.down_since:.2f} s: {exc}")

    def _plant_time(self, link: Link, k: int, reported: set) -> float | None:
        """The plant time the controller goes by: a trusted reading of the plant's
        clock or its own estimate; None while there is none (each fault said once)."""
        s = self.bench.serve
        if "t" not in self.bench.map.registers:
            return self.clock.estimate()
        self.requests += 1
        try:
            t = link.read(("t",))["t"].value
        except LinkError as exc:
            self._request_lost(k, exc)
            return None
        if self.down_since is not None:
            if self.announced:
                self.event(k, "link_restored",
                           f"after {time.monotonic() - self.down_since:.2f} s")
            self.down_since, self.announced = None, False
        if not math.isfinite(t):
            if "clock_bad" not in reported:
                reported.add("clock_bad")
                self.event(k, "clock_bad", f"the plant's clock reads {t!r}")
            return None
        last = self.clock.t
        if not self.clock.trust(t):
            if "clock_jump" not in reported:
                reported.add("clock_jump")
                self.event(k, "clock_jump", f"the plant's clock reads {t:.1f} s, ahead of "
                           f"the {self.clock.estimate():.1f} s the wall clock allows; the "
                           "controller keeps its own estimate", t)
            return self.clock.estimate()
        now = time.monotonic()
        if last is not None and t < last - 1e-6:
            reported.add("clock_back")
            self.event(k, "clock_back", f"the plant's clock went back from {last:.1f} to "
                       f"{t:.1f} s; no interval is stepped twice", t)
        if t != self.still[0]:
            self.still, self.clock_stale = (t, now), False
        elif now - self.still[1] > s.max_age_s:
            if not self.clock_stale:
                self.event(k, "stale_clock", f"the plant's clock has read {t:.1f} s for "
                           f"{now - self.still[1]:.2f} s (max_age_s = {s.max_age_s:g}): its "
                           "measurements are stale", t)
            self.clock_stale = True
            self.clock.t, self.clock.wall = self.still[0], self.still[1]
            return self.clock.estimate()
        if "clock_back" in reported and self.last_written is not None \
                and "recommit" not in reported:
            kw, inputs = self.last_written
            if kw * self.L - 1e-6 <= t < (kw + 1) * self.L:
                # a plant restarted from an earlier state has lost the last step's
                # writes: it gets them again at that step's boundary
                reported.add("recommit")
                err = self._write(link, {**inputs, **self._commit_value(kw)},
                                  time.monotonic() + self.deadline_wall)
                self.event(k, "recommit", f"step {kw}'s writes sent again at its boundary"
                           f"{'' if err is None else ': ' + err}", t)
        return t

    # -- one step ------------------------------------------------------------------------
    def step(self, link: Link, k: int, t: float, boundary_wall: float) -> None:
        cfg, schema = self.cfg, self.schema
        end = boundary_wall + self.deadline_wall
        readings = self._read(link, self.reads, end)
        rows, verdicts = [], {}
        if readings is None:
            self.event(k, "missing", f"no measurements within the deadline: {self._lost}", t)
        else:
            verdicts = self.judge.all(readings, t)
            if self.clock_stale:   # no timestamps: the device's frozen clock dates them all
                verdicts = {n: (Verdict("stale", "the plant's clock stands still")
                                if r.source is None and v.kind == "ok" else v)
                            for (n, v), r in zip(verdicts.items(), readings.values(),
                                                 strict=True)}
            for n, r in readings.items():
                rows.append({"k": k, "name": n, "value": repr(r.value), "raw":
                             " ".join(map(str, r.raw)) if r.raw else "",
                             "received": f"{r.received:.6f}", "source":
                             "" if r.source is None else f"{r.source:.6f}",
                             "t_plant": repr(float(t)), "verdict": verdicts[n].kind})
            for n, v in verdicts.items():
                if v.kind != "ok":
                    self.event(k, v.kind, f"{n}: {v.detail}", t)
        self.folder.append("measurements.csv", rows, TABLES["measurements.csv"])
        good = readings is not None and all(v.kind == "ok" for v in verdicts.values())
        d, x_k, state = None, None, {}
        if good:
            x_k = {b: readings[c].value for b, c in zip(schema.storage, schema.soc,
                                                         strict=True)}
            state = self._state(readings)
            f, b = forecast_of(self.forecaster, k, self.conf, self.K_scen)
            left = end - time.monotonic()
            future = self.pool.submit(self.mpc.solve, x0=x_k, delta_prev=dict(self.delta_prev),
                                      **state, **f)
            try:
                d = future.result(timeout=max(left, 0.0))
                self.last_plan, self.plan_age = d, 0
            except concurrent.futures.TimeoutError:
                self.event(k, "deadline", f"the solve had {max(left, 0):.3f} s left of the "
                           f"{self.deadline_wall:.3f} s deadline and did not finish", t)
                d = None
                future.result()  # let it end: the controller's state stays one thread's
        else:
            b = forecast_of(self.forecaster, k, self.conf, self.K_scen)[1]
        if d is None:
            self.plan_age += 1
            d = plan_step(self.last_plan, self.plan_age, self.schema, self.safe, cfg.microgrid)
            self.event(k, "fallback", d.message, t)
        inputs = d.inputs()
        wrote = None
        for part in self._in_order(inputs):
            wrote = self._write(link, part, end + self.deadline_wall)
            if wrote is not None:
                break
        w_rows = []
        if wrote is not None:
            self.event(k, "write_lost", wrote, t)
            w_rows = [{"k": k, "name": n, "written": repr(float(v)), "read_back": "",
                       "verdict": "lost"} for n, v in inputs.items()]
        else:
            back = self._read(link, tuple(inputs), end + self.deadline_wall)
            bad = []
            for n, v in inputs.items():
                rb = back[n].value if back is not None else math.nan
                ok = back is not None and self.judge.same(n, float(v), rb)
                w_rows.append({"k": k, "name": n, "written": repr(float(v)),
                               "read_back": "" if back is None else repr(rb),
                               "verdict": "ok" if ok else "mismatch"})
                if not ok:
                    bad.append(f"{n} wrote {float(v):.6g}, reads {rb:.6g}")
            if bad:
                self.event(k, "readback", "; ".join(bad), t)
        if "step" in self.bench.map.registers:
            err = self._write(link, self._commit_value(k), end + self.deadline_wall)
            if err is not None:
                self.event(k, "write_lost", f"step counter: {err}", t)
        self.last_written = (k, dict(inputs))
        self.folder.append("writes.csv", w_rows, TABLES["writes.csv"])
        real = self.forecaster.realised(k)
        xk = x_k if x_k is not None else {bn: math.nan for bn in schema.storage}
        st = state if state else {kw: {u: math.nan for u in v} for kw, v in
                                  self._state_template().items()}
        self.folder.append("steps.csv", [step_row(k, xk, self.delta_prev, d, b, real,
                                                  cfg.microgrid.J, cfg.microgrid.dT, schema,
                                                  st)], schema.step_columns(cfg.microgrid.J))
        self.delta_prev = {n: int(v) for n, v in d.delta.items()}

    def _in_order(self, inputs: dict[str, float]) -> list[dict[str, float]]:
        """The step's writes in an order whose every intermediate state is valid: the
        on/off bits of units switched off first (an FC off ignores its setpoint),
        then setpoints and gains, then the bits of units switched on (an FC comes
        on at its new setpoint, never at the 0 an off FC had)."""
        off = {n: v for n, v in inputs.items() if n.startswith("delta_") and not v
               and self.delta_prev.get(n[len("delta_"):], 1)}
        rest = {n: v for n, v in inputs.items() if not n.startswith("delta_")}
        on = {n: v for n, v in inputs.items() if n.startswith("delta_") and n not in off}
        return [part for part in (off, rest, on) if part]

    def _commit_value(self, k: int) -> dict[str, float]:
        """The step counter's write that commits step ``k`` (none without one)."""
        return {"step": float(k + 1)} if "step" in self.bench.map.registers else {}

    def _state(self, readings) -> dict[str, dict]:
        out: dict[str, dict] = {}
        for _, src, kw, unit, scale in self.schema.states:
            out.setdefault(kw, {})[unit] = readings[src].value * scale
        return out

    def _state_template(self) -> dict[str, dict]:
        out: dict[str, dict] = {}
        for _, _, kw, unit, _ in self.schema.states:
            out.setdefault(kw, {})[unit] = 0.0
        return out

    # -- the run -------------------------------------------------------------------------
    def run(self) -> str:
        cfg, K = self.cfg, self.cfg.steps
        self._events: list[dict] = []
        self.pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="solve")
        link = self.bench.open()
        request = {"config": cfg.to_toml(), "configuration": self.name,
                   "bench": self.bench.describe()}
        try:
            with stop_on_signals() as stop, self.folder.locked():
                st = self.folder.status()
                k0 = self._begin(st, request)
                if "t" not in self.bench.map.registers:   # the wall clock: from the first start
                    start = (self.folder.status() or {}).get("wall_start", time.time())
                    self.clock.t = (time.time() - start) * self.bench.serve.speed
                    self.clock.wall = time.monotonic()
                if st is not None and st.get("status") == "complete":
                    return f"the served run in {self.folder.path} is complete"
                if k0 < K:
                    self._warm_up(k0)
                    self.folder.set_status(warm_up_s=round(self.warm_up_s, 4))
                reported: set = set()
                k = k0
                while k < K:
                    k_at, t = self._boundary(link, k, stop, reported)
                    boundary_wall = time.monotonic()
                    if k_at > k:
                        self.event(k, "missed", f"the plant is at t = {t:.1f} s: intervals "
                                   f"{k}..{k_at - 1} passed without this controller; they "
                                   "kept the setpoints written before", t)
                        k = k_at
                        if k >= K:
                            break
                    self.step(link, k, t, boundary_wall)
                    self._commit(k + 1)
                    reported.clear()
                    k += 1
                self._finish()
                return (f"served {K - k0} intervals; faults: "
                        f"{json.dumps(self.counts) if self.counts else 'none'}; results in "
                        f"{self.folder.path}")
        except Interrupted:
            self._flush_events()
            raise
        except OSError as exc:
            raise RunFolderError(io_message(exc, f"the served run in {self.folder.path}")
                                 ) from None
        finally:
            link.close()
            self.pool.shutdown(wait=True)

    def _warm_up(self, k: int) -> None:
        """One solve before the first boundary, from the topology's initial state, and
        the plan state put back: a first solve pays for loading and setting up the
        solver once (several times a later one's), which the first deadline need
        not. Plans do not depend on an earlier solve beyond the plan state."""
        state = self.mpc.plan_state()
        f, _ = forecast_of(self.forecaster, k, self.conf, self.K_scen)
        x0 = self.cfg.topology.x0()
        roles = {kw: dict.fromkeys(units, 0.0) for kw, units in self._state_template().items()}
        t = time.perf_counter()
        self.mpc.solve(x0=x0, delta_prev=dict(self.delta_prev), **roles, **f)
        self.warm_up_s = time.perf_counter() - t
        self.mpc.restore_plan(state)

    def _flush_events(self) -> None:
        self.folder.append("events.csv", self._events, TABLES["events.csv"])
        self._events = []

    def _commit(self, k_done: int) -> None:
        self._flush_events()
        extra = {"delta_prev": self.delta_prev, "counts": self.counts,
                 "requests": self.requests,
                 "plan_age": self.plan_age, "last_written": self.last_written}
        state = self.mpc.plan_state()
        if self.last_plan is not None:
            state = {**state, **self.last_plan.to_arrays("bench_plan.")}
        self.folder.checkpoint(k_done, state, extra)
        self.folder.set_status(status="running", steps_done=k_done)

    def _begin(self, st: dict | None, request: dict) -> int:
        self.delta_prev = self.cfg.topology.delta0()
        self.last_plan, self.plan_age = None, 0
        self.last_written = None
        if st is None:
            files = ["steps.csv", *TABLES, "checkpoint", "config.toml", "provenance.json",
                     "metrics.json"]
            self.folder.set_status(format=FORMAT, status="running", request=request,
                                   files=files, wall_start=time.time())
            atomic_write(self.folder.path / "config.toml", self.cfg.to_toml().encode())
            self._provenance()
            return 0
        if st.get("format") != FORMAT:
            raise RunFolderError(f"{self.folder.path / ServeFolder.MARKER} is of another "
                                 "format; serve into a new --out")
        if st.get("request", {}).get("config") != request["config"] or \
                st["request"].get("configuration") != self.name:
            raise RunFolderError(f"{self.folder.path} holds a served run of another "
                                 "configuration; resume it with its own --config and "
                                 "--configuration, or choose a new --out")
        if st.get("status") == "complete":
            return self.cfg.steps
        point = self.folder.resume_point()
        if point is None:
            return 0
        meta, plan = point
        self.delta_prev = {n: int(v) for n, v in meta["delta_prev"].items()}
        self.counts = dict(meta.get("counts", {}))
        self.requests = int(meta.get("requests", 0))
        self.plan_age = int(meta.get("plan_age", 0))
        lw = meta.get("last_written")
        self.last_written = (int(lw[0]), dict(lw[1])) if lw else None
        if any(n.startswith("bench_plan.") for n in plan):
            self.last_plan = Decision.from_arrays(plan, "bench_plan.")
        self.mpc.restore_plan({n: v for n, v in plan.items()
                               if not n.startswith("bench_plan.")})
        self.event(int(meta["k_done"]), "resumed", f"from the checkpoint after step "
                   f"{int(meta['k_done']) - 1}")
        return int(meta["k_done"])

    def _provenance(self) -> None:
        atomic_write(self.folder.path / "provenance.json", json.dumps(
            {"bench": self.bench.describe(), "gains": self.name,
             "seed": self.cfg.forecast.seed,
             **made_with(("pymodbus", "asyncua")),
             "config_sha256": sha256_text(self.cfg.to_toml())},
            indent=1).encode())

    def _finish(self) -> None:
        """metrics.json: the intervals of the run, those this controller stepped (the
        rest passed while it could not reach the plant: ``missed``), the faults."""
        self._flush_events()
        f = self.folder.path / "steps.csv"
        stepped = max(f.read_bytes().count(b"\n") - 1, 0) if f.exists() else 0
        atomic_write(self.folder.path / "metrics.json", json.dumps(
            {"intervals": self.cfg.steps, "steps": stepped, "faults": self.counts,
             "requests": self.requests}, indent=1).encode())
        self.folder.set_status(status="complete", steps_done=stepped)


def serve(cfg: ExperimentConfig, configuration: str, bench: Bench, out: str | Path,
          quiet: bool = False) -> str:
    """Serve ``configuration`` against the bench until ``[run] hours`` are stepped."""
    return Server(cfg, configuration, bench, out, quiet).run()
