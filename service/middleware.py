"""ASGI middleware: request bodies other than a log upload are bounded before they are read."""
from __future__ import annotations

from fastapi import HTTPException
from fastapi.responses import JSONResponse

__all__ = ["MAX_JSON_BODY", "BoundedBodies"]

MAX_JSON_BODY = 1 << 16  # bytes of any request body but a log upload: the identify options are a few hundred
_TOO_LARGE = {"detail": f"request body larger than {MAX_JSON_BODY} bytes"}


class BoundedBodies:
    """A body other than a log upload (``POST /v1/logs``, bounded by ``--max-upload`` in
    ``service.uploads``) is refused with 413 above ``MAX_JSON_BODY``, by its Content-Length
    up front or, chunked, as its bytes arrive: never read whole first.

    Parameters
    ----------
    app
        The ASGI application it wraps.
    """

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
