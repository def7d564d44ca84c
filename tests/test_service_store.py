"""Store integrity and deletes (issue 20, item 2), in process.

The attack: a blob deleted or truncated behind the server's back made identification fail
"cannot open" for ever, and re-uploading the original returned 201 and the same id without
restoring it; there was no DELETE. Now every blob read is checked against its SHA-256, GET
says what is wrong, a job fails naming the log, and a re-upload of the right bytes repairs it.
"""
from __future__ import annotations

import hashlib

import pytest
from _service_server import make_log, store_files, wait_job

pytestmark = pytest.mark.timeout(300)


def _damage(path, how: str) -> None:
    data = path.read_bytes()
    if how == "deleted":
        path.unlink()
    elif how == "truncated":
        path.write_bytes(data[: len(data) // 3])
    else:   # one byte flipped, same size
        i = len(data) // 2
        path.write_bytes(data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1:])


def test_a_lost_or_damaged_blob_is_reported_and_a_reupload_repairs_it(tmp_path, api):
    data = make_log(tmp_path / "a.mcap", mode_hz=2.6, seed=41).read_bytes()
    sha = hashlib.sha256(data).hexdigest()
    log = api.post("/v1/logs", content=data).json()
    blob = api.settings.store / "blobs" / sha[:2] / sha
    assert api.get(f"/v1/logs/{log['id']}").json()["stored"] == "ok"
    for how, state, words in (("deleted", "missing", "missing from the store"),
                              ("truncated", "truncated", f"truncated ({len(data) // 3} of {len(data)} bytes)"),
                              ("flipped", "corrupt", "corrupt (SHA-256")):
        _damage(blob, how)
        got = api.get(f"/v1/logs/{log['id']}").json()
        assert got["stored"] == state and got["store_error"].startswith(f"log {log['id']}: "), got
        assert words in got["store_error"] and "upload the same log again" in got["store_error"]
        job = wait_job(api, api.post(f"/v1/logs/{log['id']}/identify", json={}).json()["job"])[-1]
        assert job["state"] == "failed" and job["error"] == got["store_error"], job   # named, not "cannot open"
        r = api.post("/v1/logs", content=data)   # the same bytes: the same log, and its blob restored
        assert r.status_code == 201 and r.json()["id"] == log["id"] and r.json()["stored"] == "ok", r.text
        assert blob.read_bytes() == data
        assert api.get(f"/v1/logs/{log['id']}").json()["stored"] == "ok"
    assert store_files(api.settings.store)[1] == []   # no temporary file left
    job = wait_job(api, api.post(f"/v1/logs/{log['id']}/identify", json={}).json()["job"])[-1]
    assert job["state"] == "done", job
    # bytes that only claim to be the log (same name, other content) cannot repair it
    _damage(blob, "truncated")
    other = make_log(tmp_path / "b.mcap", mode_hz=2.6, seed=42).read_bytes()
    assert api.post("/v1/logs", files={"file": ("a.mcap", other)}).json()["id"] != log["id"]
    assert api.get(f"/v1/logs/{log['id']}").json()["stored"] == "truncated"
    assert api.post("/v1/logs", files={"file": ("a.mcap", data)}).json()["stored"] == "ok"


def test_delete_a_model_and_a_log_with_what_depends_on_it(tmp_path, api):
    data = make_log(tmp_path / "d.mcap", mode_hz=2.9, seed=43).read_bytes()
    sha = hashlib.sha256(data).hexdigest()
    log_id = api.post("/v1/logs", content=data).json()["id"]
    jobs = [wait_job(api, api.post(f"/v1/logs/{log_id}/identify", json={}).json()["job"])[-1] for _ in range(2)]
    assert [j["state"] for j in jobs] == ["done", "done"], jobs
    models = sorted(j["model"] for j in jobs)
    assert api.get(f"/v1/models/{models[0]}").status_code == 200   # in the server's cache now
    r = api.delete(f"/v1/logs/{log_id}")
    assert r.status_code == 409, r.text
    body = r.json()
    assert body["models"] == models and body["jobs"] == sorted(j["id"] for j in jobs)
    assert "cascade=true" in body["detail"] and api.get(f"/v1/logs/{log_id}").status_code == 200
    assert api.delete(f"/v1/models/{models[0]}").status_code == 204
    assert api.get(f"/v1/models/{models[0]}").status_code == 404   # not served from the cache
    assert api.delete(f"/v1/models/{models[0]}").status_code == 404
    assert models[0] not in {m["id"] for m in api.get("/v1/models", params={"log": log_id}).json()}
    assert api.delete(f"/v1/logs/{log_id}").json()["models"] == models[1:]
    r = api.delete(f"/v1/logs/{log_id}", params={"cascade": "true"})
    assert r.status_code == 204 and r.content == b"", r.text
    for path in (f"/v1/logs/{log_id}", f"/v1/models/{models[1]}", f"/v1/jobs/{jobs[0]['id']}"):
        assert api.get(path).status_code == 404, path
    assert not (api.settings.store / "blobs" / sha[:2] / sha).exists()
    assert api.delete(f"/v1/logs/{log_id}").status_code == 404
    again = api.post("/v1/logs", content=data)   # uploaded again: stored anew
    assert again.status_code == 201 and again.json()["id"] == log_id and again.json()["stored"] == "ok"
    assert api.delete(f"/v1/logs/{log_id}").status_code == 204   # nothing depends on it now
