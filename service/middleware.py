"""ASGI middleware: request bodies other than a log upload are bounded before they are read,
and every body must keep arriving (``BODY_IDLE_TIMEOUT_S`` at most between its chunks)."""
from __future__ import annotations

import asyncio

from fastapi import HTTPException
from fastapi.responses import JSONResponse

__all__ = ["BODY_IDLE_TIMEOUT_S", "MAX_JSON_BODY", "BoundedBodies"]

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


class BoundedBodies:
    """A body other than a log upload (``POST /v1/logs``, bounded by ``--max-upload`` in
    ``service.uploads``) is refused with 413 above ``MAX_JSON_BODY``, by its Content-Length
    up front or, chunked, as its bytes arrive: never read whole first. Any body that stalls
    for ``BODY_IDLE_TIMEOUT_S`` is answered 408. GET, HEAD and OPTIONS requests pass untouched:
    no route reads their body, which is never received then.

    Parameters
    ----------
    app
        The ASGI application it wraps.
    """

    def __init__(self, app) -> None:
        self.app = app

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
