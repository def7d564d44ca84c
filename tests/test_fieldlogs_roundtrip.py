"""write_log -> reader round trip, property-based (values, block lengths, rates, compression)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from mcap.reader import make_reader

from fieldlogs import inspect_log, read_metadata, read_signals, write_log
from fieldlogs.reader import scan_log
from fieldlogs.selectors import parse_selector

values = arrays(np.float64, st.integers(3, 300), elements=st.floats(allow_nan=True, allow_infinity=True, width=64))
channel = st.tuples(st.integers(0, 2**62), st.integers(1, 10**9), values)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(channels=st.dictionaries(st.sampled_from(["/a", "/b/c", "/az/encoder"]), channel, min_size=1, max_size=3),
       compression=st.sampled_from(["zstd", "lz4", "none"]), block=st.integers(1, 64), summary=st.booleans(),
       meta=st.dictionaries(st.text(min_size=1, max_size=8), st.text(max_size=8), max_size=3))
def test_write_read_round_trip(tmp_path, channels, compression, block, summary, meta):
    path = tmp_path / "rt.mcap"
    write_log(path, channels, meta, compression=compression, block=block, summary=summary)
    scan = scan_log(path, [parse_selector(t) for t in channels])
    assert scan.has_summary is summary and scan.compressions == {compression}
    for topic, (t0, period, v) in channels.items():
        np.testing.assert_array_equal(scan.series[topic].t_ns, t0 + period * np.arange(v.size, dtype=np.int64))
        np.testing.assert_array_equal(scan.series[topic].values, v)  # NaN == NaN here; inf and -0.0 kept
        channel = next(c for c in scan.channels.values() if c.topic == topic)
        assert channel.message_count == -(-v.size // block)
    assert read_metadata(path) == meta
    info = inspect_log(path)
    assert {s.selector: (s.samples, s.nonfinite) for s in info.signals} == \
        {t: (v.size, int(np.count_nonzero(~np.isfinite(v)))) for t, (_, _, v) in channels.items()}


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(v=arrays(np.float64, st.integers(3, 400), elements=st.floats(-1e300, 1e300, width=64)),
       period=st.integers(1000, 10**8), block=st.integers(1, 100))
def test_read_signals_on_grid_is_exact(tmp_path, v, period, block):
    assume(v.min() != v.max())  # a constant signal is an error (test_fieldlogs_reader)
    path = tmp_path / "g.mcap"
    write_log(path, {"/u": (10**18, period, v)}, block=block)
    rec = read_signals(path, ["/u"])
    assert rec.rate_hz == 1e9 / period and rec.t0_ns == 10**18
    np.testing.assert_array_equal(rec.signals["/u"], v)
    assert rec.segments == [(0, v.size)]


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
@pytest.mark.parametrize("summary", [True, False])
def test_written_logs_read_by_mcap_itself(tmp_path, compression, summary):
    """An independent reader (mcap's own, + json) sees the blocks, metadata and summary written."""
    path = tmp_path / "w.mcap"
    v = np.random.default_rng(5).standard_normal(250)
    write_log(path, {"/u": (7, 3, v)}, {"k": "v"}, compression=compression, block=100, summary=summary)
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert (reader.get_summary() is not None) is summary
        blocks = [json.loads(m.data) for _, _, m in reader.iter_messages()]
        assert [m.metadata for m in reader.iter_metadata() if m.name == "antid.test"] == [{"k": "v"}]
    assert [(b["t0_ns"], b["period_ns"], len(b["values"])) for b in blocks] == [(7, 3, 100), (307, 3, 100),
                                                                                (607, 3, 50)]
    np.testing.assert_array_equal(np.concatenate([b["values"] for b in blocks]), v)
