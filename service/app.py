"""The FastAPI application: ``create_app(settings)``.

Routes and fields are the contract of design.md ("HTTP API"); the routers are
``service.api.routes`` (one per resource), their dependencies ``service.api.deps``.
The lifespan takes the store (one server per store), removes unfinished uploads,
takes the database's lease (one server per database, ``service.lease``), migrates the
database and starts the workers; errors are JSON ``{"detail": str}``.
"""
from __future__ import annotations

import logging
import os
import shutil
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import SQLAlchemyError
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException as StarletteHTTPException

import fieldlogs
from antid import __version__
from antid.errors import AntidError

from .api.deps import LOOPBACK_NAMES, Services
from .api.main import include_api
from .api.routes import health
from .config import Settings
from .db import Database
from .descriptions import Descriptions
from .jobs import JobRunner
from .labels import one_line
from .lease import acquire_lease, release_lease
from .middleware import BoundedBodies, KeptPlots, TokenGate
from .offload import Offload
from .plots import Plots
from .store import DISK_FULL, BlobStore
from .web.router import router as web_router

__all__ = ["create_app"]

log = logging.getLogger("antid.service")


def _validation_detail(exc: RequestValidationError) -> str:
    """FastAPI lists every problem as objects; the contract wants one line of text."""
    parts = []
    for err in exc.errors()[:5]:
        where = ".".join(str(x) for x in err.get("loc", ()) if x != "body") or "body"
        parts.append(f"{where}: {err.get('msg', 'invalid')}")
    return "; ".join(parts) or "invalid request"


async def _on_validation(_request: Request, exc: RequestValidationError) -> JSONResponse:
    return JSONResponse({"detail": _validation_detail(exc)}, status_code=422)


async def _on_user_error(_request: Request, exc: Exception) -> JSONResponse:
    return JSONResponse({"detail": one_line(exc, {})}, status_code=422)


async def _on_http(_request: Request, exc: StarletteHTTPException) -> JSONResponse:
    return JSONResponse({"detail": str(exc.detail)}, status_code=exc.status_code, headers=exc.headers)


async def _on_bug(_request: Request, exc: Exception) -> JSONResponse:
    # JSON like every other error; uvicorn logs the traceback
    return JSONResponse({"detail": f"internal error: {type(exc).__name__}"}, status_code=500)


def _disk_full(request: Request, where: str) -> JSONResponse:
    svc = getattr(request.app.state, "services", None)
    free = ""
    if svc is not None:
        try:
            free = f"; {shutil.disk_usage(svc.store.root).free} bytes free in the store"
        except OSError:
            pass
    return JSONResponse({"detail": f"insufficient storage: {where} is full (no space left on device{free}); "
                                   "nothing was stored, and stored data can still be read"}, status_code=507)


async def _on_os_error(request: Request, exc: OSError) -> JSONResponse:
    if exc.errno in DISK_FULL:
        log.warning("%s %s: 507: %s", request.method, request.url.path, os.strerror(exc.errno))
        return _disk_full(request, "the store's file system")
    log.error("%s %s: %s", request.method, request.url.path, exc, exc_info=exc)
    return await _on_bug(request, exc)


def _db_disk_full(exc: SQLAlchemyError) -> bool:
    """SQLite's SQLITE_FULL (13), PostgreSQL's disk_full (53100), or an OSError under them."""
    orig = getattr(exc, "orig", None)
    return (getattr(orig, "sqlite_errorcode", None) == 13 or getattr(orig, "sqlstate", None) == "53100"
            or "database or disk is full" in str(orig) or getattr(orig, "errno", None) in DISK_FULL)


async def _on_db_error(request: Request, exc: SQLAlchemyError) -> JSONResponse:
    if _db_disk_full(exc):
        log.warning("%s %s: 507: the database is full", request.method, request.url.path)
        return _disk_full(request, "the database's disk")
    log.error("%s %s: %s", request.method, request.url.path, exc, exc_info=exc)
    return await _on_bug(request, exc)


def _add_error_handlers(app: FastAPI) -> None:
    app.add_exception_handler(RequestValidationError, _on_validation)
    # the science's errors a client can cause (bad selector, parameters outside a model's range)
    app.add_exception_handler(AntidError, _on_user_error)
    app.add_exception_handler(fieldlogs.FieldLogError, _on_user_error)
    app.add_exception_handler(StarletteHTTPException, _on_http)
    # a full disk is the server's state, not a bug: 507, no traceback, and reads go on
    app.add_exception_handler(OSError, _on_os_error)
    app.add_exception_handler(SQLAlchemyError, _on_db_error)
    app.add_exception_handler(Exception, _on_bug)


def _lifespan(settings: Settings):
    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = BlobStore(settings.store)
        took = store.lock()     # before anything is cleaned or recovered
        try:
            removed = store.clean_tmp()
            if removed:
                log.warning("removed %d unfinished upload(s) from %s", removed, store.tmp_dir)
            db = Database(settings.db_url)
            # the database's lease before its jobs are recovered (one server per database);
            # not before a migration made its table, or after ``antid serve`` took it
            leased = await run_in_threadpool(acquire_lease, settings.db_url, settings.store, if_table=True)
            try:
                await run_in_threadpool(db.migrate)
                leased = leased or await run_in_threadpool(acquire_lease, settings.db_url, settings.store)
                runner = JobRunner(db, store, settings.workers, settings.shutdown_grace_s)
                offload = Offload()
                svc = Services(settings, db, store, runner, offload, Plots(offload), Descriptions(db, store, offload))
                app.state.services = svc
                await run_in_threadpool(runner.start)   # the first pool may start the fork server
                offload.start()
                try:
                    yield
                finally:
                    svc.plots.cancel()
                    svc.descriptions.cancel()
                    await run_in_threadpool(offload.shutdown)
                    await run_in_threadpool(runner.shutdown)
            finally:
                if leased:
                    await run_in_threadpool(release_lease, settings.db_url)
                db.dispose()
        finally:
            if took:
                store.unlock()

    return lifespan


def _add_docs(app: FastAPI) -> None:
    """``/openapi.json`` and ``/docs`` (Swagger UI), behind the token (``service.middleware.TokenGate``)."""
    from fastapi.openapi.docs import get_swagger_ui_html

    from service.api.deps import document_auth

    generate = app.openapi

    def openapi() -> dict:
        if app.openapi_schema is None:   # FastAPI's, made once, with what require_token reads
            app.openapi_schema = document_auth(generate())
        return app.openapi_schema

    app.openapi = openapi

    @app.get("/openapi.json", include_in_schema=False)
    async def openapi_document() -> JSONResponse:
        return JSONResponse(app.openapi())

    @app.get("/docs", include_in_schema=False)
    async def docs_page():
        return get_swagger_ui_html(openapi_url="/openapi.json", title="antid API")


def create_app(settings: Settings, host: str = "127.0.0.1") -> FastAPI:
    """The service over ``settings.store`` and ``settings.db``; workers start with the app.

    Parameters
    ----------
    settings : Settings
        Where the data live, the workers, the limits and the token.
    host : str
        The address or name the server is bound to: without a token, requests must name it (or
        a loopback name) in their ``Host`` header (``service.api.deps``).

    Returns
    -------
    FastAPI
        The application. Its lifespan (``TestClient`` as a context manager, or uvicorn) takes
        the store and the database's lease, migrates the database, starts the workers and stops
        them at the end (``DatabaseInUse``, ``StoreInUse``: another server has them).
    """
    # the OpenAPI document and its docs page are served like every /v1 route: with a token
    # configured, only to its holder (or the page's session)
    app = FastAPI(title="antid", version=__version__, lifespan=_lifespan(settings),
                  docs_url=None, redoc_url=None, openapi_url=None,
                  description="System identification of antenna servo axes: upload MCAP field logs, "
                              "run identification jobs, fetch antid.model/2 documents.")
    _add_docs(app)
    app.state.host_names = LOOPBACK_NAMES | {host.strip("[]").lower()}
    app.add_middleware(KeptPlots)
    app.add_middleware(BoundedBodies)
    app.add_middleware(TokenGate)   # outermost: the token before any body is looked at
    _add_error_handlers(app)
    app.include_router(health.router)
    include_api(app)
    app.include_router(web_router)   # the page at /: service.web
    return app
