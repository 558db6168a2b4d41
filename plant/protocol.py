"""What the co-simulation master asks of a plant: the :class:`Plant` protocol.

A plant is anything the master can step. It takes named inputs, held until
they change; it advances to a communication point; it gives named outputs;
and it saves and restores its whole state as bytes, so a run stopped by
kill -9 resumes bit for bit. Names are the FMU's: ``u_F``, ``chi_B``,
``delta_F``, ``w_L`` in; ``p_F``, ``mu``, ``x_B``, ``lim_B`` out
(:mod:`plant.generate` names them for any topology).

Implementations:

- :class:`plant.fmu.FMUPlant`, an FMI 2.0 co-simulation FMU, which is what
  every study runs;
- :class:`plant.reference_plant.ReferencePlant`, the phasor plant's equations
  written again in Python, used to check the FMU and the loop against an
  independent statement.

A new form of plant is one more class. That could be an FMU of another FMI
version or interface, or a plant on a bench behind a network protocol.

A :class:`PlantFactory` makes a run's plant instances. It also says what
identifies them: a resumed run must meet the same plant it started with, and
a run's provenance records which plant that was.

The master (:mod:`cosim.engine.loop`), the zoom and the sensitivity and ramp
studies use only what is declared here.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np


class PlantError(RuntimeError):
    """A plant call failed; ``messages`` holds what the plant logged."""

    def __init__(self, message: str, messages: list[str] | None = None):
        self.messages = list(messages or [])
        detail = ("\n  " + "\n  ".join(self.messages)) if self.messages else ""
        super().__init__(message + detail)


@runtime_checkable
class Plant(Protocol):
    """One plant instance, from its start (a synchronized steady state of its
    first inputs) to :meth:`close`."""

    time: float                  # the plant's clock, s
    inputs: tuple[str, ...]      # the names :meth:`set` takes
    outputs: tuple[str, ...]     # the names :meth:`get_vector`/:meth:`get_flags` give

    def set(self, **inputs: float) -> None:
        """Set inputs by name; they hold until changed (zero-order hold)."""

    def step_to(self, t: float) -> None:
        """Advance to the communication point ``t`` (s), after :attr:`time`."""

    def get_vector(self, names: tuple[str, ...]) -> np.ndarray:
        """The current values of Real outputs (or inputs), in the order of ``names``."""

    def get_flags(self, names: tuple[str, ...]) -> np.ndarray:
        """The current values of Boolean outputs, as 0/1 integers."""

    def sweep(self, times: np.ndarray, inputs: Mapping[str, np.ndarray],
              record: tuple[str, ...], flags: tuple[str, ...] = ()
              ) -> tuple[np.ndarray, np.ndarray]:
        """Step through the communication points ``times`` (``times[0]`` is
        :attr:`time`), setting the Real ``inputs`` to their ``i``-th values before
        the step to ``times[i + 1]``; the ``record`` and ``flags`` after every
        step, one row each. :class:`Sweeps` gives it from the methods above."""

    def serialize(self) -> bytes:
        """The whole state as bytes, for resuming in another process."""

    def deserialize(self, data: bytes, time: float) -> None:
        """Continue from a state :meth:`serialize` gave, at the plant time ``time``."""

    def close(self) -> None:
        """End the instance; later calls raise :class:`PlantError`."""


class Sweeps:
    """:meth:`Plant.sweep` made of :meth:`Plant.set`, :meth:`Plant.step_to`,
    :meth:`Plant.get_vector` and :meth:`Plant.get_flags`, with the checks every
    implementation owes its caller. A plant with a faster path (the FMU's, one
    C call per signal group) overrides it and gives the same numbers."""

    def sweep(self, times, inputs, record, flags=()):
        times = check_sweep(self, times, inputs)
        n = len(times) - 1
        out = np.empty((n, len(record)))
        out_flags = np.empty((n, len(flags)), dtype=int)
        for i in range(n):
            if inputs:
                self.set(**{name: float(v[i]) for name, v in inputs.items()})
            self.step_to(float(times[i + 1]))
            out[i] = self.get_vector(record)
            if flags:
                out_flags[i] = self.get_flags(flags)
        return out, out_flags


def on_off(name: str, value) -> bool:
    """An on/off input of any plant: True, False, 0 or 1 (a table's 1.0 too); a
    string or another number is refused (PlantError), since bool("off") is True."""
    if isinstance(value, bool | np.bool_) or (isinstance(value, int | float | np.number)
                                              and value in (0, 1)):
        return bool(value)
    raise PlantError(f"{name} = {value!r} must be True or False (or 0 or 1)")


def check_sweep(plant: Plant, times, inputs: Mapping[str, np.ndarray]) -> np.ndarray:
    """``times`` as an array, refused with a :class:`PlantError` unless it starts at
    the plant's time, has two points or more and increases strictly, and every
    input has a value for every step (the input names are the plant's to check)."""
    times = np.asarray(times, dtype=float)
    n = len(times) - 1
    if n < 1 or abs(times[0] - plant.time) > 1e-9 * max(1.0, abs(plant.time)):
        raise PlantError(f"sweep: times must start at the plant time {plant.time:g} s "
                         "and hold at least two points")
    if np.any(np.diff(times) <= 0):
        raise PlantError("sweep: times must increase strictly")
    for name, v in inputs.items():
        if np.shape(v)[0] < n:
            raise PlantError(f"sweep: input {name} has {np.shape(v)[0]} values for {n} steps")
    return times


@runtime_checkable
class PlantFactory(Protocol):
    """Makes the plant instances of a run and says which plant they are."""

    name: str   # how provenance and messages name it ("fmu", "reference")

    def open(self, parameters: Mapping[str, float], inputs: Mapping[str, float],
             start_time: float = 0.0, instance_name: str = "plant") -> Plant:
        """A new instance: ``parameters`` set, started in the synchronized steady
        state of ``inputs`` at ``start_time``."""

    def identity(self) -> dict[str, str]:
        """What a resumed run's plant must equal (stored in the run's request):
        the digest of what the plant is made from."""

    def provenance(self) -> dict:
        """What a run's ``provenance.json`` records of the plant (the identity and
        what was built from it)."""

    def changed(self, recorded: Mapping) -> str | None:
        """Why a run whose request recorded ``recorded`` cannot continue on this
        plant (its saved state belongs to another), or None."""
