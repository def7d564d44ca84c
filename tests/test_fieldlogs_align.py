"""Alignment onto the grid: gaps, NaN runs, jitter, rates, segments (closed-form truths)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.writer import Writer

from fieldlogs import FieldLogError, read_signals, write_log

T0 = 1_700_000_000_000_000_000
MS = 1_000_000


def blocks_log(path, channels, metadata=None):
    """channels: topic -> list of (t0_ns, period_ns, values) blocks, written with mcap directly."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        s = w.register_schema("antid.SampleBlock", "jsonschema", b"{}")
        msgs = []
        for topic, blocks in channels.items():
            cid = w.register_channel(topic, "json", s)
            msgs += [(t0, cid, {"t0_ns": t0, "period_ns": p, "values": list(map(float, v))}) for t0, p, v in blocks]
        if metadata:
            w.add_metadata("antid.test", metadata)
        for t0, cid, payload in sorted(msgs, key=lambda m: m[0]):
            w.add_message(cid, log_time=t0, publish_time=t0, data=json.dumps(payload).encode())
        w.finish()


def test_gap_splits_segments_is_reported_and_never_interpolated(tmp_path):
    path = tmp_path / "gap.mcap"
    rng = np.random.default_rng(0)
    u1, u2, y = rng.standard_normal(1000), rng.standard_normal(1500), rng.standard_normal(3000)
    blocks_log(path, {"/u": [(T0, MS, u1), (T0 + 1500 * MS, MS, u2)], "/y": [(T0, MS, y)]})
    rec = read_signals(path, ["/u", "/y"])
    assert rec.rate_hz == 1000 and rec.t0_ns == T0
    assert rec.segments == [(0, 1000), (1500, 3000)]
    assert np.all(np.isnan(rec.signals["/u"][1000:1500]))
    np.testing.assert_array_equal(rec.signals["/u"][:1000], u1)
    np.testing.assert_array_equal(rec.signals["/u"][1500:], u2)
    np.testing.assert_array_equal(rec.signals["/y"], y)
    (issue,) = rec.issues
    assert all(word in issue for word in (str(path), "/u", "gap of 0.501 s", "t=0.999 s", "t=1.5 s")), issue
    parts = rec.segment_arrays(1000)
    assert [len(p["/y"]) for p in parts] == [1000, 1500]
    np.testing.assert_array_equal(parts[1]["/u"], u2)
    assert [len(p["/u"]) for p in rec.segment_arrays(1200)] == [1500]
    assert rec.segment_arrays(1501) == []


def test_one_missing_sample_is_no_gap_and_is_interpolated(tmp_path):
    path = tmp_path / "hole.mcap"
    y = np.sin(np.arange(100) / 7.0)
    blocks_log(path, {"/y": [(T0, MS, y[:50]), (T0 + 51 * MS, MS, y[51:])], "/u": [(T0, MS, np.cos(np.arange(100.0)))]})
    rec = read_signals(path, ["/u", "/y"])
    assert rec.segments == [(0, 100)] and rec.issues == []
    assert rec.signals["/y"][50] == pytest.approx((y[49] + y[51]) / 2, abs=1e-15)


def test_nan_inf_runs_are_excluded_and_reported(tmp_path):
    path = tmp_path / "nan.mcap"
    y = np.arange(1000.0) ** 0.5
    y[200:205] = np.nan
    y[700] = np.inf
    write_log(path, {"/u": (T0, MS, np.sin(np.arange(1000.0))), "/y": (T0, MS, y)}, {"sample_rate_hz": "1000"})
    rec = read_signals(path, ["/u", "/y"])
    assert rec.segments == [(0, 200), (205, 700), (701, 1000)]
    assert np.isnan(rec.signals["/y"][700])  # inf is no data either
    assert rec.issues == [f"{path}: /y: 5 NaN/inf samples from t=0.2 s to t=0.204 s (excluded)",
                          f"{path}: /y: 1 NaN/inf sample from t=0.7 s to t=0.7 s (excluded)"]


def test_jitter_is_linearly_interpolated(tmp_path):
    """A signal linear in time, sampled with jitter, is reproduced on the grid (linear interpolation is exact on it)."""
    path = tmp_path / "jit.mcap"
    rng = np.random.default_rng(1)
    t = T0 + 5 * MS * np.arange(400) + rng.integers(-MS, MS, 400)
    t[0] = T0
    ramp = lambda tt: 3.0 + 2.5e-9 * (tt - T0)  # noqa: E731
    blocks_log(path, {"/y": [(int(tk), 1, [ramp(tk)]) for tk in t],
                      "/u": [(T0, 5 * MS, np.cos(np.arange(400.0)))]}, {"sample_rate_hz": "200"})
    rec = read_signals(path, ["/u", "/y"])
    assert rec.rate_hz == 200
    grid_t = T0 + 5 * MS * np.arange(rec.signals["/y"].size)
    ok = np.isfinite(rec.signals["/y"])
    assert ok[: 399].all()
    np.testing.assert_allclose(rec.signals["/y"][ok], ramp(grid_t[ok]), rtol=1e-12)


def test_slower_channel_is_upsampled_and_exact_at_its_samples(tmp_path):
    path = tmp_path / "rates.mcap"
    slow = np.random.default_rng(2).standard_normal(250)
    write_log(path, {"/u": (T0, MS, np.sin(np.arange(1000.0))), "/y": (T0, 4 * MS, slow)})
    rec = read_signals(path, ["/u", "/y"], rate_hz=1000)
    np.testing.assert_array_equal(rec.signals["/y"][::4], slow)
    k = np.arange(997)
    np.testing.assert_allclose(rec.signals["/y"][:997], np.interp(k / 4, np.arange(250), slow), rtol=0, atol=1e-15)
    assert rec.segments == [(0, 997)]


def test_rate_explicit_then_metadata_then_input_median(tmp_path):
    path = tmp_path / "r.mcap"
    u = np.random.default_rng(3).standard_normal(1000)
    write_log(path, {"/u": (T0, MS, u), "/y": (T0, MS, np.cumsum(u))}, {"sample_rate_hz": "500"})
    assert read_signals(path, ["/u"]).rate_hz == 500
    np.testing.assert_array_equal(read_signals(path, ["/u"]).signals["/u"], u[::2])
    assert read_signals(path, ["/u"], rate_hz=1000).rate_hz == 1000
    write_log(path, {"/u": (T0, MS, u)})
    assert read_signals(path, ["/u"]).rate_hz == 1000
    write_log(path, {"/u": (T0, MS, u)}, {"sample_rate_hz": "fast"})
    with pytest.raises(FieldLogError, match=r"r\.mcap: metadata sample_rate_hz='fast'"):
        read_signals(path, ["/u"])
    with pytest.raises(FieldLogError, match="far above"):
        read_signals(path, ["/u"], rate_hz=1e6)


def test_rate_without_whole_ns_period_keeps_samples_exact(tmp_path):
    path = tmp_path / "3k.mcap"
    u = np.random.default_rng(4).standard_normal(3000)
    write_log(path, {"/u": (T0, round(1e9 / 3000), u)}, {"sample_rate_hz": "3000"})
    rec = read_signals(path, ["/u"])
    assert rec.rate_hz == 1e9 / 333_333  # the grid period is the nominal one in whole ns
    np.testing.assert_array_equal(rec.signals["/u"], u)


def test_many_nan_runs_are_reported_capped(tmp_path):
    path = tmp_path / "many.mcap"
    y = np.sin(np.arange(1000.0))
    y[::10] = np.nan
    write_log(path, {"/y": (T0, MS, y)})
    rec = read_signals(path, ["/y"])
    assert len(rec.segments) == 100 and all(b - a == 9 for a, b in rec.segments)
    assert len(rec.issues) == 21 and rec.issues[-1] == f"{path}: /y: ... and 80 more NaN/inf runs"


def test_block_fast_path_equals_per_sample_path(tmp_path):
    """The same samples as blocks (placed by slices) and as antid.Sample messages (placed
    from their times) give the same grid, segments and issues."""
    rng = np.random.default_rng(6)
    v = rng.standard_normal(900)
    v[100:104], v[555] = np.nan, -np.inf
    t = T0 + MS * np.concatenate([np.arange(300), np.arange(310, 610), np.arange(700, 1000)])
    blocks = [(int(t[a]), MS, v[a:a + 50]) for a in range(0, 900, 50)]
    blocks_log(tmp_path / "b.mcap", {"/y": blocks}, {"sample_rate_hz": "1000"})
    with open(tmp_path / "s.mcap", "wb") as f:
        w = Writer(f)
        w.start()
        cid = w.register_channel("/y", "json", w.register_schema("antid.Sample", "jsonschema", b"{}"))
        w.add_metadata("antid.test", {"sample_rate_hz": "1000"})
        for tk, x in zip(t.tolist(), v.tolist()):
            w.add_message(cid, log_time=tk, publish_time=tk, data=json.dumps({"value": x}).encode())
        w.finish()
    a, b = read_signals(tmp_path / "b.mcap", ["/y"]), read_signals(tmp_path / "s.mcap", ["/y"])
    np.testing.assert_array_equal(a.signals["/y"], b.signals["/y"])
    assert a.segments == b.segments == [(0, 100), (104, 300), (310, 565), (566, 610), (700, 1000)]
    assert [i.split(": ", 1)[1] for i in a.issues] == [i.split(": ", 1)[1] for i in b.issues] and len(a.issues) == 4
