"""Helpers of the service tests: a real ``antid serve`` in a subprocess, and small logs.

The server runs as ``python -m antid_cli serve`` on a free loopback port, in its own
session (process group) so that its worker processes can be cleaned up with it.
Logs come from ``antid.simulate.simulate_loop`` over a velocity-loop stand-in with
one flexible mode whose frequency each test chooses, so that every log has its own,
known answer.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import control
import httpx
import numpy as np

REPO = Path(__file__).resolve().parents[1]
LAG_HZ = 8.0
DAMPING = 0.03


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
        env = {k: v for k, v in os.environ.items() if k != "ANTID_TOKEN"}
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

    def children(self) -> list[int]:
        """Pids of the server's worker processes (children running multiprocessing's spawn_main)."""
        pids = []
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
                cmdline = (stat.parent / "cmdline").read_bytes()
            except (OSError, ValueError, IndexError):
                continue
            if self.proc and ppid == self.proc.pid and b"spawn_main" in cmdline:
                pids.append(int(stat.parent.name))
        return pids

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
        headers = {"Authorization": f"Bearer {token}"} if token else {}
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
