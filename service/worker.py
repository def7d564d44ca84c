"""What runs inside a worker process: one identification job, reported through the DB.

Every write is fenced by the job's ``attempt``: a worker from a pool that was replaced,
or from before a server restart, finds its attempt superseded and stops, so it can
never overwrite a newer run. A worker asked to stop (SIGTERM: a server's stop, past its
grace) puts its job back in the queue before it exits; a worker that is killed outright
leaves its job ``running``, which the server then marks ``failed`` (``service.jobs``).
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

from .db import Database
from .labels import one_line, relabel
from .store import check_blob
from .tables import JobRow, JobState, ModelRow, new_id, utcnow

__all__ = ["init_worker", "run_job", "warm", "watch_server"]

PROGRESS_INTERVAL_S = 0.2  # at most this often a progress row update per job
SERVER_POLL_S = 0.5        # how often a worker checks that its server is alive
STOPPED_EXIT = 128 + signal.SIGTERM  # not 0: pebble reports a job's worker gone only on an error exit

_db: Database | None = None
_current_job: tuple[str, int] | None = None


class _Stop(BaseException):
    """Raised by the SIGTERM handler to unwind the running job."""


class _Superseded(BaseException):  # not Exception: the pipeline must not swallow it
    """The job's attempt changed under us (re-queued elsewhere): stop quietly."""


def init_worker(db_url: str, server_pid: int) -> None:
    """Pool initializer: one engine per process, SIGTERM handling, an end with the server, and
    the science imported before the first job (already done in a preloaded fork server).

    Parameters
    ----------
    db_url : str
        The service's database URL.
    server_pid : int
        The server's pid: the worker ends when that process does.
    """
    global _db
    _db = Database(db_url)
    signal.signal(signal.SIGTERM, _on_sigterm)    # in place of pebble's, which exits at once
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the server, which stops the pool
    watch_server(server_pid)
    try:  # a failed initializer would break the pool (pebble): leave the error to the first job
        warm()
    except Exception:
        traceback.print_exc(file=sys.stderr)


def watch_server(server_pid: int) -> None:
    """End this process when the server ``server_pid`` ends (a thread polls it: ``_exit_with_server``).

    Parameters
    ----------
    server_pid : int
        The server's pid.
    """
    threading.Thread(target=_exit_with_server, args=(server_pid,), name="server-watch", daemon=True).start()


def _exit_with_server(server_pid: int) -> None:
    """A server killed outright (SIGKILL) cannot stop its pool: the workers would run on (and a job
    could still be written after the server's end). Their parent is the fork server, which lives
    as long as they do, so they watch the server's pid itself; their jobs stay ``running`` and
    are re-queued at the next start."""
    while True:
        try:
            os.kill(server_pid, 0)
        except ProcessLookupError:
            os._exit(1)
        except PermissionError:  # the pid is taken by another user's process: the server is gone
            os._exit(1)
        time.sleep(SERVER_POLL_S)


def warm() -> None:
    """Import the science now, so that the first job does not wait for it."""
    importlib.import_module("antid.identification.multichannel")


def _on_sigterm(_signum, _frame) -> None:
    if _current_job is None:
        os._exit(0)
    raise _Stop


def _set(job_id: str, attempt: int, *, only_state: JobState | None = None, **values: Any) -> bool:
    """Update the job if it is still ours (same attempt); returns whether it was."""
    assert _db is not None
    stmt = update(JobRow).where(JobRow.id == job_id, JobRow.attempt == attempt)
    if only_state:
        stmt = stmt.where(JobRow.state == only_state)
    with _db.write() as s:
        return s.execute(stmt.values(**values)).rowcount == 1


def run_job(job_id: str, attempt: int, paths: Sequence[str], labels: Mapping[str, str],
            params: Mapping[str, Any], digests: Sequence[tuple[str, int]] | None = None) -> JobState | None:
    """Identify a model from ``paths`` for job ``job_id``, reporting through its row.

    Parameters
    ----------
    job_id : str
        The job.
    attempt : int
        The attempt this run is: every write requires the row's ``attempt`` to be it.
    paths : Sequence[str]
        The logs' files in the store.
    labels : Mapping[str, str]
        Client-facing names of ``paths`` (``log <id>``), for the document and errors.
    params : Mapping[str, Any]
        The job's ``IdentifyIn`` options and ``log_id`` (the first log's: the model's row names it).
    digests : Sequence[tuple[str, int]] or None
        Each path's SHA-256 and size: the bytes are checked before they are read, and a
        missing, truncated or corrupt log fails the job, naming it.

    Returns
    -------
    JobState or None
        The state it left the job in, ``DONE`` or ``FAILED``; None when another attempt owns
        the job (it was re-queued meanwhile) and this run wrote nothing more.
    """
    global _current_job
    from antid.identification.multichannel import identify_logs

    if not _set(job_id, attempt, only_state=JobState.QUEUED, state=JobState.RUNNING, progress=0.0,
                worker_pid=os.getpid(), started_at=utcnow(), message="starting"):
        return None
    _current_job = (job_id, attempt)
    last = 0.0

    def progress(fraction: float, message: str = "") -> None:
        nonlocal last
        now = time.monotonic()
        if now - last < PROGRESS_INTERVAL_S:
            return
        last = now
        fraction = min(max(float(fraction), 0.0), 1.0)
        if not _set(job_id, attempt, only_state=JobState.RUNNING, progress=fraction, message=str(message)[:200]):
            raise _Superseded

    try:
        for path, (sha, size) in zip(paths, digests or ()):
            found = check_blob(path, sha, size)
            if found.problem:
                _set(job_id, attempt, state=JobState.FAILED, finished_at=utcnow(),
                     error=f"{labels.get(path, 'a log')}: {found.problem}")
                return JobState.FAILED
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
                                                  JobRow.state == JobState.RUNNING)
                             .values(state=JobState.DONE, progress=1.0, model_id=model_id, message="done",
                                     finished_at=utcnow())).rowcount == 1
            if not done:
                raise _Superseded
            s.add(ModelRow(id=model_id, log_id=params["log_id"], job_id=job_id, kind=doc.kind,
                           antenna=doc.antenna, axis=doc.axis, document=document))
        return JobState.DONE
    except _Superseded:
        return None
    except _Stop:
        _set(job_id, attempt, only_state=JobState.RUNNING, state=JobState.QUEUED, progress=0.0, worker_pid=None,
             message="interrupted: its worker was stopped (SIGTERM); re-queued")
        os._exit(STOPPED_EXIT)
    except (AntidError, FieldLogError) as exc:  # the user's data or parameters
        _set(job_id, attempt, state=JobState.FAILED, error=one_line(exc, labels), finished_at=utcnow())
        return JobState.FAILED
    except MemoryError:
        _set(job_id, attempt, state=JobState.FAILED, error="out of memory during identification",
             finished_at=utcnow())
        return JobState.FAILED
    except Exception as exc:  # a bug: record it on the job, keep the traceback in the server log
        traceback.print_exc(file=sys.stderr)
        _set(job_id, attempt, state=JobState.FAILED, finished_at=utcnow(),
             error=f"internal error: {type(exc).__name__}: {one_line(exc, labels)}")
        return JobState.FAILED
    finally:
        _current_job = None
