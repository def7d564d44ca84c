"""The job pool in process: a dead worker fails its own job only, a broken pool is replaced,
jobs a dead server left ``running`` are re-queued (at most 3 attempts).

The app runs under ``TestClient`` with one worker; worker pids come from the jobs' rows
(``service.tables.JobRow.worker_pid``).
"""
from __future__ import annotations

import logging
import os
import signal
import time

import pytest
from _service_server import SERVICE_BACKENDS_PG_SLOW, alive, make_log, nearest_mode, wait_job, wait_running
from fastapi.testclient import TestClient
from sqlalchemy import update

from service import JobState, Settings, create_app
from service.db import Database
from service.jobs import DIED, MAX_ATTEMPTS
from service.tables import JobRow

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module")
def one_worker(service_db, tmp_path_factory):
    settings = Settings(store=tmp_path_factory.mktemp("jobs") / "store", db=service_db, token=None, workers=1,
                        shutdown_grace_s=0.0)
    with TestClient(create_app(settings), base_url="http://127.0.0.1", headers={"X-Antid-Request": "1"}) as client:
        client.settings = settings
        yield client


def _worker_pid(settings: Settings, job_id: str) -> int:
    db = Database(settings.db_url)
    try:
        with db.read() as s:
            return s.get(JobRow, job_id).worker_pid
    finally:
        db.dispose()


def _kill(pid: int) -> None:
    os.kill(pid, signal.SIGKILL)
    deadline = time.monotonic() + 10
    while alive([pid]) and time.monotonic() < deadline:
        time.sleep(0.02)


def test_a_dead_worker_fails_its_job_and_the_queue_runs_on(tmp_path, one_worker, slow_log):
    c = one_worker
    small = make_log(tmp_path / "small.mcap", mode_hz=3.1, seed=6).read_bytes()
    slow_id, small_id = (c.post("/v1/logs", content=b).json()["id"] for b in (slow_log, small))
    # 30 modes forced on a one-mode log: ~6 s of fits, still running when it is killed
    victim = c.post(f"/v1/logs/{slow_id}/identify", json={"order": 30}).json()["job"]
    behind = c.post(f"/v1/logs/{small_id}/identify", json={}).json()["job"]   # queued behind it
    wait_running(c, victim)
    assert c.get(f"/v1/jobs/{behind}").json()["state"] == JobState.QUEUED
    _kill(_worker_pid(c.settings, victim))
    job = wait_job(c, victim)[-1]
    assert job["state"] == JobState.FAILED and job["error"] == DIED and job["attempt"] == 1, job
    after = wait_job(c, behind)[-1]
    assert after["state"] == JobState.DONE and after["attempt"] == 1, after   # on the replacement worker
    doc = c.get(f"/v1/models/{after['model']}").json()
    assert nearest_mode(doc, 3.1)["frequency_hz"] == pytest.approx(3.1, rel=0.01)


def test_an_idle_worker_killed_breaks_nothing(tmp_path, one_worker, caplog):
    # pebble gives up a pool whose worker dies with no job running: the runner replaces it
    caplog.set_level(logging.WARNING, logger="antid.service")
    c = one_worker
    log_id = c.post("/v1/logs", content=make_log(tmp_path / "i.mcap", mode_hz=2.8, seed=9).read_bytes()).json()["id"]
    first = wait_job(c, c.post(f"/v1/logs/{log_id}/identify", json={}).json()["job"])[-1]
    assert first["state"] == JobState.DONE, first
    time.sleep(0.3)   # the worker back waiting for work
    _kill(_worker_pid(c.settings, first["id"]))
    time.sleep(0.3)   # pebble notices
    for _ in range(2):
        job = wait_job(c, c.post(f"/v1/logs/{log_id}/identify", json={}).json()["job"])[-1]
        assert job["state"] == JobState.DONE and job["attempt"] == 1, job
    assert "the worker pool broke; replaced" in caplog.text


@pytest.mark.parametrize("db_url", SERVICE_BACKENDS_PG_SLOW, indirect=True)
def test_jobs_a_dead_server_left_running_are_requeued_at_most_three_times(tmp_path, db_url):
    settings = Settings(store=tmp_path / "store", db=db_url, token=None, workers=1, shutdown_grace_s=0.0)
    log = make_log(tmp_path / "r.mcap", mode_hz=2.4, seed=10).read_bytes()
    with TestClient(create_app(settings), base_url="http://127.0.0.1", headers={"X-Antid-Request": "1"}) as c:
        log_id = c.post("/v1/logs", content=log).json()["id"]
        jobs = [wait_job(c, c.post(f"/v1/logs/{log_id}/identify", json={}).json()["job"])[-1]["id"] for _ in range(2)]
    db = Database(settings.db_url)
    try:  # as a server killed mid-job leaves them: running, on their first and on their last attempt
        with db.write() as s:
            for job_id, attempt in zip(jobs, (1, MAX_ATTEMPTS)):
                s.execute(update(JobRow).where(JobRow.id == job_id)
                          .values(state=JobState.RUNNING, attempt=attempt, model_id=None, progress=0.4))
    finally:
        db.dispose()
    with TestClient(create_app(settings), base_url="http://127.0.0.1", headers={"X-Antid-Request": "1"}) as c:
        retried, given_up = (c.get(f"/v1/jobs/{j}").json() for j in jobs)
        assert retried["attempt"] == 2 and retried["state"] in (JobState.QUEUED, JobState.RUNNING, JobState.DONE)
        assert given_up["state"] == JobState.FAILED and "interrupted 3 times" in given_up["error"], given_up
        assert wait_job(c, jobs[0])[-1]["state"] == JobState.DONE
