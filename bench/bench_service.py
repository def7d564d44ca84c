"""Service benchmark: model fetch against the framework's floor, plots under load, upload throughput.

    .venv/bin/python bench/bench_service.py [--only models,plots,upload] [--rounds 3] [--seconds 10]
                                            [--minutes 60] [--db URL]

Starts a real ``antid serve`` (loopback, free port, temp store) with the tests' helper
(tests/_service_server.py) and identifies one model, then
1. ``models``: ``GET /v1/models/{id}`` under wrk (C, one thread, ``--connections``), against a
   bare FastAPI app serving the same bytes under uvicorn with the same options (bench/_wrk.py),
   the two measured back to back ``--rounds`` times (the machine is shared): each figure's best,
   antid's ratios to the floor from those, and the median of the rounds' paired ratios.
2. ``plots``: ``GET /v1/models/{id}/bode.png`` under wrk with ``--plot-clients`` connections,
   the same plot (kept after its first rendering) and 200 different ones (``?n=`` cycling:
   rendered in the helpers until kept), while curl times ``GET /v1/jobs/{id}`` and ``/healthz``
   20 times a second each.
3. ``upload``: ``POST /v1/logs`` by curl (C, as wrk: the file read into memory before its
   clock starts, ``time_total``) of a ``--minutes`` long simulated log at ``--rate`` (distinct
   bytes each round; each round waits for the log's description, which a helper makes after the
   upload): MB/s of the upload (stream to the store, SHA-256, fsync, check, commit) against a
   plain file copy of the same bytes (``shutil.copyfile``, with and without fsync) and against
   what an upload must do at least ("hash+store": SHA-256 and write of the bytes, fsync, in
   this process), best of the rounds (median in brackets), and the ratios.
Needs wrk and curl (Debian packages; bench/setup.sh installs them).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
from _wrk import BareApp, WrkResult, wrk_run

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _service_server import Server, free_port, velocity_loop, wait_job  # noqa: E402


def _copy_mb_s(src: Path, dst: Path, fsync: bool) -> float:
    t = time.perf_counter()
    shutil.copyfile(src, dst)
    if fsync:
        fd = os.open(dst, os.O_RDONLY)
        os.fsync(fd)
        os.close(fd)
    dt = time.perf_counter() - t
    dst.unlink()
    return src.stat().st_size / dt / 1e6


def _hash_store_mb_s(data: bytes, dst: Path) -> float:
    """What the upload must do at least, in this process without HTTP: SHA-256 of the bytes and
    their write in 4 MiB blocks, then fsync."""
    block = 4 << 20
    t = time.perf_counter()
    h = hashlib.sha256()
    with open(dst, "wb") as f:
        for i in range(0, len(data), block):
            f.write(data[i:i + block])
            h.update(data[i:i + block])
        f.flush()
        os.fsync(f.fileno())
    dt = time.perf_counter() - t
    dst.unlink()
    return len(data) / dt / 1e6


def _best(runs: list[WrkResult]) -> WrkResult:
    """Each figure's best over the rounds: the least disturbed by the machine's other work."""
    return WrkResult(max(r.rps for r in runs), min(r.p50_ms for r in runs), min(r.p90_ms for r in runs),
                     min(r.p99_ms for r in runs), min(r.max_ms for r in runs), max(r.bad for r in runs))


def bench_models(server: Server, model_path: str, args) -> None:
    body = httpx.get(server.url + model_path).content
    mine, floor = [], []
    with BareApp(body, free_port()) as bare:
        assert httpx.get(bare.url + model_path).content == body
        for _ in range(args.rounds):   # back to back: a pair sees the same load of the machine
            mine.append(wrk_run(server.url + model_path, args.connections, args.seconds))
            floor.append(wrk_run(bare.url + model_path, args.connections, args.seconds))
    a, b = _best(mine), _best(floor)
    print(f"GET /v1/models/{{id}} ({len(body)} B), wrk 1 thread {args.connections} connections "
          f"{args.seconds:g} s, {args.rounds} rounds, each figure's best:")
    print(f"  antid     {a.line()}")
    print(f"  bare app  {b.line()}")
    med = statistics.median
    print(f"  antid/bare, best: p50 {a.p50_ms / b.p50_ms:.2f}   p99 {a.p99_ms / b.p99_ms:.2f}   "
          f"requests/s {a.rps / b.rps:.2f}   (targets: p99 <= 1.5, requests/s >= 0.67)")
    print(f"  antid/bare, median of the rounds' pairs: p50 {med(x.p50_ms / y.p50_ms for x, y in zip(mine, floor)):.2f}"
          f"   p99 {med(x.p99_ms / y.p99_ms for x, y in zip(mine, floor)):.2f}"
          f"   requests/s {med(x.rps / y.rps for x, y in zip(mine, floor)):.2f}")


def _lookups(url: str, path: str, seconds: float) -> subprocess.Popen:
    """curl fetching ``path`` 20 times a second for ``seconds`` on one connection, each request's
    status and ``time_total`` a line of its output: a C client, as wrk, whose own pauses
    (a Python client's collections and thread switches on the loaded cores) are not measured."""
    n = int(seconds * 20)
    return subprocess.Popen(["curl", "-s", "--rate", "20/s", "-o", "/dev/null", "-w", "%{http_code} %{time_total}\n",
                             f"{url}{path}?round=[1-{n}]"], stdout=subprocess.PIPE, text=True)


def _lookup_seconds(proc: subprocess.Popen) -> list[float]:
    out, _ = proc.communicate(timeout=120)
    replies = [line.split() for line in out.splitlines()]
    assert replies and all(code == "200" for code, _ in replies), out[-300:]
    return [float(s) for _, s in replies]


def bench_plots(server: Server, model_path: str, job_path: str, args) -> None:
    print(f"GET /v1/models/{{id}}/bode.png, wrk {args.plot_clients} connections {args.seconds:g} s, "
          f"GET /v1/jobs/{{id}} and /healthz timed by curl 20 times a second each meanwhile:")
    for label, cycle in (("the same plot", 0), ("200 different plots", 200)):
        watchers = {path: _lookups(server.url, path, args.seconds) for path in (job_path, "/healthz")}
        r = wrk_run(f"{server.url}{model_path}/bode.png", args.plot_clients, args.seconds, cycle=cycle)
        seconds = {path: _lookup_seconds(proc) for path, proc in watchers.items()}
        print(f"  {label:20s} {r.rps:7.1f} responses/s (p50 {r.p50_ms:.0f} ms)"
              + (f"   {r.bad} errors" if r.bad else ""))
        for path, what in ((job_path, "job lookup"), ("/healthz", "/healthz")):
            ms = np.percentile(seconds[path], [50, 99]) * 1e3
            print(f"      {what:10s} p50 {ms[0]:6.1f} ms  p99 {ms[1]:6.1f} ms  max {max(seconds[path]) * 1e3:6.1f} ms  "
                  f"({len(seconds[path])})")


def _curl_post(server: Server, path: Path, out: Path) -> tuple[int, float]:
    """``POST /v1/logs`` of ``path`` by curl: the status and the transfer's seconds."""
    head = ["-H", f"Authorization: Bearer {server.token}"] if server.token else ["-H", "X-Antid-Request: 1"]
    done = subprocess.run(["curl", "-s", "-o", str(out), "-w", "%{http_code} %{time_total}", *head,
                           "-H", "Content-Type: application/octet-stream", "--data-binary", f"@{path}",
                           f"{server.url}/v1/logs"], capture_output=True, text=True, check=True).stdout
    code, seconds = done.split()
    return int(code), float(seconds)


def bench_upload(server: Server, logs: list[Path], tmp: Path, args) -> None:
    up, cp, cps, hs = [], [], [], []
    answer = tmp / "answer.json"
    with server.client(timeout=600) as c:
        for path in logs:
            code, seconds = _curl_post(server, path, answer)
            assert code == 201, answer.read_text()
            up.append(path.stat().st_size / seconds / 1e6)
            c.get(f"/v1/logs/{json.loads(answer.read_text())['id']}")   # described: not running during the next
            cp.append(_copy_mb_s(path, tmp / "copy.mcap", fsync=False))
            cps.append(_copy_mb_s(path, tmp / "copy.mcap", fsync=True))
            hs.append(_hash_store_mb_s(path.read_bytes(), tmp / "copy.mcap"))
    code, seconds = _curl_post(server, logs[0], answer)
    dedup = logs[0].stat().st_size / seconds / 1e6
    size = logs[0].stat().st_size
    print(f"POST /v1/logs of a {args.minutes:g} min log at {args.rate:g} Hz ({size / 1e6:.1f} MB), "
          f"best of {len(logs)} (median in brackets):")
    for what, x in (("upload", up), ("copy", cp), ("copy+fsync", cps), ("hash+store", hs)):
        print(f"  {what:10s} {max(x):6.0f} MB/s ({statistics.median(x):.0f})")
    print(f"  upload/copy {max(up) / max(cp):.3f}   upload/(copy+fsync) {max(up) / max(cps):.3f}   (target >= 0.20)"
          f"   upload/(hash+store) {max(up) / max(hs):.3f}")
    print(f"  the same bytes again (hash only, deduplicated): {dedup:.0f} MB/s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="models,plots,upload", help="sections, comma-separated")
    ap.add_argument("--connections", type=int, default=50, help="wrk connections on the model route")
    ap.add_argument("--plot-clients", type=int, default=40, help="wrk connections on bode.png")
    ap.add_argument("--seconds", type=float, default=10.0, help="each wrk run")
    ap.add_argument("--minutes", type=float, default=60.0, help="length of the uploaded log")
    ap.add_argument("--rate", type=float, default=1000.0, help="its sample rate (1 h at 1 kHz: 138 MB)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--db", default=None, help="database URL (default SQLite in the store)")
    args = ap.parse_args()
    only = set(args.only.split(","))

    from antid.simulate import simulate_loop, write_test

    tmp = Path(tempfile.mkdtemp(prefix="antid-bench-"))
    small = simulate_loop(velocity_loop(2.5), antenna="DSS-BENCH", axis="azimuth", duration_s=60, seed=1)
    write_test(small, tmp / "small.mcap")
    logs = []
    if "upload" in only:
        big = simulate_loop(velocity_loop(2.5), antenna="DSS-BENCH", axis="azimuth", duration_s=args.minutes * 60,
                            rate_hz=args.rate, seed=2)
        for i in range(args.rounds):  # distinct bytes each round, or the upload is deduplicated
            big.metadata["bench_round"] = str(i)
            write_test(big, tmp / f"big{i}.mcap")
            logs.append(tmp / f"big{i}.mcap")

    server = Server(tmp / "store", args.db, workers=2).start()
    try:
        with server.client(timeout=600) as c:
            log_id = c.post("/v1/logs", content=(tmp / "small.mcap").read_bytes()).json()["id"]
            job = wait_job(c, c.post(f"/v1/logs/{log_id}/identify", json={}).json()["job"], timeout=600)[-1]
            assert job["state"] == "done", job
        model_path, job_path = f"/v1/models/{job['model']}", f"/v1/jobs/{job['id']}"
        if "models" in only:
            bench_models(server, model_path, args)
        if "plots" in only:
            bench_plots(server, model_path, job_path, args)
        if "upload" in only:
            bench_upload(server, logs, tmp, args)
    finally:
        server.stop()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
