"""ASGI middleware: the token gate in front of the API, request bodies other than a log
upload bounded before they are read, every body kept arriving (``BODY_IDLE_TIMEOUT_S`` at most
between its chunks), and Bode plots already kept answered before routing."""
from __future__ import annotations

import asyncio
import re
from urllib.parse import parse_qsl

from fastapi import HTTPException, Request
from fastapi.responses import JSONResponse

from .api.deps import require_token
from .plots import BODE_POINTS, bode_key

__all__ = ["BODY_IDLE_TIMEOUT_S", "GATED", "MAX_JSON_BODY", "BoundedBodies", "KeptPlots", "TokenGate"]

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


def _route_path(scope) -> str:
    """The path the routes see: behind a proxy's prefix (``root_path``), the rest."""
    path, root = scope.get("path", ""), scope.get("root_path", "")
    return path[len(root):] if root and path.startswith(root) else path


_BODE = re.compile(r"/v1/models/([^/]+)/bode\.png")
_FREQ = re.compile(r"[0-9]+(\.[0-9]*)?([eE][+-]?[0-9]+)?")   # a plain decimal: float() reads it as pydantic does


def _bode_key(model_id: str, query: bytes) -> tuple | None:
    """``service.plots.bode_key`` of a query the route would read as is (``fmin``, ``fmax``,
    ``n``, each once, plainly written); None for any other query, which the route then reads.
    Its bounds are not checked here: only a query the route took has a plot kept."""
    args: dict[str, float | int | None] = {"fmin": None, "fmax": None, "n": BODE_POINTS}
    given = parse_qsl(query.decode("latin-1"), keep_blank_values=True)
    if len({name for name, _ in given}) < len(given):
        return None
    for name, value in given:
        if name not in args or not (value.isdigit() if name == "n" else _FREQ.fullmatch(value)):
            return None
        args[name] = int(value) if name == "n" else float(value)
    return bode_key(model_id, args["fmin"], args["fmax"], args["n"])


class KeptPlots(_Layer):
    """``GET /v1/models/{id}/bode.png`` of a plot already kept (``service.plots``) is answered here,
    with the bytes and headers the route gives, before FastAPI routes it: a page of plots, or a
    client polling one, then costs the event loop what a static file would. Inside the token gate.
    Anything else, a plot not kept or a query written otherwise, goes to the route.

    When many clients poll plots, the route's own time per request (routing, query validation,
    the response object) is what every other request, a job lookup among them, waits behind.
    """

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] == "http" and scope["method"] == "GET":
            match = _BODE.fullmatch(_route_path(scope))
            key = match and _bode_key(match.group(1), scope.get("query_string", b""))
            png = key and scope["app"].state.services.plots.cache.get(key)
            if png:
                await send({"type": "http.response.start", "status": 200,
                            "headers": [(b"content-length", str(len(png)).encode()), (b"content-type", b"image/png")]})
                return await send({"type": "http.response.body", "body": png})
        await self.app(scope, receive, send)


class TokenGate(_Layer):
    """Every request under ``GATED`` — the ``/v1`` routes, the OpenAPI document and its page —
    passes :func:`service.api.deps.require_token` before it is routed, or gets its error
    (401, 403, 400, 415) as the app's handlers word it, ``{"detail": ...}``.

    A layer in front of the routes, not a dependency of each: solving one costs a sixth of the
    app's time on a model fetch (11 of 69 µs). A path under ``/v1`` that names no route is
    refused like the others before it is found missing.
    """

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] == "http" and _route_path(scope).startswith(GATED):
            try:
                await require_token(Request(scope))
            except HTTPException as exc:
                response = JSONResponse({"detail": str(exc.detail)}, status_code=exc.status_code, headers=exc.headers)
                return await response(scope, receive, send)
        await self.app(scope, receive, send)
