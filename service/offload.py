"""Work the web process must not do itself, in a small pebble ``ProcessPool`` of helpers.

Rendering a Bode plot (matplotlib: tens of milliseconds to seconds of pure Python) and
checking an uploaded log (decompressing chunks) would hold the web process's GIL, and
with it every other request, however many threads run them; a hostile log would also grow
the web process's memory. They run here instead, in ``HELPER_WORKERS`` processes forked
from the jobs' fork server (``service.jobs.worker_context``, the plotting preloaded there),
each task bounded in time (``TASK_TIMEOUT_S``: the worker is killed, the client gets 503),
each worker replaced after ``MAX_TASKS`` tasks so that what a large log or plot made it
allocate goes back to the system. Concurrency is bounded by the pool's size: more tasks
wait in its queue, off the event loop.

Separate from the identification pool (``service.jobs``): a plot must not wait behind an
hour-long identification, nor an identification's worker be killed by a plot's timeout.
"""
from __future__ import annotations

import asyncio
import logging
import os
import signal
import threading
from collections.abc import Awaitable, Callable, Hashable
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Generic, TypeVar

from fastapi import HTTPException
from pebble import ProcessExpired, ProcessPool
from starlette.concurrency import run_in_threadpool

from .jobs import worker_context
from .worker import watch_server

__all__ = ["HELPER_NAME", "HELPER_WORKERS", "MAX_TASKS", "TASK_TIMEOUT_S", "Offload", "Shared", "init_helper",
           "log_seconds"]

log = logging.getLogger("antid.service")

HELPER_WORKERS = 2      # a plot and an upload check at once; more wait in the queue
TASK_TIMEOUT_S = 60.0   # a matrix model's 5000-point grid renders in seconds: far beyond is a fault
HELPER_NAME = "antid-helper"
MAX_TASKS = 200         # tasks per worker before it is replaced (memory back to the system)

T = TypeVar("T")


def log_seconds(size: int) -> float:
    """The time a helper may take over a log of ``size`` bytes: at 5 MB/s, slower than any log
    decodes on a loaded core, and never less than ``TASK_TIMEOUT_S``."""
    return TASK_TIMEOUT_S + size / 5e6


def init_helper(server_pid: int) -> None:
    """Pool initializer: Ctrl-C goes to the server (which stops the pool), and the helper ends
    with the server even if it was killed outright (``service.worker.watch_server``)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watch_server(server_pid)
    try:   # named in ps and top (and told from the jobs' workers), where Linux allows
        with open("/proc/self/comm", "w") as f:
            f.write(HELPER_NAME)
    except OSError:
        pass


def _ready() -> None:
    """The helpers' first task: it makes pebble start them."""


class Offload:
    """The helper processes; ``await run(fn, *args)`` from the event loop.

    Parameters
    ----------
    workers : int
        Number of helper processes.
    """

    def __init__(self, workers: int = HELPER_WORKERS) -> None:
        self.workers = workers
        self._lock = threading.Lock()
        self._closed = False
        self._pool = self._new_pool()
        self._started: ProcessPool | None = None    # the pool once a task went in: its workers run
        self._starting: threading.Thread | None = None

    def _new_pool(self) -> ProcessPool:
        return ProcessPool(max_workers=self.workers, max_tasks=MAX_TASKS, initializer=init_helper,
                           initargs=(os.getpid(),), context=worker_context())

    def _schedule(self, fn: Callable[..., T], args: tuple, timeout: float):
        with self._lock:
            if self._closed:
                raise HTTPException(503, "the server is stopping")
            if not self._pool.active:   # broken (a helper died while idle, or its channels failed)
                broken, self._pool = self._pool, self._new_pool()
                log.warning("the helper pool broke; replaced")
                threading.Thread(target=broken.stop, daemon=True).start()
            future = self._pool.schedule(fn, args=args, timeout=timeout)
            self._started = self._pool
            return future

    def _schedule_started(self, fn: Callable[..., T], args: tuple, timeout: float):
        """``_schedule`` where it only queues the task (the pool started, not broken, not being
        replaced by another thread), else None."""
        if not self._lock.acquire(blocking=False):
            return None
        try:
            if self._closed or self._pool is not self._started or not self._pool.active:
                return None
            return self._pool.schedule(fn, args=args, timeout=timeout)
        finally:
            self._lock.release()

    async def run(self, what: str, fn: Callable[..., T], *args: Any, timeout: float = TASK_TIMEOUT_S) -> T:
        """``fn(*args)`` in a helper process; its own exceptions are raised here as they are.

        Parameters
        ----------
        what : str
            What the task is, for the 503 message (``the Bode plot``, ``the upload's check``).
        fn : callable
            A module-level function (pickled by name).
        *args
            Its arguments (pickled).
        timeout : float
            Seconds the task may run; then its helper is killed.

        Raises
        ------
        HTTPException
            503 when the task ran out of time, its helper died, or the server is stopping.
        """
        # on the loop once the pool runs: a trip to the thread pool can wait for a new thread to
        # start, which holds the loop (46-126 ms under 40 plot requests on the loaded 2 cores)
        future = self._schedule_started(fn, args, timeout)
        if future is None:   # in a thread: a pool's first task starts its workers (and maybe the
            # fork server, whose preload takes seconds), which pebble does inside schedule()
            future = await run_in_threadpool(self._schedule, fn, args, timeout)
        try:
            return await asyncio.wrap_future(future)
        except TimeoutError:
            raise HTTPException(503, f"{what} took more than {timeout:g} s; refused") from None
        except ProcessExpired as exc:
            log.warning("%s: helper process %s died (exit code %s)", what, exc.pid, exc.exitcode)
            raise HTTPException(503, f"{what}: its helper process died (out of memory?); try again") from None
        except BrokenProcessPool:
            raise HTTPException(503, f"{what}: the helper pool stopped; try again") from None

    def start(self) -> None:
        """Start the helpers in a thread, so that the first plot or upload need not wait for them."""
        self._starting = threading.Thread(target=self._schedule, args=(_ready, (), TASK_TIMEOUT_S),
                                          name="antid-helpers-start", daemon=True)
        self._starting.start()

    def shutdown(self) -> None:
        """Stop the helpers: a task still running is abandoned (its request gets 503)."""
        if self._starting is not None:
            self._starting.join()   # a pool half started could leave a helper behind
        with self._lock:
            self._closed = True
            pool = self._pool
        pool.stop()
        pool.join()


class Shared(Generic[T]):
    """Concurrent requests for one key share one computation (use from the event loop only)."""

    def __init__(self) -> None:
        self._running: dict[Hashable, asyncio.Future[T]] = {}

    def start(self, key: Hashable, make: Callable[[], Awaitable[T]]) -> asyncio.Future[T]:
        """The computation of ``key`` running, or ``make()`` started now as a task."""
        task = self._running.get(key)
        if task is None:
            task = asyncio.ensure_future(make())
            self._running[key] = task
            task.add_done_callback(lambda _: self._running.pop(key, None))
        return task

    async def run(self, key: Hashable, make: Callable[[], Awaitable[T]]) -> T:
        """The result of the computation of ``key`` (``start``)."""
        # shielded: a waiter that goes away must not cancel the others' computation
        return await asyncio.shield(self.start(key, make))

    def cancel(self) -> None:
        """Cancel what is running (at a stop)."""
        for task in list(self._running.values()):
            task.cancel()
