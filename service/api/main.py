"""The ``/v1`` routes: the resource routers (behind the bearer token: ``service.middleware.TokenGate``)."""
from __future__ import annotations

from fastapi import FastAPI

from .deps import ERRORS
from .routes import fleet, identify, jobs, logs, models, references

__all__ = ["include_api"]

# matched in this order, route by route: the most asked for first (a model's document, a job's
# state, then the logs); first in the list, GET /v1/models/{id} cost a fifth less
ROUTERS = (models.router, jobs.router, logs.router, identify.router, references.router, fleet.router)


def include_api(app: FastAPI) -> None:
    """Add the ``/v1`` routes to ``app``, each resource's router included once (the token is
    checked in front of them, ``service.middleware.TokenGate``).

    Not through one ``/v1`` router including them: FastAPI matches an included router's routes
    again at each level of inclusion, and the second level was a tenth of a model fetch's cost.
    """
    for router in ROUTERS:
        app.include_router(router, prefix="/v1",
                           responses={code: ERRORS[code] for code in (400, 401, 403, 415, 422)})   # 422: ErrorOut
