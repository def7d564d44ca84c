"""The HTTP service, end to end: a real ``antid serve`` subprocess spoken to with httpx.

Every test runs against SQLite and, with ANTID_TEST_POSTGRES_URL set (``.ci/postgres.sh``),
against PostgreSQL. Truth: the simulated loops' known mode frequencies and response
(python-control), scipy's ``dfreqresp`` of the served matrices, SHA-256 of the bytes.
"""
from __future__ import annotations

import asyncio
import contextlib
import hashlib
import io
import json
import os
import signal
import time
import uuid

import control
import httpx
import numpy as np
import pytest
import scipy.signal
from _service_server import Server, make_log, velocity_loop, wait_job
from sqlalchemy.engine import make_url

TOPICS = {"/az/rate_cmd", "/az/encoder", "/az/tachometer", "/az/current"}
pytestmark = pytest.mark.timeout(300)


BACKENDS = ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]
TOKEN = "s3cret-token"
LIMIT = 1_000_000  # --max-upload of the shared server: the 60 s logs are ~0.46 MB


@contextlib.contextmanager
def database(kind: str):
    """None (the server's default SQLite file in its store) or the URL of a fresh PostgreSQL database."""
    if kind == "sqlite":
        yield None
        return
    base = os.environ.get("ANTID_TEST_POSTGRES_URL")
    if not base:
        if os.environ.get("CI"):  # CI starts a server (.ci/run): a missing one is a failure there
            pytest.fail("CI is set but ANTID_TEST_POSTGRES_URL is not: .ci/postgres.sh did not run")
        pytest.skip("ANTID_TEST_POSTGRES_URL is not set; start a server with: eval \"$(.ci/postgres.sh)\"")
    import psycopg

    url = make_url(base)
    name = f"antid_t_{uuid.uuid4().hex[:12]}"
    admin = url.set(drivername="postgresql").render_as_string(hide_password=False)
    with psycopg.connect(admin, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    try:
        yield url.set(database=name).render_as_string(hide_password=False)
    finally:
        with psycopg.connect(admin, autocommit=True) as conn:
            conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


@pytest.fixture(scope="module", params=BACKENDS)
def shared(request, tmp_path_factory):
    """One server per backend for the tests that need no special setup (token and limit set)."""
    with database(request.param) as db:
        server = Server(tmp_path_factory.mktemp("shared") / "store", db, token=TOKEN, max_upload=str(LIMIT))
        try:
            yield server.start()
        finally:
            server.stop()


@pytest.fixture(params=BACKENDS)
def db_url(request):
    with database(request.param) as db:
        yield db


def _nearest_mode(doc: dict, f_hz: float) -> dict:
    flexible = [m for m in doc["modes"] if m["kind"] == "flexible"]
    assert flexible, doc["modes"]
    return min(flexible, key=lambda m: abs(m["frequency_hz"] - f_hz))


def _store_files(store) -> tuple[list, list]:
    """(blob files, temporary files) in a server's store."""
    return sorted(p for p in (store / "blobs").rglob("*") if p.is_file()), sorted((store / "tmp").iterdir())


def _state(server: Server) -> tuple[set, list, list]:
    """(log ids, blob files, temporary files) of a server."""
    with server.client() as c:
        ids = {x["id"] for x in c.get("/v1/logs", params={"limit": 1000}).json()}
    return (ids, *_store_files(server.store))


def test_upload_identify_fetch_and_restart(tmp_path, shared, validate_model_document):
    data = make_log(tmp_path / "a.mcap", mode_hz=2.5, seed=1, antenna="DSS-E2E").read_bytes()
    sha = hashlib.sha256(data).hexdigest()
    with shared.client() as c:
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
        assert str(shared.store) not in json.dumps(doc)  # no server paths leak into documents
        mode = _nearest_mode(doc, 2.5)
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

    shared.stop()
    shared.start()  # same database and store: everything is still there
    with shared.client() as c:
        assert c.get(f"/v1/logs/{log['id']}").json()["sha256"] == sha
        assert c.get(f"/v1/jobs/{job['id']}").json()["model"] == job["model"]
        assert c.get(f"/v1/models/{job['model']}").json() == doc
        assert c.post("/v1/logs", content=data).json()["id"] == log["id"]


def test_concurrent_uploads_and_identifications(tmp_path, shared):
    n = 20
    modes = [1.6 + 0.2 * i for i in range(n)]
    logs = [make_log(tmp_path / f"l{i}.mcap", mode_hz=f, seed=100 + i).read_bytes() for i, f in enumerate(modes)]
    twin = make_log(tmp_path / "twin.mcap", mode_hz=4.0, seed=7).read_bytes()
    before, blobs_before, _ = _state(shared)

    async def run():
        async with httpx.AsyncClient(base_url=shared.url, timeout=120,
                                     headers={"Authorization": f"Bearer {TOKEN}"}) as c:
            ups = await asyncio.gather(*(c.post("/v1/logs", content=b) for b in logs + [twin] * 8))
            assert [u.status_code for u in ups] == [201] * (n + 8), [u.text for u in ups if u.status_code != 201]
            ids = [u.json()["id"] for u in ups[:n]]
            assert len({u.json()["id"] for u in ups[n:]}) == 1  # identical bytes raced: one log
            jobs = await asyncio.gather(*(c.post(f"/v1/logs/{i}/identify", json={}) for i in ids))
            assert [j.status_code for j in jobs] == [202] * n
            job_ids = [j.json()["job"] for j in jobs]
            deadline = time.monotonic() + 240
            while True:
                states = [(await c.get(f"/v1/jobs/{j}")).json() for j in job_ids]
                if all(s["state"] in ("done", "failed") for s in states) or time.monotonic() > deadline:
                    break
                await asyncio.sleep(0.2)
            docs = [(await c.get(f"/v1/models/{s['model']}")).json() if s["model"] else None for s in states]
            return states, docs

    states, docs = asyncio.run(run())
    assert [s["state"] for s in states] == ["done"] * n, [s.get("error") for s in states]
    assert len({s["model"] for s in states}) == n
    for f, data, doc in zip(modes, logs, docs):
        assert doc["provenance"]["log_sha256"] == hashlib.sha256(data).hexdigest()
        assert _nearest_mode(doc, f)["frequency_hz"] == pytest.approx(f, rel=0.01)
    after, blobs, tmp = _state(shared)
    assert len(after - before) == n + 1 and len(blobs) - len(blobs_before) == n + 1 and tmp == []


def test_bad_logs_and_oversized_uploads_are_refused(tmp_path, shared):
    good = make_log(tmp_path / "g.mcap", seed=3).read_bytes()
    corpus = {
        "empty": b"",
        "truncated": good[: len(good) // 2],
        "not MCAP": b"time,rate_cmd,encoder\n0,0.1,0.2\n" * 200,
        "garbage tail": good + os.urandom(4000),
        "garbage": os.urandom(50_000),
    }
    before = _state(shared)
    with shared.client() as c:
        for what, body in corpus.items():
            for r in (c.post("/v1/logs", content=body), c.post("/v1/logs", files={"file": ("x.mcap", body)})):
                assert r.status_code == 422, (what, r.status_code, r.text)
                detail = r.json()["detail"]
                assert isinstance(detail, str) and detail and "\n" not in detail, (what, detail)
                assert str(shared.store) not in detail, detail
        big = good + os.urandom(LIMIT - len(good) + 1)
        chunks = (big[i:i + 65536] for i in range(0, len(big), 65536))  # no Content-Length: chunked
        for r in (c.post("/v1/logs", content=big), c.post("/v1/logs", content=chunks),
                  c.post("/v1/logs", files={"file": ("big.mcap", big)})):
            assert r.status_code == 413 and str(LIMIT) in r.json()["detail"], r.text
        r = c.post("/v1/logs", files={"other": ("g.mcap", good)})
        assert r.status_code == 422 and "'file'" in r.json()["detail"]
        r = c.post("/v1/logs", content=b"--x\r\nnonsense", headers={"content-type": "multipart/form-data; boundary=x"})
        assert r.status_code == 422, r.text
    assert _state(shared) == before  # nothing of a refused upload stays behind
    with shared.client() as c:
        assert c.post("/v1/logs", files={"file": ("g.mcap", good)}).json()["filename"] == "g.mcap"


def test_token_required_on_v1_only(tmp_path, shared):
    data = make_log(tmp_path / "a.mcap", seed=4).read_bytes()
    assert httpx.get(shared.url + "/healthz").status_code == 200
    before = _state(shared)
    for token in (None, "wrong", TOKEN + "-but-longer", TOKEN[:-1]):
        with shared.client(token=token) as c:
            for r in (c.get("/v1/logs"), c.get("/v1/models"), c.get("/v1/jobs/x"), c.post("/v1/logs", content=data)):
                assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer", r.text
                assert isinstance(r.json()["detail"], str)
    r = httpx.get(shared.url + "/v1/logs", headers={"Authorization": f"Basic {TOKEN}"})
    assert r.status_code == 401
    assert _state(shared) == before  # the unauthorised upload stored nothing
    with shared.client() as c:
        assert c.post("/v1/logs", content=data).status_code == 201


def _wait_running(c: httpx.Client, job_id: str) -> None:
    deadline = time.monotonic() + 120
    while (state := c.get(f"/v1/jobs/{job_id}").json()["state"]) == "queued" and time.monotonic() < deadline:
        time.sleep(0.01)
    assert state == "running", state


def test_killed_worker_and_crashed_server_never_leave_jobs_running(tmp_path, db_url):
    slow = make_log(tmp_path / "slow.mcap", mode_hz=2.2, seed=5, duration_s=600).read_bytes()
    small = make_log(tmp_path / "small.mcap", mode_hz=3.1, seed=6).read_bytes()
    server = Server(tmp_path / "store", db_url, workers=1).start()
    try:
        with server.client() as c:
            slow_id, small_id = (c.post("/v1/logs", content=b).json()["id"] for b in (slow, small))
            # 10 modes forced on a one-mode log: ~3 s of fits, still running when it is killed
            victim = c.post(f"/v1/logs/{slow_id}/identify", json={"order": 10}).json()["job"]
            behind = c.post(f"/v1/logs/{small_id}/identify", json={}).json()["job"]  # queued behind it
            _wait_running(c, victim)
            (pid,) = server.children()
            os.kill(pid, signal.SIGKILL)
            job = wait_job(c, victim)[-1]
            assert job["state"] == "failed" and "worker process died" in job["error"], job
            after = wait_job(c, behind)[-1]
            assert after["state"] == "done", after  # re-queued on the rebuilt pool
            doc = c.get(f"/v1/models/{after['model']}").json()
            assert _nearest_mode(doc, 3.1)["frequency_hz"] == pytest.approx(3.1, rel=0.01)
            assert pid not in server.children()

            crashed = c.post(f"/v1/logs/{slow_id}/identify", json={"order": 10}).json()["job"]
            _wait_running(c, crashed)
        server.stop(signal.SIGKILL)  # the server and its workers die mid-job
        server.start()
        with server.client() as c:
            job = c.get(f"/v1/jobs/{crashed}").json()
            assert job["attempt"] == 2 and job["state"] in ("queued", "running"), job  # re-queued at startup
            assert c.get(f"/v1/jobs/{victim}").json()["state"] == "failed"
    finally:
        server.stop(signal.SIGKILL)  # not waiting for the re-queued 600 s identification


@pytest.mark.slow
def test_job_on_a_surviving_worker_is_requeued_not_failed(tmp_path, db_url):
    """Two jobs run on two workers; one worker is killed: its job fails, the other job
    (whose worker the broken pool stops with SIGTERM) goes back to the queue and completes.
    10 modes forced on one-mode logs: ~3 s of fits each, so that both are still running when
    the kill comes (an identification on defaults takes 0.35 s, and the survivor finished
    first now and then)."""
    logs = [make_log(tmp_path / f"s{i}.mcap", mode_hz=f, seed=seed, duration_s=600).read_bytes()
            for i, (f, seed) in enumerate([(2.2, 5), (2.5, 1)])]
    server = Server(tmp_path / "store", db_url, workers=2).start()
    try:
        with server.client() as c:
            jobs = [c.post(f"/v1/logs/{c.post('/v1/logs', content=b).json()['id']}/identify",
                           json={"order": 10}).json()["job"] for b in logs]
            for j in jobs:
                _wait_running(c, j)
            pids = server.children()
            assert len(pids) == 2
            os.kill(pids[0], signal.SIGKILL)
            final = [wait_job(c, j, timeout=300)[-1] for j in jobs]
            states = sorted(f["state"] for f in final)
            assert states == ["done", "failed"], [(f["state"], f["error"], f["attempt"], f["message"]) for f in final]
            survivor = next(f for f in final if f["state"] == "done")
            assert survivor["attempt"] == 2, survivor
            failed = next(f for f in final if f["state"] == "failed")
            assert "worker process died" in failed["error"]
    finally:
        server.stop(signal.SIGKILL)


def test_identify_holdout_option(tmp_path, shared):
    # "holdout": as antid identify --holdout: "none" estimates on all the data (no validation
    # section), a fraction holds out that much; anything else is refused at submission
    with shared.client() as c:
        log_id = c.post("/v1/logs", content=make_log(tmp_path / "h.mcap", seed=12).read_bytes()).json()["id"]
        for holdout, split in (("none", None), (0.2, "last 20 % of the log")):
            r = c.post(f"/v1/logs/{log_id}/identify", json={"holdout": holdout})
            assert r.status_code == 202, r.text
            job = wait_job(c, r.json()["job"])[-1]
            assert job["state"] == "done" and job["params"]["holdout"] == holdout, job
            doc = c.get(f"/v1/models/{job['model']}").json()
            assert doc.get("validation", {}).get("split") == split
        for bad in (1.5, 0, "all"):
            r = c.post(f"/v1/logs/{log_id}/identify", json={"holdout": bad})
            assert r.status_code == 422 and "holdout" in r.text, r.text


def test_request_bounds(tmp_path, shared):
    # bodies other than uploads are small JSON: refused before they are read whole; an order,
    # an offset beyond what can be meant: 422, not a job that runs for hours or a 500
    log_id = None
    with shared.client() as c:
        log_id = c.post("/v1/logs", content=make_log(tmp_path / "b.mcap", seed=8).read_bytes()).json()["id"]
        pad = {"input": "/az/rate_cmd", "pad": "x" * 100_000}
        for r in (c.post(f"/v1/logs/{log_id}/identify", json=pad),
                  c.post(f"/v1/logs/{log_id}/identify", content=(json.dumps(pad).encode()[i:i + 4096]
                                                                 for i in range(0, 100_100, 4096)),
                         headers={"content-type": "application/json"})):
            assert r.status_code == 413 and "larger than 65536 bytes" in r.json()["detail"], r.text
        r = c.post(f"/v1/logs/{log_id}/identify", json={"order": 31})
        assert r.status_code == 422 and "order" in r.json()["detail"], r.text
        for path in ("/v1/logs", "/v1/models"):
            r = c.get(path, params={"offset": 2**63})
            assert r.status_code == 422 and "offset" in r.json()["detail"], r.text


def test_a_second_server_on_the_same_store_touches_nothing(tmp_path, shared):
    # its startup would clean the live server's uploads in progress and re-queue its jobs
    part = shared.store / "tmp" / "in-progress.part"
    part.write_bytes(b"an upload being received")
    try:
        second = Server(shared.store, shared.db, token=TOKEN)
        # (its output goes to the shared server's log file: the last line is the second's)
        with pytest.raises(RuntimeError, match=rf"(?s)^server exited with 2:.*\nerror: --store .*: in use by another "
                                               rf"antid serve \(pid {shared.proc.pid}\)\n$"):
            second.start()
        assert part.read_bytes() == b"an upload being received"
        with shared.client() as c:
            assert c.get("/v1/logs").status_code == 200
    finally:
        part.unlink()


def test_workers_end_with_a_killed_server(tmp_path):
    server = Server(tmp_path / "store", workers=1).start()
    try:
        deadline = time.monotonic() + 30
        while not (workers := server.children()) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert workers
        os.kill(server.proc.pid, signal.SIGKILL)    # the server alone, not its process group
        server.proc.wait(10)
        deadline = time.monotonic() + 10
        while any(os.path.exists(f"/proc/{p}") and "Z" not in _proc_state(p) for p in workers) \
                and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(os.path.exists(f"/proc/{p}") and "Z" not in _proc_state(p) for p in workers)
    finally:
        with contextlib.suppress(ProcessLookupError):   # the group's leader is gone already
            server.stop(signal.SIGKILL)


def _proc_state(pid: int) -> str:
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


def test_a_stop_does_not_wait_for_a_long_job(tmp_path):
    # SIGTERM (what a service manager sends) while an identification runs (30 modes forced on a
    # one-mode log: ~13 s of fits), with a 1 s grace: the server is gone within seconds, not when
    # the job ends, and the job runs again at the next start (its worker put it back in the
    # queue), not lost nor left 'running'
    slow = make_log(tmp_path / "slow.mcap", mode_hz=2.2, seed=5, duration_s=600).read_bytes()
    server = Server(tmp_path / "store", workers=1, extra=("--shutdown-grace", "1"))
    server.start()
    try:
        with server.client() as c:
            log_id = c.post("/v1/logs", content=slow).json()["id"]
            job_id = c.post(f"/v1/logs/{log_id}/identify", json={"order": 30}).json()["job"]
            _wait_running(c, job_id)
        t = time.monotonic()
        server.stop(signal.SIGTERM, timeout=30)
        assert time.monotonic() - t < 6
        server.start()
        with server.client() as c:
            job = c.get(f"/v1/jobs/{job_id}").json()
            assert job["state"] in ("queued", "running") and job["attempt"] == 1, job
            assert wait_job(c, job_id)[-1]["state"] == "done"
    finally:
        server.stop(signal.SIGKILL)


def test_selectors_neither_given_nor_in_the_log_are_refused_at_once(tmp_path, shared):
    from fieldlogs import write_log
    u = np.random.default_rng(1).standard_normal(12000)
    path = tmp_path / "bare.mcap"
    write_log(path, {"/u": (0, 5_000_000, u), "/y": (0, 5_000_000, np.cumsum(u) * 1e-3)})   # no antid.test
    with shared.client() as c:
        log_id = c.post("/v1/logs", content=path.read_bytes()).json()["id"]
        r = c.post(f"/v1/logs/{log_id}/identify", json={"output": "/y"})
        assert r.status_code == 422 and r.json()["detail"] == (f"input: not given, and log {log_id} has no "
                                                               f"antid.test metadata naming it"), r.text
        r = c.post(f"/v1/logs/{log_id}/identify", json={"input": "/u", "output": "/y"})
        assert r.status_code == 202, r.text
