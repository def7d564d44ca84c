"""Helpers of the service tests: databases to test on, small logs, a real ``antid serve``.

Most service tests run the app in process (``create_app`` under FastAPI's ``TestClient``,
fixtures in ``conftest.py``); a few run ``python -m antid serve`` (``Server``) on a free
loopback port, in its own session (process group) so that its worker processes can be
cleaned up with it. Logs come from ``antid.simulate.simulate_loop`` over a velocity-loop
stand-in with one flexible mode whose frequency each test chooses, so that every log has
its own, known answer.
"""
from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import control
import httpx
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
LAG_HZ = 8.0
DAMPING = 0.03
TOKEN = "s3cret-token"
LIMIT = 1_000_000  # --max-upload of the shared app: the 60 s logs are ~0.46 MB
TOPICS = {"/az/rate_cmd", "/az/encoder", "/az/tachometer", "/az/current"}

# The schema today's code made with SQLAlchemy's ``create_all`` before there were migrations
# (its DDL, SQLite and PostgreSQL differing in the date-time type): databases to adopt.
LEGACY_DDL = """
CREATE TABLE logs (id VARCHAR(32) NOT NULL, sha256 VARCHAR(64) NOT NULL, size BIGINT NOT NULL,
  channels JSON NOT NULL, duration_s FLOAT, metadata JSON NOT NULL, info JSON NOT NULL, filename VARCHAR(255),
  created_at {ts} NOT NULL, PRIMARY KEY (id), UNIQUE (sha256));
CREATE TABLE jobs (id VARCHAR(32) NOT NULL, log_id VARCHAR(32) NOT NULL, params JSON NOT NULL,
  state VARCHAR(16) NOT NULL, progress FLOAT NOT NULL, message VARCHAR(200), error TEXT, model_id VARCHAR(32),
  attempt INTEGER NOT NULL, worker_pid INTEGER, created_at {ts} NOT NULL, started_at {ts}, finished_at {ts},
  PRIMARY KEY (id), FOREIGN KEY(log_id) REFERENCES logs (id));
CREATE INDEX ix_jobs_log_id ON jobs (log_id);
CREATE INDEX ix_jobs_state ON jobs (state);
CREATE TABLE models (id VARCHAR(32) NOT NULL, log_id VARCHAR(32) NOT NULL, job_id VARCHAR(32),
  kind VARCHAR(16) NOT NULL, antenna VARCHAR(100), axis VARCHAR(100), document JSON NOT NULL,
  created_at {ts} NOT NULL, PRIMARY KEY (id), FOREIGN KEY(log_id) REFERENCES logs (id));
CREATE INDEX ix_models_antenna ON models (antenna);
CREATE INDEX ix_models_axis ON models (axis);
CREATE INDEX ix_models_log_id ON models (log_id);
"""


def legacy_ddl(dialect: str) -> list[str]:
    """The statements of ``LEGACY_DDL`` for ``dialect`` (``sqlite`` or ``postgresql``)."""
    ts = "DATETIME" if dialect == "sqlite" else "TIMESTAMP WITH TIME ZONE"
    return [x.strip() for x in LEGACY_DDL.format(ts=ts).split(";") if x.strip()]


@contextlib.contextmanager
def database(kind: str) -> Iterator[str | None]:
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
    from sqlalchemy.engine import make_url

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


def nearest_mode(doc: dict, f_hz: float) -> dict:
    """The flexible mode of a model document nearest ``f_hz``."""
    flexible = [m for m in doc["modes"] if m["kind"] == "flexible"]
    assert flexible, doc["modes"]
    return min(flexible, key=lambda m: abs(m["frequency_hz"] - f_hz))


def store_files(store: Path) -> tuple[list, list]:
    """(blob files, temporary files) in a store."""
    return sorted(p for p in (store / "blobs").rglob("*") if p.is_file()), sorted((store / "tmp").iterdir())


def proc_state(pid: int) -> str:
    """The state letter of process ``pid`` in /proc (``Z`` when it is gone)."""
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


def alive(pids) -> list[int]:
    """Those of ``pids`` that still run (not gone, not zombies)."""
    return [p for p in pids if proc_state(p) != "Z"]


def _children(pid: int) -> list[tuple[int, bytes]]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (stat.parent / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == pid:
            out.append((int(stat.parent.name), cmdline))
    return out


HELPER_NAME = b"antid-helper"   # the helpers' process name (service.offload.init_helper)


def _comm(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/comm").read_bytes().strip()
    except OSError:
        return b""


def worker_pids(server_pid: int, helpers: bool = False) -> list[int]:
    """Pids of the worker processes of the server ``server_pid``: the children of its fork server
    (``multiprocessing.forkserver``), or its own ``spawn_main`` children; the jobs' workers only,
    or with ``helpers`` its plot and upload helpers too (``service.offload``)."""
    pids = []
    for pid, cmdline in _children(server_pid):
        if b"multiprocessing.forkserver" in cmdline:
            pids += [p for p, _ in _children(pid)]
        elif b"spawn_main" in cmdline:
            pids.append(pid)
    return pids if helpers else [p for p in pids if _comm(p) != HELPER_NAME]


def velocity_loop(mode_hz: float, damping: float = DAMPING) -> control.StateSpace:
    """rate_cmd -> encoder  G(s) = (1/s) · ω_l/(s + ω_l) · ω_n²/(s² + 2ζω_n s + ω_n²);
    wind torque through the same mode (1e-7 rad/(N·m) static), tachometer = s·encoder,
    current ∝ the lag's output."""
    wl, wn = 2 * np.pi * LAG_HZ, 2 * np.pi * mode_hz
    lag = control.tf([wl], [1, wl])
    mode = control.tf([wn**2], [1, 2 * damping * wn, wn**2])
    integ = control.tf([1], [1, 0])
    enc_r = integ * lag * mode
    enc_w = 1e-7 * control.tf([1], [1, 0.5]) * mode
    s = control.tf([1, 0], [1])
    cur_r, cur_w = 50 * lag, 1e-3 * control.tf([1], [1, 0.5])
    sys_tf = control.tf([[enc_r.num[0][0], enc_w.num[0][0]],
                         [(s * enc_r).num[0][0], (s * enc_w).num[0][0]],
                         [cur_r.num[0][0], cur_w.num[0][0]]],
                        [[enc_r.den[0][0], enc_w.den[0][0]],
                         [(s * enc_r).den[0][0], (s * enc_w).den[0][0]],
                         [cur_r.den[0][0], cur_w.den[0][0]]])
    return control.ss(sys_tf, inputs=["rate_cmd", "wind_torque"], outputs=["encoder", "tachometer", "current"])


def make_log(path: Path, mode_hz: float = 2.5, seed: int = 0, duration_s: float = 60.0,
             antenna: str = "DSS-TEST", axis: str = "azimuth") -> Path:
    """A simulated 200 Hz white-noise test of ``velocity_loop(mode_hz)`` written to ``path``."""
    from antid.simulate import simulate_loop, write_test

    test = simulate_loop(velocity_loop(mode_hz), antenna=antenna, axis=axis, duration_s=duration_s,
                         rate_hz=200.0, seed=seed, wind=1.0)
    write_test(test, path)
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``antid serve`` over ``store`` (and ``db``), started and stopped by the tests."""

    def __init__(self, store: Path, db: str | None = None, *, token: str | None = None, workers: int = 2,
                 max_upload: str | None = None, extra: tuple[str, ...] = ()) -> None:
        self.store, self.db, self.token, self.workers, self.max_upload = store, db, token, workers, max_upload
        self.extra = extra
        self.proc: subprocess.Popen | None = None
        self.port = 0
        self.log_path = store.parent / f"{store.name}-server.log"

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self, timeout: float = 60.0) -> "Server":
        self.port = free_port()
        cmd = [sys.executable, "-m", "antid_cli", "serve", "--port", str(self.port), "--store", str(self.store),
               "--workers", str(self.workers), "--log-level", "warning"]
        if self.db:
            cmd += ["--db", self.db]
        if self.max_upload:
            cmd += ["--max-upload", self.max_upload]
        cmd += list(self.extra)
        # the server's settings come from its options here, not from this environment
        env = {k: v for k, v in os.environ.items() if not k.startswith("ANTID_") or k.startswith("ANTID_TEST_")}
        if self.token:
            env["ANTID_TOKEN"] = self.token
        log = open(self.log_path, "ab")
        self.proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        log.close()
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited with {self.proc.returncode}:\n{self.output()}")
            try:
                if httpx.get(self.url + "/healthz", timeout=1.0).status_code == 200:
                    return self
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"server not up after {timeout} s:\n{self.output()}")

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")[-4000:] if self.log_path.exists() else ""

    def children(self, helpers: bool = False) -> list[int]:
        """Pids of the server's worker processes (with ``helpers``, its helpers' too)."""
        return worker_pids(self.proc.pid, helpers) if self.proc else []

    def stop(self, sig: int = signal.SIGINT, timeout: float = 60.0) -> None:
        """Stop the server (SIGINT: graceful; SIGKILL: a crash of it and its workers at once)."""
        if self.proc is None:
            return
        if sig == signal.SIGKILL:
            os.killpg(self.proc.pid, signal.SIGKILL)
        if self.proc.poll() is None:
            os.kill(self.proc.pid, sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(10)
        try:  # workers orphaned by a crash: the group is ours (start_new_session)
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc = None

    def client(self, token: str | None = "default", timeout: float = 60.0) -> httpx.Client:
        token = self.token if token == "default" else token
        # a program, not a web page: it says so (a token-less server refuses unmarked simple writes)
        headers = {"Authorization": f"Bearer {token}"} if token else {"X-Antid-Request": "1"}
        return httpx.Client(base_url=self.url, headers=headers, timeout=timeout)


def wait_job(client: httpx.Client, job_id: str, timeout: float = 120.0, until=("done", "failed")) -> list[dict]:
    """Poll ``GET /v1/jobs/{id}`` until its state is in ``until``; returns every reply seen."""
    seen = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        r = client.get(f"/v1/jobs/{job_id}")
        assert r.status_code == 200, r.text
        seen.append(r.json())
        if seen[-1]["state"] in until:
            return seen
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} still {seen[-1]['state']} after {timeout} s: {seen[-1]}")


def wait_running(client: httpx.Client, job_id: str, timeout: float = 120.0) -> None:
    """Wait until job ``job_id`` has left ``queued``; it must then be ``running``."""
    deadline = time.monotonic() + timeout
    while (state := client.get(f"/v1/jobs/{job_id}").json()["state"]) == "queued" and time.monotonic() < deadline:
        time.sleep(0.01)
    assert state == "running", state


#: the service tests' databases: SQLite, and PostgreSQL where ANTID_TEST_POSTGRES_URL is set
SERVICE_BACKENDS = ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]
#: for the costliest end-to-end tests, whose PostgreSQL run repeats what the other PostgreSQL
#: tests cover: that one runs with -m slow
SERVICE_BACKENDS_PG_SLOW = ["sqlite", pytest.param("postgres", marks=[pytest.mark.postgres, pytest.mark.slow])]
