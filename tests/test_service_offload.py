"""What the helper processes take off the web process (``service.offload``): plots and upload checks.

A real ``antid serve`` (httpx over loopback, SQLite): while its helpers are busy rendering plots,
the web process still answers a job lookup and ``/healthz`` at once; a plot asked for again
is the kept one (``service.plots``), and a deleted model's plot is gone with it (in process).
"""
from __future__ import annotations

import statistics
import threading
import time
import zlib

import httpx
import pytest
import zstandard
from _service_server import SERVICE_BACKENDS_PG_SLOW, Server, make_log, wait_job

pytestmark = pytest.mark.timeout(300)

# generous for a loaded two-core machine: before the helpers, a job lookup took 600 ms under 40
# clients of bode.png, and the web process was what rendered
QUICK_S = 0.2


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """(server, job id, model id): a real server with one identified model."""
    tmp = tmp_path_factory.mktemp("offload")
    server = Server(tmp / "store", workers=1).start()
    try:
        with server.client() as c:
            log_id = c.post("/v1/logs", content=make_log(tmp / "small.mcap", seed=11).read_bytes()).json()["id"]
            job = wait_job(c, c.post(f"/v1/logs/{log_id}/identify", json={}).json()["job"])[-1]
            assert job["state"] == "done", job
        yield server, job["id"], job["model"]
    finally:
        server.stop()


def _timed_gets(client: httpx.Client, paths: list[str], stop: threading.Event) -> list[float]:
    """Seconds of each GET of ``paths`` in turn, until ``stop`` is set."""
    seconds = []
    while not stop.is_set():
        for path in paths:
            t = time.perf_counter()
            assert client.get(path).status_code == 200
            seconds.append(time.perf_counter() - t)
        time.sleep(0.02)
    return seconds


def test_plots_in_flight_do_not_slow_a_job_lookup_and_a_plot_is_kept(served):
    server, job_id, model_id = served
    plot = f"/v1/models/{model_id}/bode.png"
    with server.client() as c:
        c.get(f"/v1/jobs/{job_id}")   # connection and first-request costs out of the way
        stop = threading.Event()
        lookups: list[float] = []
        watcher = threading.Thread(target=lambda: lookups.extend(
            _timed_gets(c, [f"/v1/jobs/{job_id}", "/healthz"], stop)))

        async def many_plots() -> list[httpx.Response]:
            import asyncio

            limits = httpx.Limits(max_connections=40)
            async with httpx.AsyncClient(base_url=server.url, headers=c.headers, limits=limits, timeout=120) as ac:
                # 8 different plots (none kept yet), 40 requests: more than the helpers render at once
                return await asyncio.gather(*(ac.get(plot, params={"n": 300 + i % 8}) for i in range(40)))

        import asyncio

        watcher.start()
        t = time.perf_counter()
        try:
            replies = asyncio.run(many_plots())
        finally:
            stop.set()
            watcher.join()
        rendering_s = time.perf_counter() - t
        assert all(r.status_code == 200 and r.content.startswith(b"\x89PNG") for r in replies)
        assert len(lookups) >= 5, (lookups, rendering_s)
        # the median and the most of them, not the largest: the test's neighbours on a loaded CI
        # machine take the core for a moment now and then; a stalled API (311 ms median before
        # the plots left the web process) fails both
        slow = sum(x >= QUICK_S for x in lookups)
        assert statistics.median(lookups) < QUICK_S / 4 and slow <= max(1, len(lookups) // 10), (
            sorted(lookups)[-5:], statistics.median(lookups))

        # the same plot again: the kept PNG, identical and without a rendering
        again = []
        for _ in range(5):
            t = time.perf_counter()
            r = c.get(plot, params={"n": 300})
            again.append(time.perf_counter() - t)
            assert r.content == replies[0].content
        assert min(again) < min(rendering_s / 8, 0.05), (again, rendering_s)


@pytest.mark.parametrize("service_db", SERVICE_BACKENDS_PG_SLOW, indirect=True)
def test_a_kept_plot_is_counted_and_dropped_with_its_model(api, served, tmp_path):
    from service.tables import ModelRow

    server, _, model_id = served
    with server.client() as c:   # a document identified there, recorded here: no identification again
        doc = c.get(f"/v1/models/{model_id}").json()
    log_id = api.post("/v1/logs", content=make_log(tmp_path / "kept.mcap", seed=12).read_bytes(),
                      headers={"content-type": "application/octet-stream"}).json()["id"]
    svc = api.app.state.services
    with svc.db.write() as s:
        s.add(ModelRow(id=model_id, log_id=log_id, kind=doc["kind"], document=doc))
    plot = f"/v1/models/{model_id}/bode.png"
    first = api.get(plot, params={"n": 100})
    hits = svc.plots.cache.info().hits
    second = api.get(plot, params={"n": 100})
    assert second.status_code == 200 and second.content == first.content
    assert svc.plots.cache.info().hits == hits + 1
    assert api.get(plot, params={"n": 101}).content != first.content   # the query is part of the key
    assert api.delete(f"/v1/models/{model_id}").status_code == 204
    assert api.get(plot, params={"n": 100}).status_code == 404
    assert not [key for key in svc.plots.cache if key[0] == model_id]


def _rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS:")) / 1024


def test_bomb_uploads_are_checked_off_the_web_process(served, tmp_path):
    from _bombs import ATTACKS

    server, _, _ = served
    bombs = [make(tmp_path / f"{name}.mcap").read_bytes() for name, make in sorted(ATTACKS.items())]
    with server.client() as c:
        before = c.get("/v1/logs").json()
        rss = _rss_mb(server.proc.pid)
        stop = threading.Event()
        beats: list[float] = []
        watcher = threading.Thread(target=lambda: beats.extend(_timed_gets(c, ["/healthz"], stop)))
        refused = []
        with server.client() as up:
            watcher.start()
            try:
                deadline = time.monotonic() + 2.0
                while time.monotonic() < deadline:
                    refused += [up.post("/v1/logs", content=b) for b in bombs]
            finally:
                stop.set()
                watcher.join()
        assert {r.status_code for r in refused} == {422}
        assert all("\n" not in r.json()["detail"] and r.json()["detail"].startswith("upload: ") for r in refused)
        assert c.get("/v1/logs").json() == before
        # the median and the most of them (the test's neighbours take the core now and then on a
        # loaded CI machine): the issue's unbounded decoder stalled /healthz for 13.5 s; that the
        # decoding left the web process is the RSS check below
        late = sum(x >= 0.1 for x in beats)
        assert len(beats) >= 10 and statistics.median(beats) < 0.025 and late <= max(1, len(beats) // 10), (
            sorted(beats)[-5:], statistics.median(beats))
        # the decoding is the helpers': the web process holds a body's 1 MiB pieces at most
        assert _rss_mb(server.proc.pid) - rss < 40, (rss, _rss_mb(server.proc.pid))


def test_an_upload_is_described_after_its_check(api, tmp_path):
    from _bombs import block_message, chunk, write_bomb
    from mcap.data_stream import RecordBuilder
    from mcap.records import Message

    r = api.post("/v1/logs", content=make_log(tmp_path / "d.mcap", seed=13).read_bytes(),
                 headers={"content-type": "application/octet-stream"})
    assert r.status_code == 201, r.text
    checked = r.json()
    described = api.get(f"/v1/logs/{checked['id']}").json()   # waits for the description
    assert {s["selector"] for s in described["signals"]} == {c["topic"] for c in checked["channels"]}
    assert all(s["samples"] == 12000 for s in described["signals"]), described["signals"]
    for key in ("channels", "duration_s", "metadata", "sha256", "size"):
        assert described[key] == checked[key], key   # the check saw what the description sees
    assert described["duration_s"] == pytest.approx(60, abs=0.01)

    # a message the check does not decode is damaged: stored, described as such, not identified
    bad = RecordBuilder()
    Message(channel_id=1, log_time=10**9, data=b'{"t0_ns": 1000000000, "period', publish_time=10**9,
            sequence=1).write(bad)
    records = block_message(100) + bad.end() + block_message(100, t0_ns=2 * 10**9)
    _stored_but_refused(api, write_bomb(tmp_path / "damaged.mcap", [chunk("", records, len(records))]),
                        "bad antid.SampleBlock message at log_time 1000000000 ns")

    # a chunk whose content belies its CRC, in a file whose own CRC vouches it is as written:
    # the check leaves it compressed (fieldlogs.check_log); the description finds it
    records = block_message(100, t0_ns=10**9)
    lying = chunk("zstd", zstandard.ZstdCompressor().compress(records), len(records))
    lying.uncompressed_crc = zlib.crc32(records) ^ 1
    _stored_but_refused(api, write_bomb(tmp_path / "lying.mcap", [lying], index=True),
                        "corrupt chunk (size or CRC mismatch)")


def _stored_but_refused(api, path, why: str) -> str:
    """Upload ``path``: stored (201), its description names ``why``, identifying it is refused with it."""
    r = api.post("/v1/logs", content=path.read_bytes(), headers={"content-type": "application/octet-stream"})
    assert r.status_code == 201, r.text
    log_id = r.json()["id"]
    issues = api.get(f"/v1/logs/{log_id}").json()["issues"]
    assert any(why in i for i in issues), issues
    r = api.post(f"/v1/logs/{log_id}/identify", json={})
    assert r.status_code == 422 and f"log {log_id} cannot be read: upload: " in r.json()["detail"], r.text
    assert why in r.json()["detail"], r.text
    return log_id
