"""wrk (a C load generator: the client is not what is measured) and the bare FastAPI app it is
compared with, for bench/bench_service.py.

``wrk_run`` drives one URL (or, with ``cycle``, that URL with ``?n=`` cycling over so many
values) and returns its percentiles from wrk's own histogram through a Lua ``done`` hook.
``BareApp`` serves fixed bytes as ``GET /v1/models/{id}`` from a FastAPI app under uvicorn
with ``antid serve``'s uvicorn options: the framework's floor for that route.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import httpx

_SCRIPT = """
counter = 0
cycle = tonumber(os.getenv("WRK_CYCLE") or "0")
request = function()
  if cycle > 0 then
    counter = counter + 1
    return wrk.format("GET", wrk.path .. "?n=" .. (100 + counter % cycle))
  end
  return wrk.format("GET", wrk.path)
end
done = function(summary, latency, requests)
  local e = summary.errors
  io.write(string.format('WRK {"requests": %d, "duration_us": %d, "errors": %d, "non2xx": %d, ' ..
    '"p50_us": %d, "p90_us": %d, "p99_us": %d, "max_us": %d}\\n', summary.requests, summary.duration,
    e.connect + e.read + e.write + e.timeout, e.status, latency:percentile(50), latency:percentile(90),
    latency:percentile(99), latency.max))
end
"""

# the bare app: what FastAPI and uvicorn cost for the route, with antid serve's uvicorn options
_BARE = """
import os, sys
import uvicorn
from fastapi import FastAPI
from fastapi.responses import Response

BODY = open(os.environ["BARE_BODY"], "rb").read()
app = FastAPI()

@app.get("/v1/models/{model_id}")
async def get_model(model_id: str) -> Response:
    return Response(BODY, media_type="application/json")

uvicorn.run(app, host="127.0.0.1", port=int(sys.argv[1]), log_level="warning")
"""


@dataclass(frozen=True)
class WrkResult:
    """One wrk run: requests/s and latency percentiles (ms); ``bad``: errors and non-2xx replies."""

    rps: float
    p50_ms: float
    p90_ms: float
    p99_ms: float
    max_ms: float
    bad: int

    def line(self) -> str:
        return (f"p50 {self.p50_ms:6.1f} ms   p99 {self.p99_ms:6.1f} ms   {self.rps:7.0f} requests/s"
                + (f"   ({self.bad} errors)" if self.bad else ""))


def wrk_run(url: str, connections: int, seconds: float, threads: int = 1, cycle: int = 0,
            headers: dict[str, str] | None = None) -> WrkResult:
    """``wrk -t threads -c connections -d seconds url`` (``cycle``: ``?n=`` over so many values)."""
    if shutil.which("wrk") is None:
        sys.exit("wrk is not installed: sudo bench/setup.sh (Debian package wrk)")
    with tempfile.NamedTemporaryFile("w", suffix=".lua", delete=False) as f:
        f.write(_SCRIPT)
    try:
        cmd = ["wrk", "-t", str(threads), "-c", str(connections), "-d", f"{seconds:g}s", "--timeout", "30s",
               "-s", f.name]
        for k, v in (headers or {}).items():
            cmd += ["-H", f"{k}: {v}"]
        out = subprocess.run(cmd + [url], capture_output=True, text=True, check=True,
                             env=dict(os.environ, WRK_CYCLE=str(cycle))).stdout
    finally:
        os.unlink(f.name)
    r = json.loads(next(line for line in out.splitlines() if line.startswith("WRK "))[4:])
    return WrkResult(r["requests"] / (r["duration_us"] / 1e6), r["p50_us"] / 1e3, r["p90_us"] / 1e3,
                     r["p99_us"] / 1e3, r["max_us"] / 1e3, r["errors"] + r["non2xx"])


class BareApp:
    """The bare FastAPI app serving ``body`` as ``GET /v1/models/{id}`` on ``port``."""

    def __init__(self, body: bytes, port: int) -> None:
        self.port = port
        self._dir = Path(tempfile.mkdtemp(prefix="antid-bare-"))
        (self._dir / "body.json").write_bytes(body)
        (self._dir / "bare.py").write_text(_BARE)
        self.proc: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def __enter__(self) -> "BareApp":
        self.proc = subprocess.Popen([sys.executable, str(self._dir / "bare.py"), str(self.port)],
                                     env=dict(os.environ, BARE_BODY=str(self._dir / "body.json")))
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                httpx.get(f"{self.url}/v1/models/x", timeout=1.0)
                return self
            except httpx.TransportError:
                time.sleep(0.1)
        raise RuntimeError("the bare app did not start")

    def __exit__(self, *exc) -> None:
        if self.proc is not None:
            self.proc.terminate()
            self.proc.wait(10)
        shutil.rmtree(self._dir, ignore_errors=True)
