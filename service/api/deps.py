"""What the route handlers depend on: the service's parts, the bearer token, row lookups.

``Services`` is built by ``create_app``'s lifespan and kept in ``app.state``; handlers take
it as ``SvcDep``. Every ``/v1`` router depends on ``require_token``.
"""
from __future__ import annotations

import hmac
from dataclasses import dataclass, field
from typing import Annotated, Any, TypeVar

from fastapi import Depends, HTTPException, Query, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from ..config import Settings
from ..db import Database
from ..jobs import JobRunner
from ..schemas import ErrorOut
from ..store import BlobStore

__all__ = ["ERRORS", "MAX_OFFSET", "Limit", "Offset", "Services", "SvcDep", "get_or_404", "get_services",
           "require_token"]

MAX_OFFSET = 2**53       # list offsets: the databases' integers overflow far above, and no store is near it

ERRORS: dict[int | str, dict[str, Any]] = {
    401: {"model": ErrorOut, "description": "missing or wrong bearer token"},
    404: {"model": ErrorOut, "description": "no such resource"},
    422: {"model": ErrorOut, "description": "bad log or parameters"},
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
    model_json : dict[str, bytes]
        Model id -> its document serialised (a model never changes once written).
    """

    settings: Settings
    db: Database
    store: BlobStore
    runner: JobRunner
    model_json: dict[str, bytes] = field(default_factory=dict)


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
_bearer = HTTPBearer(auto_error=False, description="the server's token (ANTID_TOKEN or --token-file)")


async def require_token(request: Request,
                        credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]) -> None:
    """Refuse the request with 401 unless it carries the server's bearer token (if it has one).

    Parameters
    ----------
    request : Request
        The request.
    credentials : HTTPAuthorizationCredentials or None
        Its ``Authorization`` header, parsed.

    Raises
    ------
    HTTPException
        401 with ``WWW-Authenticate: Bearer``.
    """
    token = request.app.state.services.settings.token
    if token is None:
        return
    given = credentials.credentials if credentials and credentials.scheme.lower() == "bearer" else ""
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
