"""The virtual lab: a plant FMU on the wall clock behind a Modbus or OPC UA server.

``droopmpc plant-serve`` steps the configured microgrid's plant (the phasor FMU,
or the detailed one) through the closed loop's communication grid
(:func:`cosim.engine.loop.comm_grid`), fed with the realised PV and load of the
configured data, at ``speed`` plant seconds per wall second. It publishes the
measurements a controller reads into the bank after every chunk of steps and
takes the setpoints, gains and on/off bits a client wrote at the next chunk, so
what arrives late is applied late, as on a bench.

With ``hold`` > 0 the lab waits at each interval boundary until the controller
has committed the step (the map's ``step`` counter) or ``hold`` wall seconds have
passed; ``start_wait`` does the same at the start only, so a free-running lab's
first interval begins with its controller's first step. A real plant never
waits; the hold is what lets a served run reproduce ``droopmpc run`` step for
step on an accelerated clock. Before the first commit
the plant is not started: it starts, as in ``droopmpc run``, in the synchronized
steady state of the first setpoints it receives (after a hold that runs out, of
the safe state's).

With ``out`` the lab keeps its own record, in the closed loop's plant-table
columns: ``plant.csv.gz`` (every communication point), ``lab.json`` and a
checkpoint at every boundary; started again on the same folder after a kill it
continues from the last boundary, with the inputs it held there.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import json
import socket
import threading
import time
from dataclasses import dataclass

import numpy as np

from plant import FMUFactory
from plant.bench import Bench
from plant.build import build_fmu
from plant.models import named

from ..config import ExperimentConfig, open_data
from ..engine.folders import OwnedFolder, atomic_write, io_message, plant_member
from ..engine.loop import comm_grid
from ..engine.schema import RunSchema
from ..engine.signals import stop_on_signals
from ..errors import ConfigError, RunFolderError
from .bank import Bank, Faults
from .modbus_server import ModbusServer
from .opcua_server import OpcUaServer
from .safe import safe_inputs

SERVERS = {"modbus": lambda bank, b, w: ModbusServer(bank, b.map, b.link.host, b.link.port),
           "opcua": lambda bank, b, w: OpcUaServer(bank, b.map, b.link.host, b.link.port, w)}
TICK = 0.002      # wall s between the plant loop's looks at the clock and the bank
CHUNK = 32        # communication points stepped at most between two publications
LINGER = 0.5      # wall s the servers stay up after the last interval (a last read-back)


@contextlib.contextmanager
def serving(server, what: str = "the server"):
    """Run a lab server (``start()``/``stop()`` coroutines) in its own thread's event
    loop for the block; RunFolderError in one line if it cannot start."""
    loop = asyncio.new_event_loop()
    started = threading.Event()
    failed: list[BaseException] = []

    def main() -> None:
        asyncio.set_event_loop(loop)
        try:
            loop.run_until_complete(server.start())
        except BaseException as exc:  # noqa: BLE001 - reported by the caller's thread
            failed.append(exc)
            started.set()
            return
        started.set()
        loop.run_forever()

    th = threading.Thread(target=main, name="lab-server", daemon=True)
    th.start()
    started.wait()
    if failed:
        exc = failed[0]
        raise RunFolderError(f"cannot serve {what}: {getattr(exc, 'strerror', None) or exc}")
    try:
        yield server
    finally:
        asyncio.run_coroutine_threadsafe(server.stop(), loop).result(timeout=10)
        loop.call_soon_threadsafe(loop.stop)
        th.join(timeout=10)


class LabFolder(OwnedFolder):
    MARKER = "lab.json"
    WHAT = "virtual lab"


@dataclass
class LabCheckpoint:
    k: int                     # the boundary (interval index) it was taken at
    time: float                # the plant's time there, s
    state: bytes               # the FMU's state
    written: dict[str, float]  # what the clients had written, incl. the step counter
    plant_bytes: int
    plant_sha256: str


class Lab:
    """One virtual lab (module docstring); :meth:`run` serves until the last interval."""

    def __init__(self, cfg: ExperimentConfig, bench: Bench, speed: float, hold: float,
                 model: str = "phasor", faults: str | None = None, out: str | None = None,
                 quiet: bool = False, start_wait: float = 0.0):
        if (hold > 0 or start_wait > 0) and not bench.map.has("step"):
            raise ConfigError(f"--hold and --start-wait wait for the controller's step "
                              f"counter, and bench file {bench.path} maps no signal 'step' "
                              "(give it a holding register, or serve with neither)")
        self.cfg, self.bench, self.speed, self.hold = cfg, bench, speed, hold
        self.start_wait = start_wait
        self.slowest: float | None = None   # the slowest rate an interval ran at, x
        self.quiet = quiet
        topo = cfg.topology
        self.schema = RunSchema.of(topo)
        mapped = bench.map.registers
        self.reads, self.writes = bench.map.mapped(topo, "read"), bench.map.mapped(topo, "write")
        # what the plant itself measures (the clock and the data are the lab's)
        self.measured = tuple(n for n in self.reads if n not in ("t", "w_PV", "w_L"))
        self.faults = Faults.load(faults, tuple(mapped))
        self.data = open_data(cfg.data)
        self.grid = comm_grid(cfg.run, cfg.microgrid.interval_s)
        self.factory = FMUFactory(build_fmu(topology=topo, model=named(model).folder))
        self.model = model
        self.safe = safe_inputs(topo, cfg.microgrid)
        initial = {**{n: 0.0 for n in self.reads}, **self.safe, "step": 0.0}
        for b, x in topo.x0().items():
            initial[f"x_{b}"] = x
        initial["w_PV"] = float(self.data.pv_available(np.array([0.0]))[0])
        initial["w_L"] = float(self.data.load(np.array([0.0]))[0])
        self.bank = Bank({n: v for n, v in initial.items() if n in mapped}, self.faults)
        self.folder = LabFolder(out) if out is not None else None

    # -- the plant's clock -------------------------------------------------------------
    def _publish(self, plant, t: float, w_pv: float, w_l: float) -> None:
        names = self.measured
        vals = dict(zip(names, plant.get_vector(names), strict=True)) if names else {}
        vals.update(t=t, w_PV=w_pv, w_L=w_l)
        self.bank.publish({n: v for n, v in vals.items() if n in self.bank.values}, t)

    def _inputs(self) -> dict[str, float]:
        got = self.bank.get(self.writes)
        return {n: (bool(v >= 0.5) if n.startswith("delta_") else v) for n, v in got.items()}

    def _wait_commit(self, k: int, stop, hold: float) -> None:
        end = time.monotonic() + hold
        while time.monotonic() < end:
            stop.check()
            if self.bank.get(("step",)).get("step", 0.0) >= k + 1:
                return
            self.bank.refresh(self.reads)
            time.sleep(TICK)

    def run(self) -> str:
        """Serve until the last interval of ``[run] hours`` is stepped; the summary."""
        self._probe()
        if self.folder is None:
            with stop_on_signals() as stop:
                return self._loop(stop, None)
        with stop_on_signals() as stop, self.folder.locked():
            return self._loop(stop, self.folder)

    def _probe(self) -> None:
        """Refuse a port another process holds before the folder is touched (the
        server itself starts only after a restarted lab has its checkpoint back)."""
        b = self.bench.link
        with socket.socket() as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                s.bind((b.host, b.port))
            except OSError as exc:
                raise RunFolderError(f"cannot serve {b.protocol} on {b.host}:{b.port}: "
                                     f"{exc.strerror or exc}") from None

    @contextlib.contextmanager
    def _serving(self):
        server = SERVERS[self.bench.link.protocol](self.bank, self.bench,
                                                   (*self.writes, "step"))
        b = self.bench.link
        with serving(server, f"{b.protocol} on {b.host}:{b.port}"):
            yield

    def _say(self, text: str) -> None:
        if not self.quiet:
            print(f"plant-serve: {text}", flush=True)

    def _loop(self, stop, folder: LabFolder | None) -> str:
        cfg = self.cfg
        L, K = cfg.microgrid.interval_s, cfg.steps
        # the record first: a restarted lab serves its checkpoint's state from its
        # first answer, never the start's
        ck = self._begin(folder)
        plant, k0 = None, 0
        h = hashlib.sha256()
        if ck is not None:
            k0 = ck.k
            self.bank.publish(ck.written, ck.time, faults=False)
            plant = self.factory.open(cfg.plant_parameters(), {**self._inputs(), "w_PV": 0.0,
                                                                "w_L": 0.5})
            plant.deserialize(ck.state, ck.time)
            with open(folder.path / "plant.csv.gz", "rb") as fh:
                h.update(fh.read(ck.plant_bytes))
            self._publish(plant, ck.time, *(float(v[0]) for v in
                                            self._realised(np.array([ck.time]))))
        b = self.bench.link
        try:
            with self._serving():
                self._say(f"{self.model} plant of {len(cfg.topology.units)} units on "
                          f"{b.protocol}://{b.host}:{b.port}, {self.speed:g}x, "
                          f"{'hold ' + format(self.hold, 'g') + ' s' if self.hold else 'no hold'}"
                          f", intervals {k0}..{K - 1}")
                for k in range(k0, K):
                    plant = self._one(k, plant, folder, h, stop)
                self.bank.done = True
                if folder is not None:
                    folder.set_status(status="complete", intervals=K)
                time.sleep(LINGER)
        except OSError as exc:
            raise RunFolderError(io_message(exc, "the virtual lab's record")) from None
        finally:
            if plant is not None:
                plant.close()
        return f"served {K - k0} intervals of {L:g} s"

    def _one(self, k: int, plant, folder: LabFolder | None, h, stop):
        """Interval k: the hold, the inputs, the plant's start (at k = 0), the steps."""
        cfg, grid = self.cfg, self.grid
        t_k = k * cfg.microgrid.interval_s
        hold = max(self.hold, self.start_wait) if k == 0 else self.hold
        if hold > 0:
            self._wait_commit(k, stop, hold)
        inputs = self._inputs()
        times = t_k + grid
        w_pv, w_l = self._realised(times)
        if plant is None:
            plant = self.factory.open(cfg.plant_parameters(),
                                      {**inputs, "w_PV": w_pv[0], "w_L": w_l[0]},
                                      start_time=t_k)
        if folder is not None:
            self._checkpoint(folder, k, plant, h)
        table = self._interval(plant, k, times, w_pv, w_l, inputs, stop)
        if folder is not None:
            data = plant_member(table, len(grid) - 1, header=k == 0)
            with open(folder.path / "plant.csv.gz", "ab") as fh:
                fh.write(data)
            h.update(data)
        return plant

    def _realised(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.data.pv_available(times), self.data.load(times)

    def _interval(self, plant, k: int, times, w_pv, w_l, inputs, stop) -> dict:
        """Step one interval on the lab's clock; its rows of the plant table."""
        schema = self.schema
        n = len(times) - 1
        rows = np.empty((n, len(schema.record)))
        flags = np.empty((n, len(schema.flags)), dtype=int)
        applied = {name: np.empty(n) for name in inputs}
        plant.set(**inputs)
        wall0, t0 = time.monotonic(), times[0]
        started = wall0
        i = 0
        while i < n:
            stop.check()
            due = t0 + (time.monotonic() - wall0) * self.speed
            j = int(np.searchsorted(times, due, side="right")) - 1   # last point due
            if j <= i:
                time.sleep(min(TICK, max(0.0, (times[i + 1] - due) / self.speed)))
                continue
            # a plant slower than its clock (the detailed one at a high --speed) still
            # publishes its state and takes writes every CHUNK points, and runs slow
            # rather than fast to catch up: its clock is what it has simulated, and
            # never runs ahead of the speed it was given
            j = min(j, n, i + CHUNK)
            if j < n and due > times[j + 1]:
                wall0 = time.monotonic() - (times[j] - t0) / self.speed
            new = self._inputs()
            if new != inputs:   # a write that arrived while the interval ran
                inputs = new
                plant.set(**inputs)
            for name in applied:
                applied[name][i:j] = float(inputs[name])
            r, f = plant.sweep(times[i:j + 1], {"w_PV": w_pv[i:j + 1], "w_L": w_l[i:j + 1]},
                               schema.record, schema.flags)
            rows[i:j], flags[i:j] = r, f
            self._publish(plant, float(times[j]), float(w_pv[j]), float(w_l[j]))
            i = j
        rate = (times[-1] - times[0]) / max(time.monotonic() - started, 1e-9)
        if rate < 0.9 * self.speed and (self.slowest is None or rate < 0.9 * self.slowest):
            self.slowest = rate
            self._say(f"the plant ran interval {k} at {rate:.0f}x, not {self.speed:g}x: its "
                      "steps take longer than the clock allows")
        return {"t": times[1:], "k": k, "w_PV": w_pv[:-1], "w_L": w_l[:-1],
                **{name: rows[:, c] for c, name in enumerate(schema.record)},
                **{name: applied[name] for name in schema.applied},
                **{name: flags[:, c] for c, name in enumerate(schema.flags)}}

    # -- its folder --------------------------------------------------------------------
    def _begin(self, folder: LabFolder | None) -> LabCheckpoint | None:
        if folder is None:
            return None
        st = folder.status()
        request = {"config": self.cfg.to_toml(), "model": self.model,
                   "bench": self.bench.describe(), "speed": self.speed, "hold": self.hold}
        if st is None:
            folder.set_status(status="running", request=request,
                              files=["plant.csv.gz", "checkpoint", "config.toml"])
            atomic_write(folder.path / "config.toml", self.cfg.to_toml().encode())
            return None
        if st.get("status") == "complete":
            raise RunFolderError(f"{folder.path} holds a complete lab record; it is never "
                                 "overwritten: choose a new --out")
        if st.get("request", {}).get("config") != request["config"] or \
                st["request"].get("model") != self.model:
            raise RunFolderError(f"{folder.path} holds a lab record of another configuration "
                                 "or plant; choose a new --out")
        meta_f = folder.path / "checkpoint" / "checkpoint.json"
        if not meta_f.is_file():
            (folder.path / "plant.csv.gz").unlink(missing_ok=True)
            return None
        meta = json.loads(meta_f.read_text())
        ck = LabCheckpoint(int(meta["k"]), float(meta["time"]),
                           (folder.path / "checkpoint" / f"plant_{int(meta['k'])}.bin"
                            ).read_bytes(),
                           meta["written"], int(meta["plant_bytes"]), meta["plant_sha256"])
        with open(folder.path / "plant.csv.gz", "r+b") as fh:
            kept = fh.read(ck.plant_bytes)
            if hashlib.sha256(kept).hexdigest() != ck.plant_sha256:
                raise RunFolderError(f"{folder.path}/plant.csv.gz does not match its "
                                     "checkpoint; nothing was changed")
            fh.truncate(ck.plant_bytes)
        folder.set_status(status="running")
        return ck

    def _checkpoint(self, folder: LabFolder, k: int, plant, h) -> None:
        d = folder.path / "checkpoint"
        d.mkdir(exist_ok=True)
        table = folder.path / "plant.csv.gz"
        size = table.stat().st_size if table.exists() else 0
        # the state under its boundary's name first, then the note naming it: a kill
        # between the two leaves the previous checkpoint whole
        atomic_write(d / f"plant_{k}.bin", plant.serialize())
        written = self.bank.get((*self.writes, "step")) if "step" in self.bank.values else \
            self.bank.get(self.writes)
        atomic_write(d / "checkpoint.json", json.dumps(
            {"k": k, "time": plant.time, "written": written, "plant_bytes": size,
             "plant_sha256": h.hexdigest()}).encode())
        for old in d.glob("plant_*.bin"):
            if old.name != f"plant_{k}.bin":
                old.unlink(missing_ok=True)

