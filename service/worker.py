"""What runs inside a worker process: one identification job, reported through the DB.

Every write is fenced by the job's ``attempt``: a worker from a pool that was rebuilt,
or from before a server restart, finds its attempt superseded and stops, so it can
never overwrite a newer run. A worker asked to stop (SIGTERM: pool shutdown after
another worker died) puts its job back in the queue before it exits; a worker that is
killed outright leaves its job ``running``, which the server then marks ``failed``.
"""
from __future__ import annotations

import importlib
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Mapping, Sequence
from typing import Any

from sqlalchemy import update

from antid.errors import AntidError
from fieldlogs import FieldLogError
from service.db import Database, JobRow, ModelRow, new_id, utcnow
from service.labels import one_line, relabel

PROGRESS_INTERVAL_S = 0.2  # at most this often a progress row update per job
PARENT_POLL_S = 1.0        # how often a worker checks that its server is alive

_db: Database | None = None
_current_job: tuple[str, int] | None = None


class _Stop(BaseException):
    """Raised by the SIGTERM handler to unwind the running job."""


class _Superseded(BaseException):  # not Exception: the pipeline must not swallow it
    """The job's attempt changed under us (re-queued elsewhere): stop quietly."""


def init_worker(db_url: str, server_pid: int) -> None:
    """Pool initializer: one engine per process, SIGTERM handling, and an end with the server
    (``server_pid``: given, not read here, for a server killed while this process starts)."""
    global _db
    _db = Database(db_url)
    signal.signal(signal.SIGTERM, _on_sigterm)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the server, which shuts the pool down
    threading.Thread(target=_exit_with_parent, args=(server_pid,), name="parent-watch", daemon=True).start()


def _exit_with_parent(parent: int) -> None:
    """A server killed outright (SIGKILL) cannot stop its pool: the workers, re-parented, would run
    on (and a job could still be written after the server's end). Its job stays ``running`` and
    is re-queued at the next start."""
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    os._exit(1)


def warm() -> None:
    """Import the science now, so that the first job does not wait for it (submitted at startup)."""
    importlib.import_module("antid.identification.pipeline")


def _on_sigterm(_signum, _frame) -> None:
    if _current_job is None:
        os._exit(0)
    raise _Stop


def _set(job_id: str, attempt: int, *, only_state: str | None = None, **values: Any) -> bool:
    """Update the job if it is still ours (same attempt); returns whether it was."""
    assert _db is not None
    stmt = update(JobRow).where(JobRow.id == job_id, JobRow.attempt == attempt)
    if only_state:
        stmt = stmt.where(JobRow.state == only_state)
    with _db.write() as s:
        return s.execute(stmt.values(**values)).rowcount == 1


def run_job(job_id: str, attempt: int, paths: Sequence[str], labels: Mapping[str, str],
            params: Mapping[str, Any]) -> str:
    """Identify a model from ``paths`` for job ``job_id``; returns the final state."""
    global _current_job
    from antid.identification.pipeline import identify_logs

    if not _set(job_id, attempt, only_state="queued", state="running", progress=0.0,
                worker_pid=os.getpid(), started_at=utcnow(), message="starting"):
        return "superseded"
    _current_job = (job_id, attempt)
    last = 0.0

    def progress(fraction: float, message: str = "") -> None:
        nonlocal last
        now = time.monotonic()
        if now - last < PROGRESS_INTERVAL_S:
            return
        last = now
        fraction = min(max(float(fraction), 0.0), 1.0)
        if not _set(job_id, attempt, only_state="running", progress=fraction, message=str(message)[:200]):
            raise _Superseded

    try:
        drive = None
        if params.get("drive"):  # a built-in name, checked when the job was accepted
            from antid.analytical.antennas import load_antenna

            drive = load_antenna(params["drive"])
        doc = identify_logs(list(paths), input=params.get("input"), output=params.get("output"),
                            order=params.get("order"), drive=drive, progress=progress,
                            holdout=None if params.get("holdout") == "none" else params.get("holdout", 0.3)).model
        model_id = new_id()
        doc.id = model_id
        document = relabel(doc.to_dict(), labels)
        assert _db is not None
        with _db.write() as s:  # model row and job outcome in one transaction, or neither
            done = s.execute(update(JobRow).where(JobRow.id == job_id, JobRow.attempt == attempt,
                                                  JobRow.state == "running")
                             .values(state="done", progress=1.0, model_id=model_id, message="done",
                                     finished_at=utcnow())).rowcount == 1
            if not done:
                raise _Superseded
            s.add(ModelRow(id=model_id, log_id=params["log_id"], job_id=job_id, kind=doc.kind,
                           antenna=doc.antenna, axis=doc.axis, document=document))
        return "done"
    except _Superseded:
        return "superseded"
    except _Stop:
        _set(job_id, attempt, only_state="running", state="queued", progress=0.0, worker_pid=None,
             message="interrupted by a pool shutdown; re-queued")
        os._exit(0)
    except (AntidError, FieldLogError) as exc:  # the user's data or parameters
        _set(job_id, attempt, state="failed", error=one_line(exc, labels), finished_at=utcnow())
        return "failed"
    except MemoryError:
        _set(job_id, attempt, state="failed", error="out of memory during identification",
             finished_at=utcnow())
        return "failed"
    except Exception as exc:  # a bug: record it on the job, keep the traceback in the server log
        traceback.print_exc(file=sys.stderr)
        _set(job_id, attempt, state="failed", finished_at=utcnow(),
             error=f"internal error: {type(exc).__name__}: {one_line(exc, labels)}")
        return "failed"
    finally:
        _current_job = None
