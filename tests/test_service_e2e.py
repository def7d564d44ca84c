"""The real ``antid serve`` process, end to end: kill -9 of a worker and of the server (its workers
end with it), a stop (SIGTERM) with a job running and a restart. httpx over loopback; SQLite and, with
ANTID_TEST_POSTGRES_URL set, PostgreSQL. The routes themselves are tested in process
(``test_service.py``).
"""
from __future__ import annotations

import hashlib
import os
import signal
import time

import pytest
from _service_server import SERVICE_BACKENDS_PG_SLOW, Server, alive, make_log, nearest_mode, wait_job, wait_running

pytestmark = pytest.mark.timeout(300)
TOKEN = "e2e-token"


@pytest.mark.parametrize("db_url", SERVICE_BACKENDS_PG_SLOW, indirect=True)
def test_killed_worker_and_crashed_server_never_leave_jobs_running(tmp_path, db_url, slow_log):
    small = make_log(tmp_path / "small.mcap", mode_hz=3.1, seed=6).read_bytes()
    server = Server(tmp_path / "store", db_url, workers=1).start()
    try:
        with server.client() as c:
            slow_id, small_id = (c.post("/v1/logs", content=b).json()["id"] for b in (slow_log, small))
            # 30 modes forced on a one-mode log: ~6 s of fits, still running when it is killed
            victim = c.post(f"/v1/logs/{slow_id}/identify", json={"order": 30}).json()["job"]
            behind = c.post(f"/v1/logs/{small_id}/identify", json={}).json()["job"]  # queued behind it
            wait_running(c, victim)
            (pid,) = server.children()
            os.kill(pid, signal.SIGKILL)
            job = wait_job(c, victim)[-1]
            assert job["state"] == "failed" and "worker process died" in job["error"], job
            after = wait_job(c, behind)[-1]
            assert after["state"] == "done", after  # run by the worker that replaced the dead one
            doc = c.get(f"/v1/models/{after['model']}").json()
            assert nearest_mode(doc, 3.1)["frequency_hz"] == pytest.approx(3.1, rel=0.01)
            assert pid not in server.children()

            crashed = c.post(f"/v1/logs/{slow_id}/identify", json={"order": 30}).json()["job"]
            wait_running(c, crashed)
            workers = server.children(helpers=True)
        assert len(workers) > len(server.children())   # the helpers end with it too
        os.kill(server.proc.pid, signal.SIGKILL)    # the server crashes mid-job (alone, not its group)...
        server.proc.wait(10)
        deadline = time.monotonic() + 10
        while alive(workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not alive(workers)                   # ...and its workers end with it
        server.start()
        with server.client() as c:
            job = c.get(f"/v1/jobs/{crashed}").json()
            assert job["attempt"] == 2 and job["state"] in ("queued", "running"), job  # re-queued at startup
            assert c.get(f"/v1/jobs/{victim}").json()["state"] == "failed"
    finally:
        server.stop(signal.SIGKILL)  # not waiting for the re-queued identification


@pytest.mark.slow
def test_job_on_a_surviving_worker_runs_on(tmp_path, db_url, slow_log):
    """Two jobs run on two workers; one worker is killed: its job fails, the other job runs on
    to the end on its own worker, not interrupted (attempt 1). 30 modes forced on one-mode
    logs: ~6 s of fits each, so that both are still running when the kill comes."""
    other = make_log(tmp_path / "s1.mcap", mode_hz=2.5, seed=1, duration_s=600).read_bytes()
    server = Server(tmp_path / "store", db_url, workers=2).start()
    try:
        with server.client() as c:
            jobs = [c.post(f"/v1/logs/{c.post('/v1/logs', content=b).json()['id']}/identify",
                           json={"order": 30}).json()["job"] for b in (slow_log, other)]
            for j in jobs:
                wait_running(c, j)
            pids = server.children()
            assert len(pids) == 2
            os.kill(pids[0], signal.SIGKILL)
            final = [wait_job(c, j, timeout=300)[-1] for j in jobs]
            states = sorted(f["state"] for f in final)
            assert states == ["done", "failed"], [(f["state"], f["error"], f["attempt"], f["message"]) for f in final]
            survivor = next(f for f in final if f["state"] == "done")
            assert survivor["attempt"] == 1, survivor
            failed = next(f for f in final if f["state"] == "failed")
            assert "worker process died" in failed["error"]
    finally:
        server.stop(signal.SIGKILL)


@pytest.mark.parametrize("db_url", SERVICE_BACKENDS_PG_SLOW, indirect=True)
def test_a_stop_does_not_wait_for_a_long_job_and_a_restart_keeps_everything(tmp_path, db_url, slow_log):
    # SIGTERM (what a service manager sends) while an identification runs (20 modes forced on a
    # one-mode log: ~3 s of fits), with a 1 s grace: the server is gone within seconds, not when
    # the job ends, and the job runs again at the next start (its worker put it back in the
    # queue), not lost nor left 'running'; the logs, jobs and models stored before are all there
    data = make_log(tmp_path / "a.mcap", mode_hz=2.5, seed=1).read_bytes()
    server = Server(tmp_path / "store", db_url, token=TOKEN, workers=1, extra=("--shutdown-grace", "1"))
    server.start()
    try:
        with server.client() as c:
            log = c.post("/v1/logs", content=data).json()
            done = wait_job(c, c.post(f"/v1/logs/{log['id']}/identify", json={}).json()["job"])[-1]
            assert done["state"] == "done", done
            doc = c.get(f"/v1/models/{done['model']}").json()
            log_id = c.post("/v1/logs", content=slow_log).json()["id"]
            job_id = c.post(f"/v1/logs/{log_id}/identify", json={"order": 20}).json()["job"]
            wait_running(c, job_id)
        t = time.monotonic()
        server.stop(signal.SIGTERM, timeout=30)
        assert time.monotonic() - t < 6
        server.start()  # same database and store
        with server.client() as c:
            job = c.get(f"/v1/jobs/{job_id}").json()
            assert job["state"] in ("queued", "running") and job["attempt"] == 1, job
            assert c.get(f"/v1/logs/{log['id']}").json()["sha256"] == hashlib.sha256(data).hexdigest()
            assert c.get(f"/v1/jobs/{done['id']}").json()["model"] == done["model"]
            assert c.get(f"/v1/models/{done['model']}").json() == doc
            assert c.post("/v1/logs", content=data).json()["id"] == log["id"]
            wait_running(c, job_id)          # it runs again (its fit takes seconds: not waited for)
    finally:
        server.stop(signal.SIGKILL)
