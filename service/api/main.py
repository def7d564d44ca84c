"""The ``/v1`` router: the resource routers behind the bearer token."""
from __future__ import annotations

from fastapi import APIRouter, Depends

from .deps import ERRORS, require_token
from .routes import fleet, identify, jobs, logs, models, references

__all__ = ["api_router"]

api_router = APIRouter(prefix="/v1", dependencies=[Depends(require_token)],
                       responses={code: ERRORS[code] for code in (400, 401, 403, 415, 422)})   # 422: ErrorOut
api_router.include_router(logs.router)
api_router.include_router(identify.router)
api_router.include_router(jobs.router)
api_router.include_router(models.router)
api_router.include_router(references.router)
api_router.include_router(fleet.router)
