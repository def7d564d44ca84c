"""``/v1/logs``: upload, list, describe and delete field logs; start an identification of one.

Uploads are streamed to the store (``service.uploads``), checked by the log reader in a
helper process (``fieldlogs.check_log``: its structure, not every message) and only then
recorded, their signals described just after (``service.descriptions``); the same bytes give
the same log, and restore its blob if the store lost or damaged it. A log that models or jobs
refer to is deleted only with them (``?cascade=true``); otherwise 409 names them.
"""
from __future__ import annotations

import asyncio
import logging
from typing import Annotated, Any

from fastapi import APIRouter, Body, HTTPException, Query, Request
from fastapi.responses import JSONResponse, Response
from sqlalchemy import Text, cast, delete, or_, select
from sqlalchemy.exc import IntegrityError, SQLAlchemyError
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool
from starlette.requests import ClientDisconnect

import fieldlogs

from ...descriptions import PENDING
from ...labels import one_line, relabel
from ...offload import log_seconds
from ...schemas import ConflictOut, ErrorOut, IdentifyIn, JobCreated, LogOut
from ...store import TempBlob
from ...tables import JobRow, LogRow, ModelRow
from ...uploads import BadUpload, UploadTooLarge, receive_upload
from ..deps import ERRORS, Limit, Offset, Services, SvcDep, get_or_404
from .identify import queue_identification

__all__ = ["router"]

log = logging.getLogger("antid.service")

router = APIRouter(prefix="/logs")

UPLOAD_BODY = {"requestBody": {"required": True, "content": {
    "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
    "multipart/form-data": {"schema": {"type": "object", "required": ["file"],
                                       "properties": {"file": {"type": "string", "format": "binary"}}}},
}}}


async def _check(svc: Services, blob: TempBlob, name: str) -> dict[str, Any]:
    """The reader's check of an upload (``fieldlogs.check_log``, in a helper process: decoding
    limits hold there, not in the web process), naming it ``name`` instead of its temporary path.

    A bad log is the client's fault (422, the reader's one-line message); anything but
    a ValueError from the reader is a bug in it and stays a 500.
    """
    path = str(blob.path)
    try:
        info = await svc.offload.run("the upload's check", fieldlogs.check_log, path, timeout=log_seconds(blob.size))
    except ValueError as exc:  # FieldLogError
        raise HTTPException(422, one_line(exc, {path: name})) from None
    return {**relabel(info.to_dict(), {path: name}), PENDING: False}


def _known_log(svc: Services, blob: TempBlob, sha: str) -> LogOut | None:
    """Known bytes give the known log (and restore its blob if the store lost or damaged it)."""
    with svc.db.read() as s:
        existing = s.scalar(select(LogRow).where(LogRow.sha256 == sha))
    if existing is None:
        return None
    with svc.store.mutex:
        if svc.store.check(sha, existing.size).state != "ok":
            blob.commit(replace=True)   # the upload's bytes are the right ones: their hash is the id
    return LogOut.from_row(existing, stored="ok")


def _record_log(svc: Services, blob: TempBlob, sha: str, info: dict[str, Any], filename: str | None) -> LogOut:
    """Make a checked upload durable in the store, and only then record it."""
    row = LogRow(id=sha[:32], sha256=sha, size=blob.size, channels=info.get("channels") or [],
                 duration_s=info.get("duration_s"), meta=info.get("metadata") or {}, info=info, filename=filename)
    with svc.store.mutex:   # a delete of the same bytes cannot unlink the blob between commit and row
        placed = svc.store.check(sha, blob.size).state != "ok"   # else a blob left without its row, intact
        blob.commit(replace=placed)
        try:
            with svc.db.write() as s:
                s.add(row)
        except IntegrityError:  # a concurrent upload of the same bytes committed first
            with svc.db.read() as s:
                row = s.scalar(select(LogRow).where(LogRow.sha256 == sha))
        except SQLAlchemyError:   # e.g. the database's disk is full (507): no blob left without its row
            if placed:
                svc.store.remove(sha)
            raise
    return LogOut.from_row(row, stored="ok")


@router.post("", status_code=201, response_model=LogOut, openapi_extra=UPLOAD_BODY,
             responses={408: {"model": ErrorOut, "description": "the body stalled (nothing for 30 s)"},
                        413: {"model": ErrorOut, "description": "larger than --max-upload"}, 422: ERRORS[422],
                        503: ERRORS[503], 507: ERRORS[507]})
async def upload_log(request: Request, svc: SvcDep) -> LogOut:
    """Store a field log (raw body or multipart field ``file``); the same bytes give the same id.
    Its ``signals`` are described just after (``GET /v1/logs/{id}`` waits for them).
    """
    blob = await run_in_threadpool(svc.store.temp)
    try:
        try:
            filename = await receive_upload(request, blob, svc.settings.max_upload)
        except UploadTooLarge:
            raise HTTPException(413, f"upload larger than the limit of {svc.settings.max_upload} bytes") from None
        except BadUpload as exc:
            raise HTTPException(422, str(exc)) from None
        except ClientDisconnect:   # the client went away mid-upload: nothing to answer, nothing stored
            log.info("upload aborted by the client after %d bytes", blob.size)
            raise HTTPException(400, "the upload was aborted by the client") from None
        sha = await run_in_threadpool(blob.digest)
        out = await run_in_threadpool(_known_log, svc, blob, sha)
        if out is not None:
            return out
        # to disk while the helper checks the bytes, which it reads from the page cache
        syncing = asyncio.ensure_future(run_in_threadpool(blob.sync))
        try:
            info = await _check(svc, blob, filename or "upload")
        finally:
            synced = await asyncio.gather(syncing, return_exceptions=True)   # the blob is left alone after
        if isinstance(synced[0], Exception):
            raise synced[0]
        out = await run_in_threadpool(_record_log, svc, blob, sha, info, filename)
    finally:
        await run_in_threadpool(blob.discard)  # no-op once committed
    svc.descriptions.start(out.id)
    return out


@router.get("", response_model=list[LogOut])
def list_logs(svc: SvcDep, limit: Limit = 100, offset: Offset = 0) -> list[LogOut]:
    """The stored logs, oldest first.
    """
    with svc.db.read() as s:
        rows = s.scalars(select(LogRow).order_by(LogRow.created_at, LogRow.id).limit(limit).offset(offset))
        return [LogOut.from_row(r) for r in rows]


@router.get("/{log_id}", response_model=LogOut, responses={404: ERRORS[404]})
async def get_log(log_id: str, svc: SvcDep) -> LogOut:
    """One stored log, described as ``antid inspect --json`` does, and whether the store holds its bytes
    (``stored``; ``store_error`` says what is wrong: upload the same log again to restore them).
    """
    await svc.descriptions.ready([log_id])
    return await run_in_threadpool(_log_out, svc, log_id)


def _log_out(svc: Services, log_id: str) -> LogOut:
    with svc.db.read() as s:
        row = get_or_404(s, LogRow, log_id, "log")
    found = svc.store.check(row.sha256, row.size)
    return LogOut.from_row(row, stored=found.state, store_error=found.problem and f"log {row.id}: {found.problem}")


def _jobs_of(s: Session, log_id: str) -> list[str]:
    """The jobs of a log: those of it alone, and those that merged it with others (``logs`` in
    their parameters; found by the text of the JSON, then checked)."""
    own = select(JobRow.id).where(JobRow.log_id == log_id)
    merged = select(JobRow.id, JobRow.params).where(JobRow.log_id != log_id,
                                                    cast(JobRow.params, Text).contains(log_id))
    return sorted({*s.scalars(own),
                   *(j for j, params in s.execute(merged) if log_id in (params or {}).get("logs", ()))})


@router.delete("/{log_id}", status_code=204, response_class=Response,
               responses={404: ERRORS[404], 409: {"model": ConflictOut, "description": "models or jobs refer to the "
                                                  "log (their ids); delete them too with ?cascade=true"},
                          507: ERRORS[507]})
def delete_log(log_id: str, svc: SvcDep, cascade: Annotated[bool, Query(
        description="also delete the log's models and jobs (a running job stops at its next progress report)")]
        = False) -> Response:
    """Delete a log and its bytes; with ``cascade``, its models and jobs too (else 409 names them).
    """
    with svc.store.mutex:
        with svc.db.write() as s:
            row = get_or_404(s, LogRow, log_id, "log")
            jobs = _jobs_of(s, log_id)
            models = list(s.scalars(select(ModelRow.id).where(or_(ModelRow.log_id == log_id, ModelRow.job_id.in_(jobs)))
                                    .order_by(ModelRow.id)))
            if (models or jobs) and not cascade:
                return JSONResponse(ConflictOut(
                    detail=f"log {log_id} has {len(models)} model(s) and {len(jobs)} job(s): delete them first, "
                           f"or DELETE /v1/logs/{log_id}?cascade=true", models=models, jobs=jobs).model_dump(),
                    status_code=409)
            s.execute(delete(ModelRow).where(ModelRow.id.in_(models)))
            s.execute(delete(JobRow).where(JobRow.id.in_(jobs)))
            s.delete(row)
            sha = row.sha256
        svc.store.remove(sha)   # after the rows: a crash between leaves a blob without a row, not the reverse
    for model_id in models:
        svc.forget_model(model_id)
    return Response(status_code=204)


@router.post("/{log_id}/identify", status_code=202, response_model=JobCreated,
             responses={404: ERRORS[404], 422: ERRORS[422], 507: ERRORS[507]})
async def identify(log_id: str, svc: SvcDep, body: Annotated[IdentifyIn | None, Body()] = None) -> JobCreated:
    """Start identification of a model from the log; poll ``GET /v1/jobs/{job}``.
    """
    await svc.descriptions.ready([log_id])   # its signals tell what is refused at once
    return await run_in_threadpool(queue_identification, svc, [log_id],
                                   (body or IdentifyIn()).model_dump(exclude_none=True))
