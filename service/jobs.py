"""Identification jobs off the event loop, in a pebble ``ProcessPool`` of worker processes.

The workers report state and progress through the database (``service.worker``), so
``GET /v1/jobs/{id}`` reads one row. This module submits jobs, re-queues the work a
previous server left, and reacts to a worker's death, which pebble reports on that job's
future alone (``ProcessExpired``) while it replaces the worker: the job is marked
``failed`` with the reason and the other jobs run on. pebble's pool breaks as a whole
only when a worker dies with no job running, or its channels fail (``BrokenProcessPool``,
``ProcessPool.active`` false): then it is replaced, and the jobs it held are sorted out
(failed if they were running, queued again otherwise) once its workers are stopped.

A stop (``shutdown``) leaves queued jobs queued, gives running jobs ``shutdown_grace_s``,
then stops the workers with SIGTERM: each puts its job back in the queue for the next
start (``service.worker``). Every write a worker makes is fenced by the job's ``attempt``.
"""
from __future__ import annotations

import logging
import multiprocessing
import os
import threading
from concurrent import futures
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from pebble import ProcessExpired, ProcessPool
from sqlalchemy import select, update

from .db import Database
from .store import BlobStore
from .tables import JobRow, JobState, LogRow, utcnow
from .worker import init_worker, run_job, warm

__all__ = ["DIED", "MAX_ATTEMPTS", "JobRunner", "requeue_interrupted"]

log = logging.getLogger("antid.service")

MAX_ATTEMPTS = 3  # a job interrupted this often (restarts, broken pools) is failed, not retried
# imported once, in the fork server: the science for the jobs, the plotting and the reader for the
# helpers (service.offload), so that no worker forked from it imports them again
PRELOAD = ["antid.identification.multichannel", "service.worker", "matplotlib.figure",
           "matplotlib.backends.backend_agg", "antid.plots", "service.response", "fieldlogs.inspect"]
DIED = "the worker process died while running this job (killed by a signal or out of memory)"


def worker_context() -> multiprocessing.context.BaseContext:
    """The ``forkserver`` start method, the science preloaded in the fork server.

    Not ``fork``: the server process has threads (event loop, thread pool, DB pool). A fork
    server is started once per server process, single-threaded, imports
    ``antid.identification.multichannel`` once, and forks every worker from there: a worker (a
    replacement for a dead one, or a new pool's) is ready at once instead of importing the
    science anew as ``spawn`` would.

    Returns
    -------
    multiprocessing.context.BaseContext
        The context for the pool.
    """
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ctx


@dataclass(frozen=True)
class _Submitted:
    job_id: str
    attempt: int
    pool: ProcessPool


def requeue_interrupted(db: Database) -> int:
    """Put back in the queue the jobs a previous server left ``running`` (it crashed, or its
    workers were killed outright), ``attempt`` + 1; past ``MAX_ATTEMPTS`` they fail instead.

    Parameters
    ----------
    db : Database
        The service's database.

    Returns
    -------
    int
        How many jobs were found ``running``.
    """
    with db.write() as s:
        jobs = list(s.scalars(select(JobRow).where(JobRow.state == JobState.RUNNING)))
        for job in jobs:
            if job.attempt >= MAX_ATTEMPTS:
                job.state, job.finished_at = JobState.FAILED, utcnow()
                job.error = f"interrupted {job.attempt} times (server restarts); not retried"
            else:
                job.state, job.attempt, job.progress, job.worker_pid = JobState.QUEUED, job.attempt + 1, 0.0, None
                job.message = "re-queued: the server stopped while this job was running"
    return len(jobs)


class JobRunner:
    """The pool of identification workers and the jobs sent to it.

    Parameters
    ----------
    db : Database
        Where jobs are read and their outcome is written.
    store : BlobStore
        Where the jobs' logs are.
    workers : int
        Number of worker processes.
    shutdown_grace_s : float
        On ``shutdown``, how long running jobs may still finish.
    """

    def __init__(self, db: Database, store: BlobStore, workers: int, shutdown_grace_s: float) -> None:
        self.db = db
        self.store = store
        self.workers = workers
        self.shutdown_grace_s = shutdown_grace_s
        self._lock = threading.Lock()
        self._closed = False
        self._pool = self._new_pool()
        self._submitted: dict[Future, _Submitted] = {}   # the futures not finished yet
        self._starting: threading.Thread | None = None

    def _new_pool(self) -> ProcessPool:
        return ProcessPool(max_workers=self.workers, initializer=init_worker, initargs=(self.db.url, os.getpid()),
                           context=worker_context())

    def start(self) -> None:
        """At startup: recover the jobs a previous run left, then start the workers.

        Jobs left ``running`` by a dead server are queued again (or fail after
        ``MAX_ATTEMPTS``) before this returns: nothing stays ``running``. The pool (the fork
        server's first start imports the science) and the queued jobs, in the order they were
        created, are started in a thread, so that the server answers meanwhile.
        """
        requeue_interrupted(self.db)
        self._starting = threading.Thread(target=self._start_pool, name="antid-pool-start", daemon=True)
        self._starting.start()

    def _start_pool(self) -> None:
        with self._lock:
            pool = self._pool
        for _ in range(self.workers):
            pool.schedule(warm).add_done_callback(_warmed)
        with self.db.read() as s:
            queued = s.scalars(select(JobRow.id).where(JobRow.state == JobState.QUEUED)
                               .order_by(JobRow.created_at)).all()
        for job_id in queued:
            self.submit(job_id)

    def submit(self, job_id: str) -> None:
        """Send a ``queued`` job to the pool (after ``shutdown``: left queued for the next start).

        Parameters
        ----------
        job_id : str
            The job's id.
        """
        with self.db.read() as s:
            job = s.get(JobRow, job_id)
            if job is None:
                return   # deleted with its log meanwhile (DELETE /v1/logs/{id}?cascade=true)
            logrows = [s.get(LogRow, log_id) for log_id in job.params.get("logs") or [job.log_id]]
            if None in logrows:
                return
            attempt, params = job.attempt, dict(job.params, log_id=job.log_id)
        paths = [str(self.store.path(row.sha256)) for row in logrows]
        with self._lock:
            if self._closed:
                return
            future, pool = self._schedule(job_id, attempt, paths,
                                          {p: f"log {row.id}" for p, row in zip(paths, logrows)}, params,
                                          [(row.sha256, row.size) for row in logrows])
            self._submitted[future] = _Submitted(job_id, attempt, pool)
        future.add_done_callback(self._finished)

    def _schedule(self, *args) -> tuple[Future, ProcessPool]:
        """``run_job(*args)`` on the pool, replaced first if it broke (call with the lock held)."""
        if not self._pool.active:
            self._replace_pool(self._pool)
        try:
            return self._pool.schedule(run_job, args=args), self._pool
        except RuntimeError:  # it broke since: pebble refuses new work
            self._replace_pool(self._pool)
            return self._pool.schedule(run_job, args=args), self._pool

    def _finished(self, future: Future) -> None:
        with self._lock:
            sub = self._submitted.pop(future, None)
            closed = self._closed
        if sub is None or closed or future.cancelled():
            return  # replaced with its pool, or stopped: the next start (or the new pool) runs it
        exc = future.exception()
        if exc is None:
            return  # the worker wrote the outcome
        if isinstance(exc, ProcessExpired):
            log.warning("job %s: worker %s died (exit code %s)", sub.job_id, exc.pid, exc.exitcode)
            if self._after_death(sub.job_id, sub.attempt):
                self.submit(sub.job_id)
        elif isinstance(exc, BrokenProcessPool):
            with self._lock:
                self._submitted[future] = sub   # sorted out with the other jobs of its pool
                if self._pool is sub.pool:
                    self._replace_pool(sub.pool)
        else:  # run_job handles every exception of the job itself: this is pickling or the like
            log.error("job %s: %s: %s", sub.job_id, type(exc).__name__, exc)
            self._fail(sub.job_id, sub.attempt, f"internal error: {type(exc).__name__}: {exc}")

    def _fail(self, job_id: str, attempt: int, error: str) -> None:
        with self.db.write() as s:
            s.execute(update(JobRow).where(JobRow.id == job_id, JobRow.attempt == attempt,
                                           JobRow.state.in_((JobState.QUEUED, JobState.RUNNING)))
                      .values(state=JobState.FAILED, error=error, finished_at=utcnow()))

    def _after_death(self, job_id: str, attempt: int) -> bool:
        """The worker of job ``job_id`` is gone: fail the job if it was running; if it had not
        started (or its worker put it back), queue it again under a new attempt, unless it
        was interrupted too often. Returns whether to submit it again."""
        with self.db.write() as s:
            job = s.get(JobRow, job_id)
            if job is None or job.attempt != attempt or job.state.final:
                return False
            if job.state == JobState.RUNNING:
                job.state, job.error, job.finished_at = JobState.FAILED, DIED, utcnow()
                return False
            if job.attempt >= MAX_ATTEMPTS:
                job.state, job.finished_at = JobState.FAILED, utcnow()
                job.error = f"interrupted {job.attempt} times (worker processes died); not retried"
                return False
            job.attempt += 1
            return True

    def _replace_pool(self, broken: ProcessPool) -> None:
        """A new pool in place of ``broken`` (call with the lock held); its jobs are sorted out
        in a thread once its workers are stopped (pebble's loops may be the caller)."""
        self._pool = self._new_pool()
        hit = {f: sub for f, sub in self._submitted.items() if sub.pool is broken}
        for f in hit:
            del self._submitted[f]
        log.warning("the worker pool broke; replaced; %d job(s) affected", len(hit))
        threading.Thread(target=self._settle, args=(broken, list(hit.values())), daemon=True).start()

    def _settle(self, broken: ProcessPool, hit: list[_Submitted]) -> None:
        broken.stop()
        broken.join()   # its workers got SIGTERM: a running job was put back in the queue
        for sub in hit:
            if self._after_death(sub.job_id, sub.attempt):
                self.submit(sub.job_id)

    def shutdown(self) -> None:
        """Stop: queued jobs stay queued, running jobs get ``shutdown_grace_s`` to finish, then
        their workers are stopped (SIGTERM) and put them back in the queue (``service.worker``).

        Either way the next start runs them: a stop must not wait for an identification of
        an hour's log.
        """
        if self._starting is not None:
            self._starting.join()   # a pool half started could leave a worker behind
        with self._lock:
            self._closed = True
            pool = self._pool
            pending = list(self._submitted)
        # pebble's cancel() would stop a running job's worker at once: only the others
        running = [f for f in pending if f.running() or not f.cancel()]
        futures.wait(running, timeout=self.shutdown_grace_s)
        pool.stop()
        pool.join()


def _warmed(future: Future) -> None:
    if not future.cancelled() and future.exception() is not None:
        log.error("worker warm-up failed: %r", future.exception())
