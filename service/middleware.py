"""ASGI middleware: the token gate in front of the API, and request bodies other than a log
upload bounded before they are read, every body kept arriving (``BODY_IDLE_TIMEOUT_S`` at most
between its chunks)."""
from __future__ import annotations

import asyncio

from fastapi import HTTPException, Request
from fastapi.responses import JSONResponse

from .api.deps import require_token

__all__ = ["BODY_IDLE_TIMEOUT_S", "GATED", "MAX_JSON_BODY", "BoundedBodies", "TokenGate"]

GATED = ("/v1", "/openapi.json", "/docs")   # path prefixes behind the token (service.api.deps.require_token)

MAX_JSON_BODY = 1 << 16  # bytes of any request body but a log upload: the identify options are a few hundred
BODY_IDLE_TIMEOUT_S = 30.0  # a body that sends nothing for this long is cut off (408): no socket held for ever
_NO_BODY = frozenset({"GET", "HEAD", "OPTIONS"})
_TOO_LARGE = {"detail": f"request body larger than {MAX_JSON_BODY} bytes"}


def _timed(receive):
    """``receive`` that gives up with 408 when a body chunk takes longer than ``BODY_IDLE_TIMEOUT_S``;
    once the body is complete, waits as long as the app likes (for ``http.disconnect``)."""
    done = False

    async def timed():
        nonlocal done
        if done:
            return await receive()
        try:
            async with asyncio.timeout(BODY_IDLE_TIMEOUT_S):   # a timer, not wait_for's task per chunk
                message = await receive()
        except TimeoutError:
            raise HTTPException(408, f"request body: nothing received for {BODY_IDLE_TIMEOUT_S:g} s") from None
        if message["type"] != "http.request" or not message.get("more_body", False):
            done = True
        return message

    return timed


class _Layer:
    """An ASGI middleware around ``app``, the application it wraps."""

    def __init__(self, app) -> None:
        self.app = app


class BoundedBodies(_Layer):
    """A body other than a log upload (``POST /v1/logs``, bounded by ``--max-upload`` in
    ``service.uploads``) is refused with 413 above ``MAX_JSON_BODY``, by its Content-Length
    up front or, chunked, as its bytes arrive: never read whole first. Any body that stalls
    for ``BODY_IDLE_TIMEOUT_S`` is answered 408. GET, HEAD and OPTIONS requests pass untouched:
    no route reads their body, which is never received then.
    """

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http" or scope["method"] in _NO_BODY:
            return await self.app(scope, receive, send)   # no route reads the body of these
        receive = _timed(receive)
        if scope["method"] == "POST" and scope["path"].rstrip("/") == "/v1/logs":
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


class TokenGate(_Layer):
    """Every request under ``GATED`` — the ``/v1`` routes, the OpenAPI document and its page —
    passes :func:`service.api.deps.require_token` before it is routed, or gets its error
    (401, 403, 400, 415) as the app's handlers word it, ``{"detail": ...}``.

    A layer in front of the routes, not a dependency of each: solving one costs a sixth of the
    app's time on a model fetch (11 of 69 µs). A path under ``/v1`` that names no route is
    refused like the others before it is found missing.
    """

    async def __call__(self, scope, receive, send) -> None:
        path, root = scope.get("path", ""), scope.get("root_path", "")
        if root and path.startswith(root):   # behind a proxy's prefix, the routes see the rest
            path = path[len(root):]
        if scope["type"] == "http" and path.startswith(GATED):
            try:
                await require_token(Request(scope))
            except HTTPException as exc:
                response = JSONResponse({"detail": str(exc.detail)}, status_code=exc.status_code, headers=exc.headers)
                return await response(scope, receive, send)
        await self.app(scope, receive, send)
