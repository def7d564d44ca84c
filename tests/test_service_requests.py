"""Minor request hardening (issue 20, item 6), in process: ``order: true`` is not order 1, 422
bodies are the ``ErrorOut`` the OpenAPI document says, a stalled body is cut off (408), and an
upload the client aborts leaves nothing stored and no traceback (the ASGI app is called
directly, on the fixture's event loop, with the messages a disconnecting client gives).
"""
from __future__ import annotations

import logging

import anyio
import pytest
from _service_server import TOKEN, make_log, store_files

from service import middleware

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module")
def log_id(api, tmp_path_factory):
    return api.post("/v1/logs", content=make_log(tmp_path_factory.mktemp("req") / "r.mcap", seed=61)
                    .read_bytes()).json()["id"]


@pytest.mark.parametrize("order", [True, False, 2.0, "2", [2]])
def test_order_must_be_an_integer(api, log_id, order):
    r = api.post(f"/v1/logs/{log_id}/identify", json={"order": order})
    assert r.status_code == 422 and r.json()["detail"].startswith("order: "), r.text


def test_every_422_is_documented_as_the_error_body_it_is(api):
    doc = api.get("/openapi.json").json()
    for path, ops in doc["paths"].items():
        for method, op in ops.items():
            if "422" in op["responses"]:
                schema = op["responses"]["422"]["content"]["application/json"]["schema"]
                assert schema == {"$ref": "#/components/schemas/ErrorOut"}, (method, path)
    assert "HTTPValidationError" not in doc["components"]["schemas"]
    r = api.get("/v1/logs", params={"limit": 0})
    assert r.status_code == 422 and isinstance(r.json()["detail"], str) and set(r.json()) == {"detail"}


def _scope(path: str, body_len: int, content_type: bytes) -> dict:
    return {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST", "scheme": "http",
            "path": path, "raw_path": path.encode(), "query_string": b"", "root_path": "",
            "headers": [(b"host", b"testserver"), (b"authorization", f"Bearer {TOKEN}".encode()),
                        (b"content-type", content_type), (b"content-length", str(body_len).encode())],
            "client": ("127.0.0.1", 50000), "server": ("testserver", 80), "state": {}}


def _call(api, scope: dict, messages: list[dict]) -> list[dict]:
    """Run the app on ``scope``; ``receive`` gives ``messages``, then waits for ever."""
    sent: list[dict] = []

    async def run() -> None:
        queue = list(messages)

        async def receive() -> dict:
            if queue:
                return queue.pop(0)
            await anyio.sleep_forever()

        async def send(message: dict) -> None:
            sent.append(message)

        with anyio.fail_after(30):
            await api.app(scope, receive, send)

    api.portal.call(run)
    return sent


def _status(sent: list[dict]) -> int:
    return next(m["status"] for m in sent if m["type"] == "http.response.start")


def test_an_aborted_upload_stores_nothing_and_logs_no_traceback(api, tmp_path, caplog):
    caplog.set_level(logging.INFO)
    data = make_log(tmp_path / "x.mcap", seed=62).read_bytes()
    before = store_files(api.settings.store)
    for content_type, head in ((b"application/octet-stream", data[:200_000]),
                               (b"multipart/form-data; boundary=zz",
                                b'--zz\r\nContent-Disposition: form-data; name="file"; filename="x.mcap"\r\n\r\n'
                                + data[:200_000])):
        sent = _call(api, _scope("/v1/logs", len(data) + 200, content_type),   # no exception out of the app
                     [{"type": "http.request", "body": head, "more_body": True}, {"type": "http.disconnect"}])
        assert _status(sent) == 400
    assert store_files(api.settings.store) == before
    assert "upload aborted by the client after" in caplog.text
    assert "Traceback" not in caplog.text and not [x for x in caplog.records if x.levelno >= logging.ERROR]


def test_a_stalled_body_is_cut_off(api, log_id, monkeypatch):
    monkeypatch.setattr(middleware, "BODY_IDLE_TIMEOUT_S", 0.3)
    before = store_files(api.settings.store)
    sent = _call(api, _scope("/v1/logs", 1_000_000, b"application/octet-stream"),
                 [{"type": "http.request", "body": b"\x89MCAP0\r\n", "more_body": True}])   # ...then nothing
    assert _status(sent) == 408
    assert b"nothing received for 0.3 s" in b"".join(m.get("body", b"") for m in sent)
    assert store_files(api.settings.store) == before
    sent = _call(api, _scope(f"/v1/logs/{log_id}/identify", 100, b"application/json"),
                 [{"type": "http.request", "body": b'{"ord', "more_body": True}])
    assert _status(sent) == 408
