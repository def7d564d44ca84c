"""Service benchmark: model fetch latency under 50 concurrent clients, upload throughput.

    .venv/bin/python bench/bench_service.py [--clients 50] [--requests 2000] [--minutes 60] [--db URL]

Starts a real ``antid serve`` (loopback, free port, temp store) with the tests' helper
(tests/_service_server.py), then
1. ``GET /v1/models/{id}``: ``--clients`` httpx async clients, ``--requests`` requests in
   all (bounded); prints p50 / p90 / p99 latency and requests/s.
2. ``POST /v1/logs`` of a ``--minutes`` long simulated log (distinct bytes each round):
   MB/s of the upload (stream to the store, SHA-256, fsync, reader validation, commit)
   against a plain file copy of the same bytes (``shutil.copyfile``, with and without
   fsync) and prints the ratios.
"""
from __future__ import annotations

import argparse
import asyncio
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _service_server import Server, velocity_loop, wait_job  # noqa: E402


async def _latencies(url: str, path: str, clients: int, total: int) -> tuple[np.ndarray, float]:
    per_client = total // clients
    lat: list[float] = []
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(base_url=url, limits=limits, timeout=60) as c:
        async def one_client() -> None:
            for _ in range(per_client):
                t = time.perf_counter()
                r = await c.get(path)
                lat.append(time.perf_counter() - t)
                assert r.status_code == 200, r.text

        await c.get(path)  # warm the connection pool path once
        t0 = time.perf_counter()
        await asyncio.gather(*(one_client() for _ in range(clients)))
        wall = time.perf_counter() - t0
    return np.array(lat), wall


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--requests", type=int, default=2000)
    ap.add_argument("--minutes", type=float, default=60.0, help="length of the uploaded log")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--db", default=None, help="database URL (default SQLite in the store)")
    args = ap.parse_args()

    from antid.simulate import simulate_loop, write_test

    tmp = Path(tempfile.mkdtemp(prefix="antid-bench-"))
    small = simulate_loop(velocity_loop(2.5), antenna="DSS-BENCH", axis="azimuth", duration_s=60, seed=1)
    write_test(small, tmp / "small.mcap")
    big = simulate_loop(velocity_loop(2.5), antenna="DSS-BENCH", axis="azimuth", duration_s=args.minutes * 60, seed=2)
    logs = []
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
            model_path = f"/v1/models/{job['model']}"
            size = len(c.get(model_path).content)

        lat, wall = asyncio.run(_latencies(server.url, model_path, args.clients, args.requests))
        ms = np.percentile(lat, [50, 90, 99]) * 1e3
        print(f"GET /v1/models/{{id}} ({size} B document), {args.clients} concurrent clients, {lat.size} requests:")
        print(f"  p50 {ms[0]:.1f} ms   p90 {ms[1]:.1f} ms   p99 {ms[2]:.1f} ms   {lat.size / wall:.0f} requests/s")

        up, cp, cps = [], [], []
        with server.client(timeout=600) as c:
            for path in logs:
                data = path.read_bytes()
                t = time.perf_counter()
                r = c.post("/v1/logs", content=data)
                up.append(len(data) / (time.perf_counter() - t) / 1e6)
                assert r.status_code == 201, r.text
                cp.append(_copy_mb_s(path, tmp / "copy.mcap", fsync=False))
                cps.append(_copy_mb_s(path, tmp / "copy.mcap", fsync=True))
            t = time.perf_counter()
            c.post("/v1/logs", content=logs[0].read_bytes())
            dedup = len(data) / (time.perf_counter() - t) / 1e6
        med = statistics.median
        print(f"POST /v1/logs of a {args.minutes:g} min log ({len(data) / 1e6:.1f} MB), median of {args.rounds}:")
        print(f"  upload {med(up):.0f} MB/s   copy {med(cp):.0f} MB/s   copy+fsync {med(cps):.0f} MB/s   "
              f"upload/copy {med(up) / med(cp):.2f}   upload/(copy+fsync) {med(up) / med(cps):.2f}")
        print(f"  the same bytes again (hash only, deduplicated): {dedup:.0f} MB/s")
    finally:
        server.stop()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
