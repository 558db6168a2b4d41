"""The one parallel runner: Dask ``distributed``, on a named scheduler or on a
``LocalCluster`` of single-threaded worker processes on this machine.

A campaign submits its runs here; the sensitivity and ramp sweeps map their
cases here. Dask reschedules the tasks of a worker that dies and needs no code
of ours for scheduling, retries or remote workers. The reference study runs its
two runs as its own two processes instead: measured on the 48-h study, a
LocalCluster's start-up makes it slower (``python benchmarks/study_speed.py
--dask-baseline``, see the documentation's speed figures).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from ..errors import RunFolderError

# the address schemes a Dask scheduler listens on
SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


def check_workers(workers: int | None) -> None:
    """--workers: None (one per core) or an integer in [1, 1024]."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or not 1 <= workers <= 1024):
        raise RunFolderError(f"--workers = {workers!r} must be an integer in [1, 1024]")


def check_scheduler(scheduler: str | None) -> None:
    """--scheduler: None or a scheduler address, scheme://host:port."""
    if scheduler is None:
        return
    scheme, sep, rest = scheduler.partition("://") if isinstance(scheduler, str) else ("", "", "")
    host, colon, port = rest.rpartition(":")
    if not (sep and scheme in SCHEMES and host and colon and port.isdigit()
            and 0 < int(port) < 65536):
        raise RunFolderError(f"--scheduler = {scheduler!r} must be an address such as "
                             f"tcp://host:8786 (schemes: {', '.join(SCHEMES)}; a port)")


def connect(scheduler: str | None, workers: int | None):
    """``(client, cluster)``: a client of the named scheduler (cluster None), or of
    a new LocalCluster of ``workers`` single-threaded processes (one per core by
    default), on this machine only, its dashboard on a free port."""
    from distributed import Client, LocalCluster  # Dask only where it runs

    if scheduler is not None:
        check_scheduler(scheduler)
        # the client's own log lines (tracebacks when the scheduler goes away) would bury
        # the one line the campaign prints about it
        for name in [n for n in logging.root.manager.loggerDict if n.startswith("distributed")]:
            logging.getLogger(name).setLevel(logging.CRITICAL)  # each has its own level
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise RunFolderError(f"cannot reach the Dask scheduler at {scheduler}: "
                                 f"{exc}") from None
    n = workers or os.cpu_count() or 1
    # A worker whose task raises, or whose heartbeat races the cluster's close,
    # logs a traceback at ERROR; what went wrong reaches the caller (gather
    # raises, a campaign records the task), so only CRITICAL is let through
    with _sigint_ignored():  # the workers ignore it from their start
        # preload: a worker the nanny restarts later runs dask_setup (below)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address="127.0.0.1:0",
                               silence_logs=logging.CRITICAL, preload=[__name__])
    return Client(cluster), cluster


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while the block runs: a process started meanwhile inherits
    SIG_IGN, which Python keeps, so a worker ignores a terminal's Ctrl-C from its
    first instruction on. A Ctrl-C in these seconds of start-up is lost; the next
    one stops the command."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def dask_setup(worker) -> None:
    """Run by every worker process of a LocalCluster at its start (Dask's preload):
    it ignores SIGINT, also in a worker the nanny restarts later. A Ctrl-C in a
    terminal reaches the whole process group; the parent stops the run and closes
    the cluster, which ends the workers, so a worker's own KeyboardInterrupt would
    only print a traceback over the one line the parent prints."""
    del worker
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def close(client, cluster) -> None:
    """Close what :func:`connect` opened (either may be None), whatever happens."""
    for thing in (client, cluster):
        if thing is not None:
            with contextlib.suppress(Exception):
                thing.close()


@contextlib.contextmanager
def local(workers: int | None) -> Iterator[Any]:
    """A client of a LocalCluster of ``workers`` processes, closed on exit."""
    client, cluster = connect(None, workers)
    try:
        yield client
    except BaseException:
        # the command ends (an interruption, an error its caller reports): the
        # gathers it leaves behind end in AllExit as the client closes, which
        # asyncio would log as tracebacks of tasks nobody awaits any more
        logging.getLogger("asyncio").setLevel(logging.CRITICAL)
        raise
    finally:
        close(client, cluster)


def map_cases(fn: Callable[..., Any], cases: Sequence[tuple], workers: int) -> list[Any]:
    """``[fn(*c) for c in cases]``, in that order, on ``workers`` processes of a
    LocalCluster (in this process for one worker)."""
    if workers <= 1 or len(cases) <= 1:
        return [fn(*c) for c in cases]
    with local(min(workers, len(cases))) as client:
        return client.gather(client.map(fn, *zip(*cases, strict=True), pure=False))
