"""What the route handlers depend on: the service's parts, the bearer token, row lookups.

``Services`` is built by ``create_app``'s lifespan and kept in ``app.state``; handlers take
it as ``SvcDep``. Every ``/v1`` request passes ``require_token`` (``service.middleware.TokenGate``,
in front of the routes): with a token, the request must carry exactly ``Authorization: Bearer
<token>``; without one (a loopback-only server), the request must be one a web page cannot make
from another origin or through a rebound DNS name: its ``Host`` one of the server's names, its
``Origin`` (if any) that host, and a write (POST, DELETE) of a content type a browser cannot
send cross-origin without a CORS preflight (``application/json``, ``application/octet-stream``),
or with the custom header ``X-Antid-Request`` (which no simple request can carry): a multipart
upload needs it.
With a token, the page's session cookie stands for it (``service.web.session``), with its own
rules against other sites' requests.
"""
from __future__ import annotations

import hmac
import re
from dataclasses import dataclass, field
from typing import Annotated, Any, TypeVar

from fastapi import Depends, HTTPException, Query, Request
from sqlalchemy.orm import Session

from ..config import Settings
from ..db import Database
from ..descriptions import Descriptions
from ..jobs import JobRunner
from ..offload import Offload
from ..plots import Plots
from ..schemas import ErrorOut
from ..store import BlobStore
from ..trend import Digest
from ..web.session import COOKIE, check_cookie_request, valid_session

__all__ = ["ERRORS", "LOOPBACK_NAMES", "MAX_OFFSET", "WRITE_CONTENT_TYPES", "Limit", "Offset", "Services",
           "SvcDep", "document_auth", "get_or_404", "get_services", "require_token"]

MAX_OFFSET = 2**53       # list offsets: the databases' integers overflow far above, and no store is near it

LOOPBACK_NAMES = frozenset({"127.0.0.1", "localhost", "::1"})
WRITE_CONTENT_TYPES = frozenset({"application/json", "application/octet-stream"})  # not CORS-safelisted
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
_BEARER = re.compile(r"[Bb][Ee][Aa][Rr][Ee][Rr] ([!-~]+)")   # the scheme, one space, the token: nothing else

ERRORS: dict[int | str, dict[str, Any]] = {
    400: {"model": ErrorOut, "description": "server without a token: the Host header is not one of its names "
                                            "(DNS rebinding)"},
    401: {"model": ErrorOut, "description": "missing or wrong bearer token"},
    403: {"model": ErrorOut, "description": "server without a token: the Origin header is not the Host"},
    415: {"model": ErrorOut, "description": "server without a token: a write that is neither application/json "
                                            "nor application/octet-stream and has no X-Antid-Request header"},
    404: {"model": ErrorOut, "description": "no such resource"},
    422: {"model": ErrorOut, "description": "bad log or parameters"},
    507: {"model": ErrorOut, "description": "the store's or the database's disk is full: nothing was stored"},
    503: {"model": ErrorOut, "description": "a plot or an upload's check ran out of time, or its helper process "
                                            "died, or the server is stopping: try again"},
}

Limit = Annotated[int, Query(ge=1, le=1000)]
Offset = Annotated[int, Query(ge=0, le=MAX_OFFSET)]

Row = TypeVar("Row")


@dataclass
class Services:
    """The parts of a running service, shared by the handlers.

    Parameters
    ----------
    settings : Settings
        What the service was started with.
    db : Database
        The database.
    store : BlobStore
        The log store.
    runner : JobRunner
        The identification workers.
    offload : Offload
        The helper processes (plots, upload checks: ``service.offload``).
    plots : Plots
        The models' plots, kept by model (``service.plots``).
    descriptions : Descriptions
        The logs' full descriptions, made after their uploads (``service.descriptions``).
    model_json : dict[str, bytes]
        Model id -> its document serialised (a model never changes once written).
    digests : dict[str, Digest]
        Model id -> what the fleet and trend views need of it (``service.digests``).
    """

    settings: Settings
    db: Database
    store: BlobStore
    runner: JobRunner
    offload: Offload
    plots: Plots
    descriptions: Descriptions
    model_json: dict[str, bytes] = field(default_factory=dict)
    digests: dict[str, Digest] = field(default_factory=dict)

    def forget_model(self, model_id: str) -> None:
        """Drop what is kept of a deleted model: its document and its plots.

        Parameters
        ----------
        model_id : str
            The model.
        """
        self.model_json.pop(model_id, None)
        self.plots.forget(model_id)


async def get_services(request: Request) -> Services:  # async: trivial dependencies skip the thread pool
    """The app's ``Services`` (a FastAPI dependency).

    Parameters
    ----------
    request : Request
        The request.

    Returns
    -------
    Services
        The running service's parts.
    """
    return request.app.state.services


SvcDep = Annotated[Services, Depends(get_services)]

# what require_token reads, as FastAPI documented it when they were its parameters
_BEARER_SCHEME = {"type": "http", "scheme": "bearer", "description": "the server's token (ANTID_TOKEN or --token-file)"}
_MARK = "any value: marks a write as not from a web page (a multipart upload to a server without a token needs it)"
_MARK_HEADER = {"name": "x-antid-request", "in": "header", "required": False, "description": _MARK,
                "schema": {"anyOf": [{"type": "string"}, {"type": "null"}], "description": _MARK,
                           "title": "X-Antid-Request"}}


def document_auth(schema: dict[str, Any]) -> dict[str, Any]:
    """Add to an OpenAPI document what :func:`require_token` reads on every ``/v1`` route: the
    bearer token (security scheme ``HTTPBearer``) and the ``X-Antid-Request`` header.

    Parameters
    ----------
    schema : dict
        The document FastAPI made, changed in place.

    Returns
    -------
    dict
        ``schema``.
    """
    schema.setdefault("components", {}).setdefault("securitySchemes", {})["HTTPBearer"] = _BEARER_SCHEME
    for path, item in schema.get("paths", {}).items():
        if path.startswith("/v1/"):
            for operation in item.values():
                operation["security"] = [{"HTTPBearer": []}]
                operation.setdefault("parameters", []).append(dict(_MARK_HEADER))
    return schema


def _host_name(host: str) -> str:
    """The name part of a ``Host`` header (``name``, ``name:port``, ``[v6]:port``), lower case."""
    host = host.strip().lower()
    if host.startswith("["):
        return host[1:host.find("]")] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


def _check_unauthenticated(request: Request, marked: bool) -> None:
    """The checks a server without a token makes instead (module docstring)."""
    names = request.app.state.host_names
    host = request.headers.get("host", "")
    if _host_name(host) not in names:
        raise HTTPException(400, f"Host {host[:100]!r} is not a name of this server "
                                 f"({', '.join(sorted(names))}); a server without a token answers only those")
    origin = request.headers.get("origin")
    if origin is not None and origin.split("://", 1)[-1].rstrip("/").lower() != host.strip().lower():
        raise HTTPException(403, f"Origin {origin[:100]!r} is not this server: cross-origin requests are refused")
    if request.method not in SAFE_METHODS and not marked:
        mime = request.headers.get("content-type", "").split(";", 1)[0].strip().lower()
        if mime not in WRITE_CONTENT_TYPES:
            raise HTTPException(415, f"a {request.method} needs Content-Type application/json or "
                                     f"application/octet-stream, or the header X-Antid-Request: 1 "
                                     f"(got {mime or 'none'!r})")


async def require_token(request: Request) -> None:
    """Refuse the request unless it carries the server's bearer token (if it has one) or the
    page's session cookie (``service.web.session``: then also from this server's own page), or,
    without a token, unless it passes the checks against cross-origin and rebound requests.

    It reads the headers itself (``Authorization`` strictly: ``Bearer``, one space, the token;
    ``X-Antid-Request``): as FastAPI parameters they cost a fifth of a model fetch. The OpenAPI
    document says what it reads (:func:`document_auth`).

    Parameters
    ----------
    request : Request
        The request.

    Raises
    ------
    HTTPException
        401 with ``WWW-Authenticate: Bearer``; with the cookie, 403 (another site's request); without
        a token, 400 (Host), 403 (Origin) or 415.
    """
    token = request.app.state.services.settings.token
    if token is None:
        _check_unauthenticated(request, "x-antid-request" in request.headers)
        return
    header = request.headers.get("authorization")
    if header is None and valid_session(token, request.cookies.get(COOKIE)):   # the page (service.web)
        check_cookie_request(request)
        return
    m = _BEARER.fullmatch(header or "")
    given = m.group(1) if m else ""
    if not hmac.compare_digest(given.encode(), token.encode()):
        raise HTTPException(401, "missing or invalid bearer token", headers={"WWW-Authenticate": "Bearer"})


def get_or_404(session: Session, row_type: type[Row], row_id: str, what: str) -> Row:
    """The row ``row_id`` of ``row_type``, or a 404 naming it.

    Parameters
    ----------
    session : Session
        An open session.
    row_type : type
        The table class (``LogRow``, ``JobRow``, ``ModelRow``).
    row_id : str
        The id.
    what : str
        The resource's name in the message (``log``, ``job``, ``model``).

    Returns
    -------
    Row
        The row.

    Raises
    ------
    HTTPException
        404 ``no <what> '<id>'``.
    """
    row = session.get(row_type, row_id)
    if row is None:
        raise HTTPException(404, f"no {what} {row_id!r}")
    return row
