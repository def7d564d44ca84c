"""Identification jobs off the event loop, in a pool of worker processes.

The workers report state and progress through the database (``service.worker``), so
``GET /v1/jobs/{id}`` reads one row. This module submits jobs, re-queues work at
startup, and rebuilds the pool when a worker process dies: the job whose worker
died is marked ``failed`` with the reason, jobs that had not started (or were put
back by their worker) run again on the new pool. ``concurrent.futures`` reports the
death only as ``BrokenProcessPool`` on every pending future, hence the bookkeeping.
"""
from __future__ import annotations

import logging
import multiprocessing
import os
import threading
from concurrent import futures
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from sqlalchemy import select, update

from service.db import Database, JobRow, LogRow, utcnow
from service.store import BlobStore
from service.worker import init_worker, run_job, warm

log = logging.getLogger("antid.service")

MAX_ATTEMPTS = 3  # a job interrupted this often (restarts, pool rebuilds) is failed, not retried
STOP_TIMEOUT_S = 10.0  # a worker asked to stop gets this long to put its job back
DIED = "the worker process died while running this job (killed by a signal or out of memory)"


class JobRunner:
    def __init__(self, db: Database, store: BlobStore, workers: int, shutdown_grace_s: float) -> None:
        self.db = db
        self.store = store
        self.workers = workers
        self.shutdown_grace_s = shutdown_grace_s
        self._lock = threading.Lock()
        self._closed = False
        self._executor = self._new_executor()
        # job id -> (executor it went to, attempt): to sort out who was hit when a pool breaks
        self._submitted: dict[str, tuple[ProcessPoolExecutor, int]] = {}
        self._futures: set[Future] = set()   # of the jobs submitted and not finished

    def _new_executor(self) -> ProcessPoolExecutor:
        # spawn, not fork: the server process has threads (event loop, thread pool, DB pool)
        return ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=init_worker, initargs=(self.db.url, os.getpid()))

    def start(self) -> None:
        """At startup: warm the workers up, then recover the jobs a previous run left.

        Jobs left ``running`` by a dead server run again (or fail after MAX_ATTEMPTS),
        ``queued`` ones are submitted. Nothing stays ``running``.
        """
        for _ in range(self.workers):
            self._executor.submit(warm).add_done_callback(self._warmed)
        with self.db.write() as s:
            for job in s.scalars(select(JobRow).where(JobRow.state == "running")):
                if job.attempt >= MAX_ATTEMPTS:
                    job.state, job.finished_at = "failed", utcnow()
                    job.error = f"interrupted {job.attempt} times (server restarts); not retried"
                else:
                    job.state, job.attempt, job.progress, job.worker_pid = "queued", job.attempt + 1, 0.0, None
                    job.message = "re-queued: the server stopped while this job was running"
        with self.db.read() as s:
            queued = s.scalars(select(JobRow.id).where(JobRow.state == "queued").order_by(JobRow.created_at)).all()
        for job_id in queued:
            self.submit(job_id)

    @staticmethod
    def _warmed(future: Future) -> None:
        if not future.cancelled() and future.exception() is not None:
            log.error("worker warm-up failed: %r", future.exception())

    def submit(self, job_id: str) -> None:
        """Send a ``queued`` job to the pool."""
        with self.db.read() as s:
            job = s.get(JobRow, job_id)
            logrow = s.get(LogRow, job.log_id)
            attempt, params = job.attempt, dict(job.params, log_id=job.log_id)
        path = str(self.store.path(logrow.sha256))
        with self._lock:
            if self._closed:
                return  # stays queued; the next start picks it up
            executor = self._executor
            self._submitted[job_id] = (executor, attempt)
            try:
                future = executor.submit(run_job, job_id, attempt, [path], {path: f"log {logrow.id}"}, params)
            except BrokenProcessPool:
                future = Future()
                future.set_exception(BrokenProcessPool("pool broken before submission"))
        with self._lock:
            self._futures.add(future)
        future.add_done_callback(lambda f: self._finished(job_id, executor, attempt, f))

    def _finished(self, job_id: str, executor: ProcessPoolExecutor, attempt: int, future: Future) -> None:
        with self._lock:
            self._futures.discard(future)
        if future.cancelled():
            return  # shutdown with the job still queued: the next start submits it
        exc = future.exception()
        if isinstance(exc, BrokenProcessPool):
            self._pool_broke(executor)
            return
        with self._lock:
            if self._submitted.get(job_id) == (executor, attempt):
                del self._submitted[job_id]
        if exc is None:
            return  # the worker wrote the outcome
        # run_job handles every exception of the job itself: this is pickling or the like
        log.error("job %s: %s: %s", job_id, type(exc).__name__, exc)
        with self.db.write() as s:
            s.execute(update(JobRow).where(JobRow.id == job_id, JobRow.attempt == attempt,
                                           JobRow.state.in_(("queued", "running")))
                      .values(state="failed", error=f"internal error: {type(exc).__name__}: {exc}",
                              finished_at=utcnow()))

    def _pool_broke(self, broken: ProcessPoolExecutor) -> None:
        with self._lock:
            if self._executor is not broken or self._closed:
                return  # another future of the same pool got here first
            self._executor = self._new_executor()
            hit = {j: a for j, (e, a) in self._submitted.items() if e is broken}
        log.warning("a worker process died; pool rebuilt; %d job(s) affected", len(hit))
        # The dead pool's manager thread runs this callback: wait for it elsewhere.
        threading.Thread(target=self._settle, args=(broken, hit), daemon=True).start()

    def _settle(self, broken: ProcessPoolExecutor, hit: dict[str, int]) -> None:
        broken.shutdown(wait=True)  # the surviving workers have put their jobs back by now
        requeue = []
        with self.db.write() as s:
            for job_id, attempt in hit.items():
                job = s.get(JobRow, job_id)
                if job is None or job.attempt != attempt or job.state in ("done", "failed"):
                    continue
                if job.state == "running":
                    job.state, job.error, job.finished_at = "failed", DIED, utcnow()
                elif job.attempt >= MAX_ATTEMPTS:
                    job.state, job.finished_at = "failed", utcnow()
                    job.error = f"interrupted {job.attempt} times (worker processes died); not retried"
                else:
                    job.attempt += 1
                    requeue.append(job_id)
        with self._lock:
            for job_id in hit:
                if self._submitted.get(job_id, (None,))[0] is broken:
                    del self._submitted[job_id]
        for job_id in requeue:
            self.submit(job_id)

    def shutdown(self) -> None:
        """Give running jobs ``shutdown_grace_s`` to finish, then stop their workers, which put
        their jobs back in the queue (``service.worker``'s SIGTERM handler); queued jobs stay
        queued in the DB. Either way the next start runs them: a stop must not wait for an
        identification of an hour's log."""
        with self._lock:
            self._closed = True
            executor = self._executor
            running = list(self._futures)
            # the pool has no public way to stop its processes, and forgets them on shutdown
            procs = list((executor._processes or {}).values())
        executor.shutdown(wait=False, cancel_futures=True)
        futures.wait(running, timeout=self.shutdown_grace_s)
        for proc in procs:
            if proc.is_alive():
                proc.terminate()     # SIGTERM: the worker re-queues its job and exits
        for proc in procs:
            proc.join(STOP_TIMEOUT_S)    # a long C call delays the handler; past that, SIGKILL
            if proc.is_alive():
                proc.kill()
                proc.join()
