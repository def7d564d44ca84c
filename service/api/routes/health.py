"""``GET /healthz``: liveness, no auth."""
from __future__ import annotations

from fastapi import APIRouter

from antid import __version__

__all__ = ["router"]

router = APIRouter(tags=["health"])


@router.get("/healthz")
async def healthz() -> dict[str, str]:
    """The server is up: ``{"status": "ok", "version": ...}``.
    """
    return {"status": "ok", "version": __version__}
