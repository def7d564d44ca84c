"""One server per database (issue 20, item 3): the lease row of ``service.lease``.

The attack: a second ``antid serve`` on the same database with another store re-queued the
first one's running job at its start and ran it against its own, empty store. Now it is
refused before it touches anything. SQLite and, with ANTID_TEST_POSTGRES_URL, PostgreSQL.
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
from datetime import timedelta
from pathlib import Path

import pytest
from _service_server import REPO, SERVICE_BACKENDS_PG_SLOW, make_log
from sqlalchemy import select, update

from service import lease as lease_mod
from service.db import Database
from service.lease import DatabaseInUse, ServerLease, machine_key
from service.tables import JobRow, JobState, LeaseRow, utcnow

pytestmark = pytest.mark.timeout(300)


@pytest.mark.parametrize("service_db", SERVICE_BACKENDS_PG_SLOW, indirect=True)
def test_a_second_server_on_the_same_database_is_refused_and_touches_nothing(api, tmp_path):
    # a job of the live server, running (as its worker left it): a second server's start would
    # re-queue it (attempt 2) and run it against its own store
    log_id = api.post("/v1/logs", content=make_log(tmp_path / "a.mcap", seed=31).read_bytes()).json()["id"]
    db = Database(api.settings.db_url)
    try:
        with db.write() as s:
            job = JobRow(log_id=log_id, params={}, state=JobState.RUNNING, progress=0.5, attempt=1,
                         worker_pid=os.getpid())
            s.add(job)
            s.flush()
            job_id = job.id
        with db.read() as s:
            lease = s.get(LeaseRow, 1)
            assert (lease.pid, lease.store) == (os.getpid(), str(api.settings.store.resolve()))
        db_arg = api.settings.db or str(api.settings.store / "antid.sqlite3")
        other = tmp_path / "other-store"
        env = {k: v for k, v in os.environ.items() if not k.startswith("ANTID_") or k.startswith("ANTID_TEST_")}
        second = subprocess.run([sys.executable, "-m", "antid_cli", "serve", "--store", str(other), "--db", db_arg,
                                 "--port", "0"], cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
        assert second.returncode == 2, second.stderr
        shown = lease_mod._shown(api.settings.db_url)
        assert second.stderr == (f"error: --db {shown}: in use by another antid serve (pid {os.getpid()} on "
                                 f"{socket.gethostname()}, store {api.settings.store.resolve()}); "
                                 "one server per database\n")
        assert "***" in shown or shown.endswith("antid.sqlite3")   # no password in the message
        with db.read() as s:
            row = s.get(JobRow, job_id)
            assert (row.state, row.attempt, row.progress) == (JobState.RUNNING, 1, 0.5)   # untouched
            assert s.get(LeaseRow, 1).pid == os.getpid()   # still the first server's
        assert not list((other / "blobs").rglob("*.part")) and api.get("/v1/logs").status_code == 200
    finally:
        with db.write() as s:
            s.execute(update(JobRow).where(JobRow.state == JobState.RUNNING).values(state=JobState.FAILED))
        db.dispose()


@pytest.fixture
def lease_db(db_url, tmp_path):
    """A migrated database with no lease in it: its URL."""
    from service.config import database_url

    url = database_url(db_url, tmp_path)
    db = Database(url)
    db.migrate()
    db.dispose()
    return url


def _row(url: str) -> LeaseRow | None:
    db = Database(url)
    try:
        with db.read() as s:
            return s.get(LeaseRow, 1)
    finally:
        db.dispose()


def _set(url: str, **values) -> None:
    db = Database(url)
    try:
        with db.write() as s:
            s.execute(update(LeaseRow).where(LeaseRow.id == 1).values(**values))
    finally:
        db.dispose()


def test_lease_is_renewed_released_and_refused_while_live(lease_db, tmp_path, monkeypatch):
    monkeypatch.setattr(lease_mod, "RENEW_S", 0.05)
    first = ServerLease(lease_db, tmp_path / "a")
    first.acquire()
    try:
        taken = _row(lease_db).expires_at
        threading.Event().wait(0.3)
        assert _row(lease_db).expires_at > taken   # renewed
        # a server elsewhere (another machine: its pid means nothing here), live: refused
        _set(lease_db, holder="far-holder", machine="elsewhere|x|y", pid=1, hostname="far")
        with pytest.raises(DatabaseInUse, match=r"in use by another antid serve \(pid 1 on far, store "):
            ServerLease(lease_db, tmp_path / "b").acquire()
    finally:
        first.release()
    assert _row(lease_db).holder == "far-holder"   # not ours any more: left alone
    _set(lease_db, expires_at=utcnow() - timedelta(seconds=1))   # ...until it expires
    second = ServerLease(lease_db, tmp_path / "b")
    second.acquire()
    assert _row(lease_db).holder == second.holder
    second.release()
    assert _row(lease_db) is None   # a stop releases it: the next server starts at once


def test_a_crashed_servers_lease_on_this_machine_is_taken_at_once(lease_db, tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(dead.stdout)
    first = ServerLease(lease_db, tmp_path / "a")
    first.acquire()
    first._stop.set()   # it "crashes": no renewal, no release
    first._thread.join()
    _set(lease_db, pid=dead_pid)   # its pid, now gone, on this machine
    assert _row(lease_db).machine == machine_key()
    again = ServerLease(lease_db, tmp_path / "a")
    again.acquire()   # not kept waiting LEASE_TTL_S
    try:
        assert _row(lease_db).holder == again.holder
    finally:
        again.release()
        first._db.dispose()


def test_a_frozen_server_that_lost_its_lease_says_so(lease_db, tmp_path, monkeypatch, caplog):
    monkeypatch.setattr(lease_mod, "RENEW_S", 0.05)
    stopped = threading.Event()
    first = ServerLease(lease_db, tmp_path / "a", on_lost=stopped.set)
    first.acquire()
    _set(lease_db, holder="someone-else")   # taken over while it was frozen past the TTL
    first._thread.join(5)
    assert first.lost and stopped.is_set() and "taken over by another server" in caplog.text
    first.release()
    assert _row(lease_db).holder == "someone-else"   # not deleted: not its lease


def test_of_servers_starting_at_once_one_gets_the_lease(lease_db, tmp_path):
    leases = [ServerLease(lease_db, tmp_path / f"s{i}") for i in range(6)]
    outcomes: list = [None] * len(leases)
    start = threading.Barrier(len(leases))

    def take(i: int) -> None:
        start.wait()
        try:
            leases[i].acquire()
            outcomes[i] = "taken"
        except DatabaseInUse as exc:
            outcomes[i] = str(exc)

    threads = [threading.Thread(target=take, args=(i,)) for i in range(len(leases))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    try:
        assert outcomes.count("taken") == 1, outcomes
        assert all("in use by another antid serve" in o or "taking it right now" in o
                   for o in outcomes if o != "taken"), outcomes
        winner = leases[outcomes.index("taken")]
        assert _row(lease_db).holder == winner.holder
    finally:
        for lease, outcome in zip(leases, outcomes):
            if outcome == "taken":
                lease.release()
            else:
                lease._db.dispose()


def test_lease_table_is_in_the_schema(lease_db):
    db = Database(lease_db)
    try:
        with db.read() as s:
            assert s.scalars(select(LeaseRow)).all() == []
    finally:
        db.dispose()
    assert Path(lease_mod.__file__).name == "lease.py"


@pytest.mark.slow
def test_a_server_whose_database_is_taken_over_stops(tmp_path):
    from _service_server import Server, alive

    from service.config import database_url

    server = Server(tmp_path / "store", workers=1).start()
    try:
        helpers = server.children(helpers=True)
        _set(database_url(None, server.store), holder="someone-else")   # as if it had been frozen past the TTL
        server.proc.wait(lease_mod.RENEW_S + 30)
        assert server.proc.returncode != 0
        out = server.output()
        assert "taken over by another server" in out and "error: --db: another antid serve took the database" in out
        assert not alive(helpers)
        assert _row(database_url(None, server.store)).holder == "someone-else"   # not deleted: not its lease
    finally:
        server.stop()
