"""uvicorn's HTTP protocol with a deadline on each request's head, against slow-loris clients.

uvicorn closes a connection left idle after a response (``timeout_keep_alive``) but bounds
neither a new connection that sends nothing nor a request line and headers that trickle in a
byte at a time: enough such sockets hold the server's file descriptors for as long as their
clients like. :class:`HeadTimeoutProtocol` (uvicorn's httptools protocol, which ``antid serve``
uses) closes a connection whose request head is not complete ``HEAD_TIMEOUT_S`` after the
connection was made, or after the request's first byte. A body is bounded separately
(``service.middleware``: ``BODY_IDLE_TIMEOUT_S`` between its chunks).
"""
from __future__ import annotations

import asyncio

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

__all__ = ["HEAD_TIMEOUT_S", "HeadTimeoutProtocol"]

HEAD_TIMEOUT_S = 10.0   # a request line and headers take a few hundred bytes: a client has them at once


class HeadTimeoutProtocol(HttpToolsProtocol):
    """``HttpToolsProtocol`` that closes a connection whose request head takes longer than
    ``HEAD_TIMEOUT_S`` (no response: a client that slow is not waiting for one)."""

    _head_timer: asyncio.TimerHandle | None = None

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._start_head_timer()

    def on_message_begin(self) -> None:
        super().on_message_begin()
        if self._head_timer is None:   # a later request on a kept-alive connection
            self._start_head_timer()

    def on_headers_complete(self) -> None:
        self._stop_head_timer()
        super().on_headers_complete()

    def connection_lost(self, exc: Exception | None) -> None:
        self._stop_head_timer()
        super().connection_lost(exc)

    def _start_head_timer(self) -> None:
        self._head_timer = self.loop.call_later(HEAD_TIMEOUT_S, self._head_timed_out)

    def _stop_head_timer(self) -> None:
        if self._head_timer is not None:
            self._head_timer.cancel()
            self._head_timer = None

    def _head_timed_out(self) -> None:
        self._head_timer = None
        if not self.transport.is_closing():
            self.transport.close()
