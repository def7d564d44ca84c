"""A full disk (issue 20, item 5): 507 with a JSON error, nothing half-written, reads served.

The attack: uploads to a full store answered 500 "internal error: OSError" with a traceback
each, and with the database on the same file system requests failed with an internal
database error. On a 2 MB tmpfs store when this runs as root (``mount -t tmpfs``), and
always with the writes made to fail with ENOSPC / SQLite's "database or disk is full".
"""
from __future__ import annotations

import errno
import hashlib
import logging
import sqlite3
import subprocess
from contextlib import contextmanager

import pytest
from _service_server import TOKEN, make_log, store_files, wait_job
from fastapi.testclient import TestClient
from sqlalchemy.exc import OperationalError

from service import Settings, create_app
from service.store import TempBlob

pytestmark = pytest.mark.timeout(300)


def _state(c) -> tuple:
    return {x["id"] for x in c.get("/v1/logs", params={"limit": 1000}).json()}, *store_files(c.settings.store)


def _assert_507(r) -> None:
    assert r.status_code == 507, r.text
    detail = r.json()["detail"]
    assert isinstance(detail, str) and "no space left on device" in detail and "nothing was stored" in detail, detail


@pytest.fixture
def tmpfs(tmp_path):
    mnt = tmp_path / "tmpfs"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip() or r.returncode}): the ENOSPC test covers it")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _fill(path, leave: int) -> None:
    """Fill the file system of ``path`` but ``leave`` bytes (about: tmpfs counts 4 KiB pages)."""
    with open(path, "wb") as f:
        try:
            while True:
                f.write(b"\0" * 65536)
                f.flush()
        except OSError as exc:
            assert exc.errno == errno.ENOSPC
    with open(path, "r+b") as f:
        size = f.seek(0, 2)
        f.truncate(max(size - leave, 0))


def test_a_full_tmpfs_store_gives_507_and_reads_go_on(tmpfs, tmp_path, caplog):
    caplog.set_level(logging.WARNING, logger="antid.service")
    settings = Settings(store=tmpfs / "store", token=TOKEN, workers=1, shutdown_grace_s=0.0)   # SQLite in it too
    a = make_log(tmp_path / "a.mcap", mode_hz=2.7, seed=51).read_bytes()
    b = make_log(tmp_path / "b.mcap", mode_hz=3.3, seed=52).read_bytes()
    with TestClient(create_app(settings), headers={"Authorization": f"Bearer {TOKEN}"}) as c:
        c.settings = settings
        log_id = c.post("/v1/logs", content=a).json()["id"]
        job = wait_job(c, c.post(f"/v1/logs/{log_id}/identify", json={}).json()["job"])[-1]
        assert job["state"] == "done", job
        filler = tmpfs / "filler"
        _fill(filler, leave=100_000)   # less than a log
        before = _state(c)
        for r in (c.post("/v1/logs", content=b), c.post("/v1/logs", files={"file": ("b.mcap", b)})):
            _assert_507(r)
        assert _state(c) == before   # no row, no blob, no temporary file
        assert not (settings.store / "blobs" / hashlib.sha256(b).hexdigest()[:2]).exists()
        # reads are served meanwhile
        assert c.get("/healthz").status_code == 200
        assert c.get(f"/v1/logs/{log_id}").json()["stored"] == "ok"
        assert c.get(f"/v1/jobs/{job['id']}").json()["state"] == "done"
        assert c.get(f"/v1/models/{job['model']}").json()["id"] == job["model"]
        assert c.get(f"/v1/models/{job['model']}/frf", params={"n": 20}).status_code == 200
        filler.unlink()   # space again: the same upload goes through
        r = c.post("/v1/logs", content=b)
        assert r.status_code == 201 and r.json()["sha256"] == hashlib.sha256(b).hexdigest(), r.text
    assert "Traceback" not in caplog.text and not [x for x in caplog.records if x.levelno >= logging.ERROR]


@contextmanager
def _full_database():
    raise OperationalError("INSERT INTO ...", {}, sqlite3.OperationalError("database or disk is full"))
    yield  # pragma: no cover


def test_enospc_on_any_write_gives_507_and_nothing_half_written(tmp_path, api, monkeypatch, caplog):
    caplog.set_level(logging.WARNING, logger="antid.service")
    data = make_log(tmp_path / "e.mcap", mode_hz=3.1, seed=53).read_bytes()
    sha = hashlib.sha256(data).hexdigest()
    log_id = api.post("/v1/logs", content=make_log(tmp_path / "f.mcap", seed=54).read_bytes()).json()["id"]
    before = _state(api)

    def no_space(*_args, **_kw):
        raise OSError(errno.ENOSPC, "No space left on device")

    for target in ("write", "digest", "sync"):   # mid-stream, at the flush, or at the fsync (delayed allocation)
        with monkeypatch.context() as m:
            m.setattr(TempBlob, target, no_space)
            _assert_507(api.post("/v1/logs", content=data))
            _assert_507(api.post("/v1/logs", files={"file": ("e.mcap", data)}))
            assert api.get(f"/v1/logs/{log_id}").status_code == 200
        assert _state(api) == before
    with monkeypatch.context() as m:   # the database (SQLite: SQLITE_FULL) on a full disk
        m.setattr(api.app.state.services.db, "write", _full_database)
        _assert_507(api.post("/v1/logs", content=data))
        assert not (api.settings.store / "blobs" / sha[:2] / sha).exists()   # the blob went with its row
        _assert_507(api.post(f"/v1/logs/{log_id}/identify", json={}))
        _assert_507(api.delete(f"/v1/logs/{log_id}"))
        assert api.get(f"/v1/logs/{log_id}").json()["stored"] == "ok" and api.get("/v1/logs").status_code == 200
    assert _state(api) == before
    assert api.post("/v1/logs", content=data).status_code == 201
    assert "Traceback" not in caplog.text and not [x for x in caplog.records if x.levelno >= logging.ERROR]
