"""The request-head deadline of ``antid serve``'s HTTP protocol (``service.protocol``), against
slow-loris clients: uvicorn in a thread with a trivial app, the deadline shortened, raw sockets."""
from __future__ import annotations

import socket
import threading
import time

import pytest
import uvicorn
from _service_server import free_port

from service import protocol

pytestmark = pytest.mark.timeout(60)
DEADLINE_S = 0.5


async def _app(scope, receive, send):
    if scope["type"] != "http":
        return
    await send({"type": "http.response.start", "status": 200, "headers": [(b"content-length", b"2")]})
    await send({"type": "http.response.body", "body": b"ok"})


@pytest.fixture
def server(monkeypatch):
    monkeypatch.setattr(protocol, "HEAD_TIMEOUT_S", DEADLINE_S)
    port = free_port()
    srv = uvicorn.Server(uvicorn.Config(_app, host="127.0.0.1", port=port, log_level="warning", lifespan="off",
                                        http=protocol.HeadTimeoutProtocol))
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 10
    while not srv.started and time.monotonic() < deadline:
        time.sleep(0.01)
    yield port
    srv.should_exit = True
    thread.join(10)


def _closed(sock: socket.socket, within: float) -> bool:
    """Whether the server closed ``sock`` (without an answer) within ``within`` seconds."""
    sock.settimeout(within)
    try:
        return sock.recv(1024) == b""
    except ConnectionResetError:
        return True
    except TimeoutError:
        return False


def _get(sock: socket.socket) -> bytes:
    """One whole response to a GET: its head, then as many body bytes as it declares (a recv may
    return the head alone, and the body would be read as the next response's start)."""
    sock.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n\r\n")
    sock.settimeout(5)
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = sock.recv(1024)
        if not chunk:
            return data
        data += chunk
    head, body = data.split(b"\r\n\r\n", 1)
    length = next((int(line.split(b":", 1)[1]) for line in head.split(b"\r\n")
                   if line.lower().startswith(b"content-length:")), 0)
    while len(body) < length:
        chunk = sock.recv(1024)
        if not chunk:
            break
        body += chunk
    return head + b"\r\n\r\n" + body


def test_slow_request_heads_are_cut_off_and_others_served(server):
    silent = [socket.create_connection(("127.0.0.1", server)) for _ in range(20)]
    trickling = [socket.create_connection(("127.0.0.1", server)) for _ in range(20)]
    for s in trickling:
        s.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n")   # never the blank line
    with socket.create_connection(("127.0.0.1", server)) as ok:
        assert _get(ok).startswith(b"HTTP/1.1 200")
        time.sleep(DEADLINE_S * 1.5)
        assert _get(ok).startswith(b"HTTP/1.1 200")   # kept alive, idle for longer than the deadline
        ok.sendall(b"GET / HTTP/1.1\r\n")   # a second request that stops half-way
        assert _closed(ok, DEADLINE_S * 4)
    assert all(_closed(s, DEADLINE_S * 4) for s in silent + trickling)
    for s in silent + trickling:
        s.close()
    with socket.create_connection(("127.0.0.1", server)) as late:
        late.sendall(b"GET / HTTP/1.1\r\n")
        time.sleep(DEADLINE_S / 3)   # slow, but inside the deadline
        late.sendall(b"Host: x\r\n\r\n")
        late.settimeout(5)
        assert late.recv(1024).startswith(b"HTTP/1.1 200")
