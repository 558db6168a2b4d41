"""SIGINT and SIGTERM end a run, a study or a campaign at a safe point.

The handler only records the signal; :meth:`Stop.check` raises
:class:`cosim.errors.Interrupted` between steps, so a step is written whole or
not at all and the folder stays resumable.
"""

from __future__ import annotations

import contextlib
import signal
import threading

from ..errors import Interrupted


class Stop:
    """Which signal asked the run to stop. The handler only records it: raising from
    a signal handler lets C extensions that poll for signals (CasADi does) swallow
    the exception, and the run went on as if nothing had happened."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def check(self) -> None:
        """Raise :class:`Interrupted` if SIGINT or SIGTERM arrived."""
        if self.signum is not None:
            raise Interrupted(self.signum)


@contextlib.contextmanager
def stop_on_signals():
    """SIGINT and SIGTERM are recorded (main thread only); ``check()`` raises
    :class:`Interrupted` at a safe point, and leaving the block does too."""
    stop = Stop()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum, frame):
        stop.signum = signum

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
        stop.check()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
