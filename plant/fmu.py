"""The plant FMU with named signals: the :class:`~plant.protocol.Plant` every study runs.

:class:`FMUPlant` wraps one persistent :class:`fmpy.fmi2.FMU2Slave`. Value
references are looked up once from the model description; callers use names
(``plant.set(u_F=1.2)``, ``plant.get("p_F", "mu")``). FMI errors become
:class:`~plant.protocol.PlantError` carrying the FMU's own log messages.
:class:`FMUFactory` makes a run's instances of one built FMU.
"""

from __future__ import annotations

import contextlib
import math
import shutil
import tempfile
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Real,
    fmi2True,
    fmi2ValueReference,
    free,
)

from .build import build_fmu, fmu_checksum, source_digest
from .protocol import PlantError, check_sweep, on_off

# the inputs of the paper's topology (a larger microgrid's: Plant.inputs)
INPUTS = ("u_F", "u_B", "u_PV", "chi_F", "chi_B", "w_PV", "w_L", "delta_F")


def callbacks(logger) -> fmi2CallbackFunctions:
    """FMI 2.0 callbacks: ``logger(env, instance, status, category, message)`` and
    the C library's calloc/free. Keep the result referenced while the FMU lives."""
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return cb


# the most communication steps one advance() call takes (1e7: 11.6 days at 0.1 s)
MAX_STEPS = 1e7


def _positive(name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating) or not (
            math.isfinite(value) and value > 0):
        raise PlantError(f"{name} = {value!r} must be a finite number > 0 (seconds)")


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    type: str          # "Real", "Boolean", "Integer"
    causality: str     # "input", "parameter", "output"
    unit: str | None
    start: str | None
    description: str


class FMUPlant:
    """One instance of the plant FMU, from initialisation to termination
    (a :class:`~plant.protocol.Plant`).

    Parameters
    ----------
    fmu_path:
        The ``.fmu`` file; built (and cached) from ``fmu/`` when omitted.
    parameters:
        Parameter values by name (``tau_F``, ``X_B``, ...), set before initialisation.
    inputs:
        Initial inputs. The FMU starts in the synchronized steady state of these
        inputs (eq. (8)-(9)), with the battery at ``x_0``.
    """

    def __init__(self, fmu_path: str | Path | None = None,
                 parameters: Mapping[str, float] | None = None,
                 inputs: Mapping[str, float] | None = None, start_time: float = 0.0,
                 instance_name: str = "plant"):
        _check_instance_name(instance_name)
        self._open = False
        self._tmp = None
        self.fmu_path = Path(fmu_path) if fmu_path else build_fmu()
        if not self.fmu_path.is_file() or not zipfile.is_zipfile(self.fmu_path):
            raise PlantError(f"fmu_path = {str(self.fmu_path)!r} is not an FMU (a zip file "
                             "with a modelDescription.xml)")
        try:
            md = read_model_description(str(self.fmu_path))
        except Exception as exc:  # fmpy raises plain exceptions for a bad description
            raise PlantError(f"fmu_path = {str(self.fmu_path)!r} is not a valid FMU: "
                             f"{exc}") from None
        if md.coSimulation is None:
            raise PlantError(f"fmu_path = {str(self.fmu_path)!r} is not a co-simulation FMU")
        self.model_description = md
        self.variables: dict[str, Variable] = {
            v.name: Variable(v.name, v.valueReference, v.type, v.causality, v.unit, v.start,
                             v.description or "")
            for v in md.modelVariables
        }
        self.outputs = tuple(n for n, v in self.variables.items() if v.causality == "output")
        self.inputs = tuple(n for n, v in self.variables.items() if v.causality == "input")
        self.parameters = tuple(n for n, v in self.variables.items() if v.causality == "parameter")
        self._messages: list[str] = []
        self._vr_cache: dict[tuple, list[int]] = {}
        self._tmp = tempfile.mkdtemp(prefix="droopmpc-plant-")
        unzipdir = extract(str(self.fmu_path), unzipdir=self._tmp)
        self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                              modelIdentifier=md.coSimulation.modelIdentifier,
                              instanceName=instance_name)
        self._callbacks = callbacks(self._log)
        self.time = float(start_time)
        try:
            self._call("fmi2Instantiate", self._fmu.instantiate, callbacks=self._callbacks)
            self._open = True
            self._call("fmi2SetupExperiment", self._fmu.setupExperiment, startTime=self.time)
            self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)
            if parameters:
                self._set(parameters, allowed=("parameter",))
            if inputs:
                self._set(inputs, allowed=("input",))
            self._call("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)
        except BaseException:
            self.close()
            raise

    # -- FMI plumbing -----------------------------------------------------------
    def _log(self, env, instance, status, category, message) -> None:
        self._messages.append(message.decode("utf-8", "replace") if message else "")

    def _call(self, name: str, fn, *args, **kwargs):
        if not self._open and name != "fmi2Instantiate":
            raise PlantError(f"{name}: the plant is closed (close() was called or it failed "
                             "to start); create a new Plant")
        start = len(self._messages)
        try:
            return fn(*args, **kwargs)
        except FMICallException:
            raise PlantError(f"{name} failed at t = {self.time:g} s",
                             self._messages[start:]) from None
        except Exception as exc:  # fmpy raises plain Exception from fmi2Instantiate
            raise PlantError(f"{name} failed: {exc}", self._messages[start:]) from None

    def _lookup(self, name: str, allowed: Iterable[str]) -> Variable:
        var = self.variables.get(name)
        if var is None:
            raise PlantError(f"the plant has no variable {name!r}; "
                             f"inputs are {', '.join(self.inputs)}")
        if var.causality not in allowed:
            article = "an" if var.causality[0] in "aeiou" else "a"
            raise PlantError(f"{name!r} is {article} {var.causality} and cannot be set here "
                             f"(allowed: {', '.join(allowed)})")
        return var

    def _set(self, values: Mapping[str, float], allowed: tuple[str, ...]) -> None:
        by_type: dict[str, tuple[list[int], list]] = {}
        for name, value in values.items():
            var = self._lookup(name, allowed)
            vrs, vals = by_type.setdefault(var.type, ([], []))
            vrs.append(var.vr)
            vals.append(_value(name, var.type, value))
        for typ, (vrs, vals) in by_type.items():
            setter = getattr(self._fmu, f"set{typ}")
            self._call(f"fmi2Set{typ}", setter, vrs, vals)

    # -- public API ---------------------------------------------------------------
    def set(self, **inputs: float) -> None:
        """Set inputs by name; they hold until changed (zero-order hold)."""
        self._set(inputs, allowed=("input",))

    def get(self, *names: str) -> dict[str, float]:
        """Current values by name (outputs, inputs or parameters)."""
        out: dict[str, float] = {}
        for name in names:
            var = self._lookup(name, ("input", "parameter", "output"))
            getter = getattr(self._fmu, f"get{var.type}")
            out[name] = self._call(f"fmi2Get{var.type}", getter, [var.vr])[0]
        return out

    def get_vector(self, names: tuple[str, ...]) -> np.ndarray:
        """Current values of Real variables as one array (a single FMI call)."""
        return np.asarray(self._call("fmi2GetReal", self._fmu.getReal,
                                     self._vrs(names, "Real")), dtype=float)

    def get_flags(self, names: tuple[str, ...]) -> np.ndarray:
        """Current values of Boolean variables (e.g. the limit flags) as 0/1 integers."""
        return np.asarray(self._call("fmi2GetBoolean", self._fmu.getBoolean,
                                     self._vrs(names, "Boolean")), dtype=int)

    def _vrs(self, names: tuple[str, ...], typ: str) -> list[int]:
        key = (names, typ)
        if key not in self._vr_cache:
            vars_ = [self._lookup(n, ("input", "parameter", "output")) for n in names]
            wrong = [v.name for v in vars_ if v.type != typ]
            if wrong:
                raise PlantError(f"{', '.join(wrong)} are not {typ} variables")
            self._vr_cache[key] = [v.vr for v in vars_]
        return self._vr_cache[key]

    def step(self, h: float) -> None:
        """Advance the plant by one communication step of ``h`` seconds."""
        _positive("h", h)
        self._call("fmi2DoStep", self._fmu.doStep, currentCommunicationPoint=self.time,
                   communicationStepSize=float(h))
        self.time += float(h)

    def step_to(self, t: float) -> None:
        """Advance to the communication point ``t`` (s). The plant clock is set to
        ``t`` exactly, so a grid of points never drifts by accumulated rounding."""
        _positive("t - time", float(t) - self.time)
        self._call("fmi2DoStep", self._fmu.doStep, currentCommunicationPoint=self.time,
                   communicationStepSize=float(t) - self.time)
        self.time = float(t)

    def sweep(self, times: np.ndarray, inputs: Mapping[str, np.ndarray],
              record: tuple[str, ...], flags: tuple[str, ...] = ()
              ) -> tuple[np.ndarray, np.ndarray]:
        """Step through the communication points ``times`` in one call.

        ``times[0]`` is the current time; before the step to ``times[i + 1]`` the
        Real ``inputs`` are set to their ``i``-th values (held over the step). Returns
        the Real outputs ``record`` and the Boolean ``flags`` (as 0/1) after every
        step, one row each. The FMI calls are exactly those of ``set``,
        ``step_to``, ``get_vector`` and ``get_flags`` in a loop (bit for bit the
        same results), made with value-reference and value arrays built once."""
        names = tuple(inputs)
        in_vr = self._vrs(names, "Real") if names else []
        for name in names:
            self._lookup(name, ("input",))
        times = check_sweep(self, times, inputs)
        n = len(times) - 1
        values = np.empty((n, len(names)))
        for j, name in enumerate(names):
            values[:, j] = np.asarray(inputs[name], dtype=float)[:n]
        rec_vr, flag_vr = self._vrs(record, "Real"), self._vrs(flags, "Boolean") if flags else []
        vr_t, real_t, bool_t = fmi2ValueReference, fmi2Real, fmi2Boolean
        c_in_vr = (vr_t * len(in_vr))(*in_vr)
        c_in = (real_t * len(in_vr))()
        c_rec_vr, c_rec = (vr_t * len(rec_vr))(*rec_vr), (real_t * len(rec_vr))()
        c_flag_vr, c_flag = (vr_t * len(flag_vr))(*flag_vr), (bool_t * len(flag_vr))()
        out = np.empty((n, len(rec_vr)))
        out_flags = np.empty((n, len(flag_vr)), dtype=int)
        fmu, comp = self._fmu, self._fmu.component
        if not self._open:
            raise PlantError("sweep: the plant is closed (close() was called or it failed "
                             "to start); create a new Plant")
        start = len(self._messages)
        i, name = 0, "fmi2SetReal"
        try:
            for i in range(n):
                if in_vr:
                    name = "fmi2SetReal"
                    c_in[:] = values[i].tolist()
                    fmu.fmi2SetReal(comp, c_in_vr, len(in_vr), c_in)
                name = "fmi2DoStep"
                t_next = float(times[i + 1])
                fmu.fmi2DoStep(comp, self.time, t_next - self.time, fmi2True)
                self.time = t_next
                name = "fmi2GetReal"
                fmu.fmi2GetReal(comp, c_rec_vr, len(rec_vr), c_rec)
                out[i] = c_rec
                if flag_vr:
                    name = "fmi2GetBoolean"
                    fmu.fmi2GetBoolean(comp, c_flag_vr, len(flag_vr), c_flag)
                    out_flags[i] = c_flag
        except FMICallException:
            raise PlantError(f"{name} failed at t = {self.time:g} s",
                             self._messages[start:]) from None
        return out, out_flags

    def advance(self, duration: float, dt: float,
                record: tuple[str, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
        """Advance by ``duration`` seconds in communication steps ``dt``.

        Returns the times after each step and the recorded Real outputs (one row
        per step). The last step is shortened to land on ``duration`` exactly.
        """
        _positive("duration", duration)
        _positive("dt", dt)
        n = duration / dt
        # every step's time and record is held in memory: a limit far above any use
        # (the closed loop advances 30 min per call) keeps a typo from asking for TiB
        if not n <= MAX_STEPS:
            raise PlantError(f"advance: duration = {duration!r} s in steps of dt = {dt!r} s is "
                             f"{n:.3g} steps; at most {MAX_STEPS:.0e} per call")
        n = int(np.ceil(n - 1e-9))
        times = np.empty(n)
        data = np.empty((n, len(record)))
        t_end = self.time + duration
        for i in range(n):
            h = min(dt, t_end - self.time)
            self.step(h)
            times[i] = self.time
            if record:
                data[i] = self.get_vector(record)
        return times, data

    # rollback ------------------------------------------------------------------
    def get_state(self):
        """Snapshot of the FMU (fmi2GetFMUstate); restore with :meth:`set_state`."""
        return self._call("fmi2GetFMUstate", self._fmu.getFMUstate), self.time

    def set_state(self, state) -> None:
        fmu_state, time = state
        self._call("fmi2SetFMUstate", self._fmu.setFMUstate, fmu_state)
        self.time = time

    def free_state(self, state) -> None:
        self._call("fmi2FreeFMUstate", self._fmu.freeFMUstate, state[0])

    def serialize(self) -> bytes:
        """The whole FMU state as bytes (for resuming a run in a new process)."""
        state = self._call("fmi2GetFMUstate", self._fmu.getFMUstate)
        try:
            return self._call("fmi2SerializeFMUstate", self._fmu.serializeFMUstate, state)
        finally:
            self._fmu.freeFMUstate(state)

    def deserialize(self, data: bytes, time: float) -> None:
        state = self._call("fmi2DeSerializeFMUstate", self._fmu.deSerializeFMUstate, data)
        try:
            self._call("fmi2SetFMUstate", self._fmu.setFMUstate, state)
        finally:
            self._fmu.freeFMUstate(state)
        self.time = time

    @property
    def raw(self) -> FMU2Slave:
        """The underlying fmpy instance, for FMI calls this class does not wrap."""
        return self._fmu

    @property
    def messages(self) -> list[str]:
        """Everything the FMU logged so far."""
        return list(self._messages)

    def close(self) -> None:
        """Terminate and free the instance; later calls raise PlantError."""
        if self._open:
            with contextlib.suppress(Exception):  # a failed instance may refuse
                self._fmu.terminate()
            self._fmu.freeInstance()
            self._open = False
        if self._tmp:
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> FMUPlant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        with contextlib.suppress(Exception):
            self.close()


def _value(name: str, typ: str, value):
    """``value`` as the FMI type of the variable ``name``; refused (PlantError, one
    line) where it is not one: a Boolean as :func:`~plant.protocol.on_off`, a Real
    or an Integer no boolean (True is not a power of 1 pu)."""
    if typ == "Boolean":
        return on_off(name, value)
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
        raise PlantError(f"{name} = {value!r} must be a number")
    if typ == "Integer":
        if float(value) != int(value):
            raise PlantError(f"{name} = {value!r} must be an integer")
        return int(value)
    return float(value)


def _check_instance_name(name) -> None:
    if not isinstance(name, str) or not name:
        raise PlantError(f"instance_name = {name!r} must be a non-empty string")


@dataclass(frozen=True)
class FMUFactory:
    """The instances of one built FMU (a :class:`~plant.protocol.PlantFactory`).
    Holds only the path, so it travels to worker processes as it is. Its identity
    and :meth:`changed` need no build (class methods): a resumed request is
    checked before the FMU is built (:func:`cosim.engine.policy.plant_of`)."""

    path: Path
    name: str = "fmu"

    def open(self, parameters: Mapping[str, float], inputs: Mapping[str, float],
             start_time: float = 0.0, instance_name: str = "plant") -> FMUPlant:
        return FMUPlant(self.path, parameters=parameters, inputs=inputs,
                        start_time=start_time, instance_name=instance_name)

    @classmethod
    def identity(cls) -> dict[str, str]:
        # the committed sources' digest: a resumed run's saved FMU state is only
        # valid for a build of the same C code
        return {"fmu_source_sha256": source_digest()}

    def provenance(self) -> dict:
        return {"fmu": str(self.path), "fmu_sha256": fmu_checksum(self.path),
                **self.identity()}

    @classmethod
    def changed(cls, recorded: Mapping) -> str | None:
        """Why a run that recorded ``recorded`` (its request) cannot continue on
        this plant, or None."""
        if recorded.get("plant") not in (None, "fmu"):
            return (f"the run started on another plant ({recorded['plant']}), not the FMU "
                    "(its saved state belongs to that one)")
        if recorded.get("fmu_source_sha256") != source_digest():
            return ("the FMU sources changed since the run started (its saved plant state "
                    "belongs to the old build)")
        return None
