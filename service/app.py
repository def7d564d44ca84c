"""The FastAPI application: ``create_app(settings)``.

Routes and fields are the contract of design.md ("HTTP API"). Handlers are thin:
storage is ``service.db`` + ``service.store``, uploads ``service.uploads``, jobs
``service.jobs``; the science is ``fieldlogs.inspect_log`` (validation of an upload)
and ``antid.identification.pipeline.identify_logs`` (in the worker processes).
"""
from __future__ import annotations

import hmac
import json
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from typing import Annotated, Any

from fastapi import APIRouter, Body, Depends, FastAPI, HTTPException, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException as StarletteHTTPException

import fieldlogs
from antid import __version__
from antid.errors import AntidError
from antid.modeldoc import ModelDocument
from service.config import Settings
from service.db import Database, JobRow, LogRow, ModelRow
from service.jobs import JobRunner
from service.labels import one_line, relabel
from service.response import bode_png, frequency_grid, frf_payload
from service.schemas import ErrorOut, FrfOut, IdentifyIn, JobCreated, JobOut, LogOut, ModelSummary
from service.store import BlobStore, TempBlob
from service.uploads import BadUpload, UploadTooLarge, receive_upload

log = logging.getLogger("antid.service")

ERRORS: dict[int | str, dict[str, Any]] = {
    401: {"model": ErrorOut, "description": "missing or wrong bearer token"},
    404: {"model": ErrorOut, "description": "no such resource"},
    422: {"model": ErrorOut, "description": "bad log or parameters"},
}

UPLOAD_BODY = {"requestBody": {"required": True, "content": {
    "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
    "multipart/form-data": {"schema": {"type": "object", "required": ["file"],
                                       "properties": {"file": {"type": "string", "format": "binary"}}}},
}}}


MODEL_CACHE_SIZE = 1024  # serialised documents kept in memory; a model never changes once written
MAX_OFFSET = 2**53       # list offsets: the databases' integers overflow far above, and no store is near it
MAX_JSON_BODY = 1 << 16  # bytes of any request body but a log upload: the identify options are a few hundred


class _BoundedBodies:
    """ASGI middleware: a body other than a log upload (``POST /v1/logs``, bounded by
    ``--max-upload`` in ``service.uploads``) is refused with 413 above MAX_JSON_BODY, by its
    Content-Length up front or, chunked, as its bytes arrive: never read whole first."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http" or (scope["method"] == "POST" and scope["path"].rstrip("/") == "/v1/logs"):
            return await self.app(scope, receive, send)
        length = dict(scope["headers"]).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > MAX_JSON_BODY:
            return await JSONResponse(_TOO_LARGE, status_code=413)(scope, receive, send)
        received = 0

        async def bounded():
            nonlocal received
            message = await receive()
            received += len(message.get("body", b""))
            if received > MAX_JSON_BODY:
                raise HTTPException(413, _TOO_LARGE["detail"])
            return message

        await self.app(scope, bounded, send)


_TOO_LARGE = {"detail": f"request body larger than {MAX_JSON_BODY} bytes"}


@dataclass
class Services:
    settings: Settings
    db: Database
    store: BlobStore
    runner: JobRunner
    model_json: dict[str, bytes] = field(default_factory=dict)  # model id -> its document, serialised


async def services(request: Request) -> Services:  # async: trivial dependencies skip the thread pool
    return request.app.state.services


Svc = Annotated[Services, Depends(services)]
_bearer = HTTPBearer(auto_error=False, description="the server's token (ANTID_TOKEN or --token-file)")


async def require_token(request: Request,
                        credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]) -> None:
    token = request.app.state.services.settings.token
    if token is None:
        return
    given = credentials.credentials if credentials and credentials.scheme.lower() == "bearer" else ""
    if not hmac.compare_digest(given.encode(), token.encode()):
        raise HTTPException(401, "missing or invalid bearer token", headers={"WWW-Authenticate": "Bearer"})


def _log_out(row: LogRow) -> LogOut:
    return LogOut(id=row.id, sha256=row.sha256, size=row.size, channels=row.channels, duration_s=row.duration_s,
                  metadata=row.meta, signals=row.info.get("signals", []), issues=row.info.get("issues", []),
                  filename=row.filename, created_at=row.created_at)


def _job_out(row: JobRow) -> JobOut:
    return JobOut(id=row.id, log=row.log_id, state=row.state, progress=min(max(row.progress, 0.0), 1.0),
                  model=row.model_id, error=row.error, message=row.message, attempt=row.attempt, params=row.params,
                  created_at=row.created_at, started_at=row.started_at, finished_at=row.finished_at)


def _inspect(path: str, name: str) -> dict[str, Any]:
    """The reader's report on an upload, naming it ``name`` instead of its temporary path.

    A bad log is the client's fault (422, the reader's one-line message); anything but
    a ValueError from the reader is a bug in it and stays a 500.
    """
    try:
        info = fieldlogs.inspect_log(path).to_dict()
    except ValueError as exc:  # FieldLogError
        raise HTTPException(422, one_line(exc, {path: name})) from None
    return relabel(info, {path: name})


def _store_log(svc: Services, blob: TempBlob, filename: str | None) -> LogOut:
    """Finish a received upload: known bytes give the known log; new ones are validated
    by the reader, made durable in the store, and only then recorded."""
    sha = blob.finish()
    with svc.db.read() as s:
        existing = s.scalar(select(LogRow).where(LogRow.sha256 == sha))
        if existing is not None:
            return _log_out(existing)
    info = _inspect(str(blob.path), filename or "upload")
    blob.commit()
    row = LogRow(id=sha[:32], sha256=sha, size=blob.size, channels=info.get("channels") or [],
                 duration_s=info.get("duration_s"), meta=info.get("metadata") or {}, info=info, filename=filename)
    try:
        with svc.db.write() as s:
            s.add(row)
    except IntegrityError:  # a concurrent upload of the same bytes committed first
        with svc.db.read() as s:
            row = s.scalar(select(LogRow).where(LogRow.sha256 == sha))
    return _log_out(row)


def _get(session, row_type, row_id: str, what: str):
    row = session.get(row_type, row_id)
    if row is None:
        raise HTTPException(404, f"no {what} {row_id!r}")
    return row


def _model_doc(svc: Services, model_id: str) -> ModelDocument:
    with svc.db.read() as s:
        row = _get(s, ModelRow, model_id, "model")
        return ModelDocument.from_dict(row.document)


v1 = APIRouter(prefix="/v1", dependencies=[Depends(require_token)], responses={401: ERRORS[401]})


@v1.post("/logs", status_code=201, response_model=LogOut, openapi_extra=UPLOAD_BODY,
         responses={413: {"model": ErrorOut, "description": "larger than --max-upload"}, 422: ERRORS[422]})
async def upload_log(request: Request, svc: Svc) -> LogOut:
    """Store a field log (raw body or multipart field ``file``); the same bytes give the same id."""
    blob = await run_in_threadpool(svc.store.temp)
    try:
        try:
            filename = await receive_upload(request, blob, svc.settings.max_upload)
        except UploadTooLarge:
            raise HTTPException(413, f"upload larger than the limit of {svc.settings.max_upload} bytes") from None
        except BadUpload as exc:
            raise HTTPException(422, str(exc)) from None
        return await run_in_threadpool(_store_log, svc, blob, filename)
    finally:
        await run_in_threadpool(blob.discard)  # no-op once committed


@v1.get("/logs", response_model=list[LogOut])
def list_logs(svc: Svc, limit: Annotated[int, Query(ge=1, le=1000)] = 100,
              offset: Annotated[int, Query(ge=0, le=MAX_OFFSET)] = 0) -> list[LogOut]:
    with svc.db.read() as s:
        rows = s.scalars(select(LogRow).order_by(LogRow.created_at, LogRow.id).limit(limit).offset(offset))
        return [_log_out(r) for r in rows]


@v1.get("/logs/{log_id}", response_model=LogOut, responses={404: ERRORS[404]})
def get_log(log_id: str, svc: Svc) -> LogOut:
    with svc.db.read() as s:
        return _log_out(_get(s, LogRow, log_id, "log"))


@v1.post("/logs/{log_id}/identify", status_code=202, response_model=JobCreated,
         responses={404: ERRORS[404], 422: ERRORS[422]})
def identify(log_id: str, svc: Svc, body: Annotated[IdentifyIn | None, Body()] = None) -> JobCreated:
    """Start identification of a model from the log; poll ``GET /v1/jobs/{job}``."""
    params = (body or IdentifyIn()).model_dump(exclude_none=True)
    if "drive" in params:
        from antid.analytical.antennas import builtin_names

        if params["drive"] not in builtin_names():
            raise HTTPException(422, f"drive {params['drive']!r}: no such built-in antenna "
                                     f"(built-in: {', '.join(builtin_names())})")
    with svc.db.write() as s:
        logrow = _get(s, LogRow, log_id, "log")
        _check_selectors(logrow, params)
        job = JobRow(log_id=log_id, params=params, state="queued", progress=0.0, attempt=1)
        s.add(job)
        s.flush()
        job_id = job.id
    svc.runner.submit(job_id)
    return JobCreated(job=job_id)


def _check_selectors(row: LogRow, params: dict[str, Any]) -> None:
    """Refuse at once a selector whose topic the log lacks, or one neither given nor in the log's
    ``antid.test`` record (the job would only fail later)."""
    topics = sorted(c["topic"] for c in row.channels)
    for key in ("input", "output"):
        if key not in params and not (row.meta or {}).get(key):
            raise HTTPException(422, f"{key}: not given, and log {row.id} has no antid.test metadata naming it")
        if key in params:
            topic = fieldlogs.parse_selector(params[key]).topic
            if topic not in topics:
                raise HTTPException(422, f"{key} {params[key]!r}: log {row.id} has no topic {topic!r} "
                                         f"(topics: {', '.join(topics) or 'none'})")


@v1.get("/jobs/{job_id}", response_model=JobOut, responses={404: ERRORS[404]})
def get_job(job_id: str, svc: Svc) -> JobOut:
    with svc.db.read() as s:
        return _job_out(_get(s, JobRow, job_id, "job"))


@v1.get("/models", response_model=list[ModelSummary])
def list_models(svc: Svc, antenna: str | None = None, axis: str | None = None, log_id: Annotated[
        str | None, Query(alias="log")] = None, limit: Annotated[int, Query(ge=1, le=1000)] = 100,
                offset: Annotated[int, Query(ge=0, le=MAX_OFFSET)] = 0) -> list[ModelSummary]:
    q = select(ModelRow).order_by(ModelRow.created_at, ModelRow.id)
    for column, value in ((ModelRow.antenna, antenna), (ModelRow.axis, axis), (ModelRow.log_id, log_id)):
        if value is not None:
            q = q.where(column == value)
    with svc.db.read() as s:
        return [ModelSummary(id=r.id, kind=r.kind, antenna=r.antenna, axis=r.axis,
                             input=(r.document.get("input") or {}).get("selector"),
                             output=(r.document.get("output") or {}).get("selector"),
                             log=r.log_id, job=r.job_id, created_at=r.created_at)
                for r in s.scalars(q.limit(limit).offset(offset))]


@v1.get("/models/{model_id}", responses={200: {"description": "the antid.model/1 document",
                                                "content": {"application/json": {"schema": {"type": "object"}}}},
                                           404: ERRORS[404]})
async def get_model(model_id: str, svc: Svc) -> Response:
    body = svc.model_json.get(model_id)
    if body is None:
        body = await run_in_threadpool(_load_model_json, svc, model_id)
    return Response(body, media_type="application/json")


def _load_model_json(svc: Services, model_id: str) -> bytes:
    with svc.db.read() as s:
        body = json.dumps(_get(s, ModelRow, model_id, "model").document, separators=(",", ":")).encode()
    if len(svc.model_json) >= MODEL_CACHE_SIZE:
        svc.model_json.pop(next(iter(svc.model_json)), None)  # oldest first: good enough for immutable rows
    svc.model_json[model_id] = body
    return body


FreqQuery = Annotated[float | None, Query(gt=0, le=1e6, description="Hz")]
PointsQuery = Annotated[int, Query(ge=2, le=20000)]


@v1.get("/models/{model_id}/frf", response_model=FrfOut, responses={404: ERRORS[404], 422: ERRORS[422]})
def get_frf(model_id: str, svc: Svc, fmin: FreqQuery = None, fmax: FreqQuery = None, n: PointsQuery = 500) -> FrfOut:
    """Frequency response on ``n`` log-spaced points in [fmin, fmax] (default: 3 decades below Nyquist)."""
    doc = _model_doc(svc, model_id)
    return FrfOut(**frf_payload(doc, model_id, frequency_grid(doc, fmin, fmax, n)))


@v1.get("/models/{model_id}/bode.png", response_class=Response,
        responses={200: {"content": {"image/png": {"schema": {"type": "string", "format": "binary"}}}},
                   404: ERRORS[404], 422: ERRORS[422]})
def get_bode(model_id: str, svc: Svc, fmin: FreqQuery = None, fmax: FreqQuery = None,
             n: Annotated[int, Query(ge=2, le=5000)] = 500) -> Response:
    doc = _model_doc(svc, model_id)
    return Response(bode_png(doc, model_id, frequency_grid(doc, fmin, fmax, n)), media_type="image/png")


def _validation_detail(exc: RequestValidationError) -> str:
    """FastAPI lists every problem as objects; the contract wants one line of text."""
    parts = []
    for err in exc.errors()[:5]:
        where = ".".join(str(x) for x in err.get("loc", ()) if x != "body") or "body"
        parts.append(f"{where}: {err.get('msg', 'invalid')}")
    return "; ".join(parts) or "invalid request"


def create_app(settings: Settings) -> FastAPI:
    """The service over ``settings.store`` and ``settings.db``; workers start with the app."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = BlobStore(settings.store)
        took = store.lock()     # before anything is cleaned or recovered
        try:
            removed = store.clean_tmp()
            if removed:
                log.warning("removed %d unfinished upload(s) from %s", removed, store.tmp_dir)
            db = Database(settings.db_url)
            db.create_all()
            runner = JobRunner(db, store, settings.workers, settings.shutdown_grace_s)
            app.state.services = Services(settings, db, store, runner)
            runner.start()
            try:
                yield
            finally:
                await run_in_threadpool(runner.shutdown)
                db.dispose()
        finally:
            if took:
                store.unlock()

    app = FastAPI(title="antid", version=__version__, lifespan=lifespan,
                  description="System identification of antenna servo axes: upload MCAP field logs, "
                              "run identification jobs, fetch antid.model/1 documents.")
    app.add_middleware(_BoundedBodies)

    @app.exception_handler(RequestValidationError)
    async def _on_validation(_request: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse({"detail": _validation_detail(exc)}, status_code=422)

    async def _on_user_error(_request: Request, exc: Exception) -> JSONResponse:
        return JSONResponse({"detail": one_line(exc, {})}, status_code=422)

    # the science's errors a client can cause (bad selector, parameters outside a model's range)
    app.add_exception_handler(AntidError, _on_user_error)
    app.add_exception_handler(fieldlogs.FieldLogError, _on_user_error)

    @app.exception_handler(StarletteHTTPException)
    async def _on_http(_request: Request, exc: StarletteHTTPException) -> JSONResponse:
        return JSONResponse({"detail": str(exc.detail)}, status_code=exc.status_code, headers=exc.headers)

    @app.exception_handler(Exception)  # a bug: JSON like every other error; uvicorn logs the traceback
    async def _on_bug(_request: Request, exc: Exception) -> JSONResponse:
        return JSONResponse({"detail": f"internal error: {type(exc).__name__}"}, status_code=500)

    @app.get("/healthz", tags=["health"])
    async def healthz() -> dict[str, str]:
        return {"status": "ok", "version": __version__}

    app.include_router(v1)
    return app
