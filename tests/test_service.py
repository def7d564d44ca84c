"""The HTTP API in process: ``create_app`` under FastAPI's ``TestClient`` (fixture ``api``).

Every test runs against SQLite and, with ANTID_TEST_POSTGRES_URL set (``.ci/postgres.sh``),
against PostgreSQL. Truth: the simulated loops' known mode frequencies and response
(python-control), scipy's ``dfreqresp`` of the served matrices, SHA-256 of the bytes.
The real ``antid serve`` process (restart, kills, stop) is ``test_service_e2e.py``.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import control
import numpy as np
import pytest
import scipy.signal
from _service_server import (
    LIMIT,
    REPO,
    SERVICE_BACKENDS_PG_SLOW,
    TOKEN,
    TOPICS,
    make_log,
    nearest_mode,
    store_files,
    velocity_loop,
    wait_job,
)
from fastapi.testclient import TestClient

pytestmark = pytest.mark.timeout(300)


def _state(api) -> tuple[set, list, list]:
    """(log ids, blob files, temporary files) of the app."""
    ids = {x["id"] for x in api.get("/v1/logs", params={"limit": 1000}).json()}
    return (ids, *store_files(api.settings.store))


def test_upload_identify_fetch(tmp_path, api, validate_model_document):
    data = make_log(tmp_path / "a.mcap", mode_hz=2.5, seed=1, antenna="DSS-E2E").read_bytes()
    sha = hashlib.sha256(data).hexdigest()
    c = api
    r = c.post("/v1/logs", content=data, headers={"content-type": "application/octet-stream"})
    assert r.status_code == 201, r.text
    log = r.json()
    assert (log["sha256"], log["size"]) == (sha, len(data))
    assert {ch["topic"] for ch in log["channels"]} == TOPICS
    assert log["duration_s"] == pytest.approx(60.0, abs=0.01)
    assert log["metadata"]["antenna"] == "DSS-E2E" and log["metadata"]["input"] == "/az/rate_cmd"
    again = c.post("/v1/logs", files={"file": ("a.mcap", data, "application/octet-stream")})
    assert again.status_code == 201 and again.json()["id"] == log["id"]
    assert log["id"] in {x["id"] for x in c.get("/v1/logs").json()}
    assert c.get(f"/v1/logs/{log['id']}").json()["sha256"] == sha

    r = c.post(f"/v1/logs/{log['id']}/identify", json={})
    assert r.status_code == 202, r.text
    seen = wait_job(c, r.json()["job"])
    job = seen[-1]
    assert job["state"] == "done", job
    progress = [s["progress"] for s in seen]
    assert all(0.0 <= p <= 1.0 for p in progress) and progress == sorted(progress) and progress[-1] == 1.0

    doc = c.get(f"/v1/models/{job['model']}").json()
    validate_model_document(doc)
    assert doc["id"] == job["model"] and doc["provenance"]["log_sha256"] == sha
    assert str(api.settings.store) not in json.dumps(doc)  # no server paths leak into documents
    mode = nearest_mode(doc, 2.5)
    assert mode["frequency_hz"] == pytest.approx(2.5, rel=0.01)
    assert mode["damping"] == pytest.approx(0.03, rel=0.2)
    assert [m["id"] for m in c.get("/v1/models", params={"antenna": "DSS-E2E", "axis": "azimuth"}).json()] \
        == [job["model"]]
    assert c.get("/v1/models", params={"antenna": "DSS-E2E", "axis": "elevation"}).json() == []

    f = np.geomspace(0.2, 15.0, 60)
    frf = c.get(f"/v1/models/{job['model']}/frf", params={"fmin": 0.2, "fmax": 15.0, "n": 60}).json()
    np.testing.assert_allclose(frf["frequency_hz"], f, rtol=1e-12)
    h = np.array(frf["real"]) + 1j * np.array(frf["imag"])
    d = doc["discrete"]
    dt = doc["sample_time_s"]
    _, h_scipy = scipy.signal.dfreqresp((d["A"], d["B"], d["C"], d["D"], dt), w=2 * np.pi * f * dt)
    np.testing.assert_allclose(h, h_scipy, rtol=1e-8)
    np.testing.assert_allclose(frf["magnitude_db"], 20 * np.log10(np.abs(h_scipy)), atol=1e-8)
    # ...and the model is the simulated loop: within 1 dB and 5 degrees of the truth
    truth = control.sample_system(velocity_loop(2.5)[0, 0], dt, "zoh")
    h_true = truth.frequency_response(2 * np.pi * f).complex.ravel()
    assert np.max(np.abs(20 * np.log10(np.abs(h / h_true)))) < 1.0
    assert np.max(np.abs(np.degrees(np.angle(h / h_true)))) < 5.0

    png = c.get(f"/v1/models/{job['model']}/bode.png")
    assert png.status_code == 200 and png.headers["content-type"] == "image/png"
    import matplotlib.image

    assert matplotlib.image.imread(io.BytesIO(png.content), format="png").shape[:2] == (600, 800)

    for path in ("/v1/models/nope", "/v1/models/nope/frf", "/v1/jobs/nope", "/v1/logs/nope"):
        r = c.get(path)
        assert r.status_code == 404 and isinstance(r.json()["detail"], str), (path, r.text)
    assert c.post("/v1/logs/nope/identify", json={}).status_code == 404
    for body, word in (({"order": 0}, "order"), ({"input": "/el/rate_cmd"}, "/el/rate_cmd"),
                       ({"colour": "red"}, "colour"), ({"input": "bad selector]"}, "selector"),
                       ({"drive": "nope"}, "built-in")):
        r = c.post(f"/v1/logs/{log['id']}/identify", json=body)
        assert r.status_code == 422 and word in r.json()["detail"], r.text
    r = c.get(f"/v1/models/{job['model']}/frf", params={"fmin": 50, "fmax": 10})
    assert r.status_code == 422 and "fmin" in r.json()["detail"]
    r = c.get(f"/v1/models/{job['model']}/frf", params={"fmax": 1000})
    assert r.status_code == 422 and "Nyquist" in r.json()["detail"]


@pytest.mark.parametrize("service_db", SERVICE_BACKENDS_PG_SLOW, indirect=True)
def test_concurrent_uploads_and_identifications(tmp_path, api):
    # requests in flight at once on the app's event loop (TestClient's portal is thread-safe):
    # identical bytes racing give one log, 20 jobs on 2 workers all finish with their own answer
    n = 20
    modes = [1.6 + 0.2 * i for i in range(n)]
    logs = [make_log(tmp_path / f"l{i}.mcap", mode_hz=f, seed=100 + i).read_bytes() for i, f in enumerate(modes)]
    twin = make_log(tmp_path / "twin.mcap", mode_hz=4.0, seed=7).read_bytes()
    before, blobs_before, _ = _state(api)
    with ThreadPoolExecutor(12) as pool:
        ups = list(pool.map(lambda b: api.post("/v1/logs", content=b), logs + [twin] * 8))
        assert [u.status_code for u in ups] == [201] * (n + 8), [u.text for u in ups if u.status_code != 201]
        ids = [u.json()["id"] for u in ups[:n]]
        assert len({u.json()["id"] for u in ups[n:]}) == 1  # identical bytes raced: one log
        jobs = list(pool.map(lambda i: api.post(f"/v1/logs/{i}/identify", json={}), ids))
    assert [j.status_code for j in jobs] == [202] * n
    states = [wait_job(api, j.json()["job"], timeout=240)[-1] for j in jobs]
    assert [s["state"] for s in states] == ["done"] * n, [s.get("error") for s in states]
    assert len({s["model"] for s in states}) == n
    for f, data, s in zip(modes, logs, states):
        doc = api.get(f"/v1/models/{s['model']}").json()
        assert doc["provenance"]["log_sha256"] == hashlib.sha256(data).hexdigest()
        assert nearest_mode(doc, f)["frequency_hz"] == pytest.approx(f, rel=0.01)
    after, blobs, tmp = _state(api)
    assert len(after - before) == n + 1 and len(blobs) - len(blobs_before) == n + 1 and tmp == []


def test_bad_logs_and_oversized_uploads_are_refused(tmp_path, api):
    good = make_log(tmp_path / "g.mcap", seed=3).read_bytes()
    corpus = {
        "empty": b"",
        "truncated": good[: len(good) // 2],
        "not MCAP": b"time,rate_cmd,encoder\n0,0.1,0.2\n" * 200,
        "garbage tail": good + os.urandom(4000),
        "garbage": os.urandom(50_000),
    }
    c = api
    before = _state(api)
    for what, body in corpus.items():
        for r in (c.post("/v1/logs", content=body), c.post("/v1/logs", files={"file": ("x.mcap", body)})):
            assert r.status_code == 422, (what, r.status_code, r.text)
            detail = r.json()["detail"]
            assert isinstance(detail, str) and detail and "\n" not in detail, (what, detail)
            assert str(api.settings.store) not in detail, detail
    big = good + os.urandom(LIMIT - len(good) + 1)
    chunks = (big[i:i + 65536] for i in range(0, len(big), 65536))  # no Content-Length: chunked
    for r in (c.post("/v1/logs", content=big), c.post("/v1/logs", content=chunks),
              c.post("/v1/logs", files={"file": ("big.mcap", big)})):
        assert r.status_code == 413 and str(LIMIT) in r.json()["detail"], r.text
    r = c.post("/v1/logs", files={"other": ("g.mcap", good)})
    assert r.status_code == 422 and "'file'" in r.json()["detail"]
    r = c.post("/v1/logs", content=b"--x\r\nnonsense", headers={"content-type": "multipart/form-data; boundary=x"})
    assert r.status_code == 422, r.text
    assert _state(api) == before  # nothing of a refused upload stays behind
    assert c.post("/v1/logs", files={"file": ("g.mcap", good)}).json()["filename"] == "g.mcap"


def _client(api, token: str | None = None, scheme: str = "Bearer") -> TestClient:
    """Another client of the running app (not entered: its lifespan is ``api``'s), with ``token``."""
    return TestClient(api.app, headers={"Authorization": f"{scheme} {token}"} if token else {})


def test_token_required_on_v1_only(tmp_path, api):
    data = make_log(tmp_path / "a.mcap", seed=4).read_bytes()
    assert _client(api).get("/healthz").status_code == 200
    before = _state(api)
    for token in (None, "wrong", TOKEN + "-but-longer", TOKEN[:-1]):
        c = _client(api, token)
        for r in (c.get("/v1/logs"), c.get("/v1/models"), c.get("/v1/jobs/x"), c.post("/v1/logs", content=data)):
            assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer", r.text
            assert isinstance(r.json()["detail"], str)
    r = _client(api, TOKEN, scheme="Basic").get("/v1/logs")
    assert r.status_code == 401
    assert _state(api) == before  # the unauthorised upload stored nothing
    assert api.post("/v1/logs", content=data).status_code == 201


def test_identify_holdout_option(tmp_path, api):
    # "holdout": as antid identify --holdout: "none" estimates on all the data (no validation
    # section), a fraction holds out that much; anything else is refused at submission
    log_id = api.post("/v1/logs", content=make_log(tmp_path / "h.mcap", seed=12).read_bytes()).json()["id"]
    for holdout, split in (("none", None), (0.2, "last 20 % of the log")):
        r = api.post(f"/v1/logs/{log_id}/identify", json={"holdout": holdout})
        assert r.status_code == 202, r.text
        job = wait_job(api, r.json()["job"])[-1]
        assert job["state"] == "done" and job["params"]["holdout"] == holdout, job
        doc = api.get(f"/v1/models/{job['model']}").json()
        assert doc.get("validation", {}).get("split") == split
    for bad in (1.5, 0, "all"):
        r = api.post(f"/v1/logs/{log_id}/identify", json={"holdout": bad})
        assert r.status_code == 422 and "holdout" in r.text, r.text


def test_request_bounds(tmp_path, api):
    # bodies other than uploads are small JSON: refused before they are read whole; an order,
    # an offset beyond what can be meant: 422, not a job that runs for hours or a 500
    log_id = api.post("/v1/logs", content=make_log(tmp_path / "b.mcap", seed=8).read_bytes()).json()["id"]
    pad = {"input": "/az/rate_cmd", "pad": "x" * 100_000}
    for r in (api.post(f"/v1/logs/{log_id}/identify", json=pad),
              api.post(f"/v1/logs/{log_id}/identify", content=(json.dumps(pad).encode()[i:i + 4096]
                                                               for i in range(0, 100_100, 4096)),
                       headers={"content-type": "application/json"})):
        assert r.status_code == 413 and "larger than 65536 bytes" in r.json()["detail"], r.text
    r = api.post(f"/v1/logs/{log_id}/identify", json={"order": 31})
    assert r.status_code == 422 and "order" in r.json()["detail"], r.text
    for path in ("/v1/logs", "/v1/models"):
        r = api.get(path, params={"offset": 2**63})
        assert r.status_code == 422 and "offset" in r.json()["detail"], r.text


def test_selectors_neither_given_nor_in_the_log_are_refused_at_once(tmp_path, api):
    from fieldlogs import write_log
    u = np.random.default_rng(1).standard_normal(12000)
    path = tmp_path / "bare.mcap"
    write_log(path, {"/u": (0, 5_000_000, u), "/y": (0, 5_000_000, np.cumsum(u) * 1e-3)})   # no antid.test
    log_id = api.post("/v1/logs", content=path.read_bytes()).json()["id"]
    r = api.post(f"/v1/logs/{log_id}/identify", json={"output": "/y"})
    assert r.status_code == 422 and r.json()["detail"] == (f"input: not given, and log {log_id} has no "
                                                           f"antid.test metadata naming it"), r.text
    r = api.post(f"/v1/logs/{log_id}/identify", json={"input": "/u", "output": "/y"})
    assert r.status_code == 202, r.text


@pytest.mark.parametrize("service_db", SERVICE_BACKENDS_PG_SLOW, indirect=True)
def test_a_second_server_on_the_same_store_touches_nothing(api):
    # its startup would clean the live server's uploads in progress and re-queue its jobs; the
    # live one here is the app in this process, the second a real `antid serve`
    part = api.settings.store / "tmp" / "in-progress.part"
    part.write_bytes(b"an upload being received")
    try:
        env = {k: v for k, v in os.environ.items() if not k.startswith("ANTID_") or k.startswith("ANTID_TEST_")}
        cmd = [sys.executable, "-m", "antid_cli", "serve", "--store", str(api.settings.store), "--port", "0"]
        if api.settings.db:
            cmd += ["--db", api.settings.db]
        second = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
        assert second.returncode == 2, second.stderr
        assert second.stderr == (f"error: --store {api.settings.store}: in use by another antid serve "
                                 f"(pid {os.getpid()})\n")
        assert part.read_bytes() == b"an upload being received"
        assert api.get("/v1/logs").status_code == 200
    finally:
        part.unlink()
