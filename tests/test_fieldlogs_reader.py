"""fieldlogs reader on logs written with the mcap / mcap-ros2 writers directly, every variant."""
from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.writer import CompressionType, IndexType, Writer
from mcap_ros2.writer import Writer as Ros2Writer

from fieldlogs import FieldLogError, read_metadata, read_signals
from fieldlogs.reader import scan_log
from fieldlogs.ros2 import JOINT_STATE
from fieldlogs.selectors import parse_selector

T0 = 1_700_000_000_000_000_000
NO_SUMMARY = dict(index_types=IndexType.NONE, repeat_channels=False, repeat_schemas=False,
                  use_statistics=False, use_summary_offsets=False)
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


def mcap_writer(f, compression="zstd", summary=True, **kw) -> Writer:
    w = Writer(f, compression=COMPRESSIONS[compression], chunk_size=4096, **({} if summary else NO_SUMMARY), **kw)
    w.start()
    return w


def write_json_log(path, compression="zstd", summary=True, chunking=True, metadata=None, seed=0):
    """Two SampleBlock channels (1 kHz, 250 Hz, uneven block lengths) and one jittered
    per-sample antid.Sample channel; returns the truth: selector -> (t_ns, values)."""
    rng = np.random.default_rng(seed)
    truth = {"/fast": (T0 + 1_000_000 * np.arange(1000), rng.standard_normal(1000)),
             "/slow": (T0 + 4_000_000 * np.arange(250), rng.standard_normal(250))}
    t_jit = T0 + 2_000_000 * np.arange(500) + rng.integers(-300_000, 300_000, 500)
    truth["/jitter"] = (t_jit, rng.standard_normal(500))
    messages = []  # (log_time, channel key, payload)
    for topic, period in (("/fast", 1_000_000), ("/slow", 4_000_000)):
        t, v = truth[topic]
        edges = np.unique(np.concatenate(([0, v.size], rng.integers(1, v.size, 40))))
        for a, b in zip(edges[:-1], edges[1:]):
            messages.append((int(t[a]), topic, {"t0_ns": int(t[a]), "period_ns": period, "values": v[a:b].tolist()}))
    messages += [(int(t), "/jitter", {"value": float(x)}) for t, x in zip(*truth["/jitter"])]
    messages.sort(key=lambda m: m[0])
    with open(path, "wb") as f:
        w = mcap_writer(f, compression, summary, use_chunking=chunking)
        block = w.register_schema("antid.SampleBlock", "jsonschema", b"{}")
        sample = w.register_schema("antid.Sample", "jsonschema", b"{}")
        other = w.register_schema("other.Status", "jsonschema", b"{}")
        ids = {"/fast": w.register_channel("/fast", "json", block), "/slow": w.register_channel("/slow", "json", block),
               "/jitter": w.register_channel("/jitter", "json", sample),
               "/status": w.register_channel("/status", "json", other)}
        if metadata is not None:
            w.add_metadata("antid.test", metadata)
        w.add_metadata("other", {"x": "y"})
        for k, (t, topic, payload) in enumerate(messages):
            w.add_message(ids[topic], log_time=t, publish_time=t, data=json.dumps(payload).encode())
            if k % 50 == 0:  # a chatty channel nobody selects
                w.add_message(ids["/status"], log_time=t, publish_time=t, data=b'{"text": "ok", "level": 1}')
        w.finish()
    return truth


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
@pytest.mark.parametrize("summary", [True, False])
def test_json_variants_exact(tmp_path, compression, summary):
    path = tmp_path / "log.mcap"
    truth = write_json_log(path, compression, summary)
    scan = scan_log(path, [parse_selector(s) for s in truth])
    assert scan.has_summary is summary
    assert scan.compressions == {compression}
    for sel, (t, v) in truth.items():
        np.testing.assert_array_equal(scan.series[sel].t_ns, t)
        np.testing.assert_array_equal(scan.series[sel].values, v)
    assert "/status" not in scan.series  # only the selected channels are decoded


def test_unchunked_messages(tmp_path):
    path = tmp_path / "log.mcap"
    truth = write_json_log(path, "none", summary=False, chunking=False)
    scan = scan_log(path, [parse_selector("/fast"), parse_selector("/jitter")])
    for sel in ("/fast", "/jitter"):
        np.testing.assert_array_equal(scan.series[sel].values, truth[sel][1])
        np.testing.assert_array_equal(scan.series[sel].t_ns, truth[sel][0])


def test_other_topics_payload_is_not_parsed(tmp_path):
    """An undecodable payload on an unselected channel does not matter."""
    path = tmp_path / "log.mcap"
    with open(path, "wb") as f:
        w = mcap_writer(f)
        s = w.register_schema("antid.SampleBlock", "jsonschema", b"{}")
        good, bad = w.register_channel("/good", "json", s), w.register_channel("/bad", "json", s)
        for k in range(10):
            t = T0 + k * 10_000_000
            block = {"t0_ns": t, "period_ns": 1_000_000, "values": [float(k + i) for i in range(10)]}
            w.add_message(good, log_time=t, publish_time=t, data=json.dumps(block).encode())
            w.add_message(bad, log_time=t, publish_time=t, data=b"\xff not json")
        w.finish()
    rec = read_signals(path, ["/good"], rate_hz=1000)
    np.testing.assert_array_equal(rec.signals["/good"], [k + i for k in range(10) for i in range(10)])
    with pytest.raises(FieldLogError, match=r"/bad.*log_time"):
        read_signals(path, ["/bad"])


def test_metadata(tmp_path):
    meta = {"antenna": "DSS-26", "axis": "azimuth", "input": "/fast", "output": "/slow", "sample_rate_hz": "1000"}
    for summary in (True, False):
        path = tmp_path / f"log{summary}.mcap"
        write_json_log(path, summary=summary, metadata=meta)
        assert read_metadata(path) == meta
    write_json_log(tmp_path / "none.mcap")
    assert read_metadata(tmp_path / "none.mcap") == {}


def test_metadata_through_the_summary_index_or_one_pass(tmp_path):
    # a log whose summary indexes its metadata is read there (footer, summary, one record): a
    # byte flipped in a chunk does not stop read_metadata (nor did the one-pass read, which
    # decompresses no chunk), and read_signals, which checks every chunk, refuses the file; a
    # summary without a metadata index (its writer left it out) falls back to the full pass
    from mcap.writer import IndexType
    meta = {"antenna": "DSS-26", "input": "/fast", "output": "/slow"}
    path = tmp_path / "indexed.mcap"
    write_json_log(path, metadata=meta)
    data = bytearray(path.read_bytes())
    data[len(data) // 3] ^= 0xFF
    path.write_bytes(bytes(data))
    assert read_metadata(path) == meta
    with pytest.raises(FieldLogError):
        read_signals(path, ["/fast"])
    path = tmp_path / "unindexed.mcap"
    with open(path, "wb") as f:
        w = mcap_writer(f, index_types=IndexType.CHUNK | IndexType.MESSAGE)
        w.add_metadata("antid.test", meta)
        w.finish()
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        assert not make_reader(f).get_summary().metadata_indexes
    assert read_metadata(path) == meta


def write_ros2_log(path, compression="zstd"):
    """Float64 at 500 Hz (time = log_time) and JointState at 200 Hz whose header.stamp is
    not its log_time and whose joint order flips halfway."""
    rng = np.random.default_rng(3)
    f64 = rng.standard_normal(500)
    az_pos, az_vel, el_pos = rng.standard_normal((3, 200))
    stamps = T0 + 5_000_000 * np.arange(200) + 123
    with open(path, "wb") as f:
        w = Ros2Writer(f, chunk_size=2048, compression=COMPRESSIONS[compression])
        s64 = w.register_msgdef("std_msgs/msg/Float64", "float64 data")
        sjs = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        for k in range(1000):  # 1 ms ticks
            if k % 2 == 0:
                w.write_message("/cmd", s64, {"data": float(f64[k // 2])}, log_time=T0 + 1_000_000 * k)
            if k % 5 == 0:
                j = k // 5
                st = int(stamps[j])
                names, pos, vel = ["azimuth", "elevation"], [az_pos[j], el_pos[j]], [az_vel[j], 0.0]
                if j >= 100:
                    names, pos, vel = names[::-1], pos[::-1], vel[::-1]
                w.write_message("/joint_states", sjs, {
                    "header": {"stamp": {"sec": st // 10**9, "nanosec": st % 10**9}, "frame_id": "base"},
                    "name": names, "position": pos, "velocity": vel, "effort": []}, log_time=st + 777_000)
        w.finish()
    t64 = T0 + 2_000_000 * np.arange(500)
    return {"/cmd": (t64, f64), "/joint_states:position[azimuth]": (stamps, az_pos),
            "/joint_states:velocity[azimuth]": (stamps, az_vel), "/joint_states:position[elevation]": (stamps, el_pos),
            "/joint_states:position": (stamps, np.where(np.arange(200) >= 100, el_pos, az_pos))}


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_ros2_float64_and_joint_state_exact(tmp_path, compression):
    path = tmp_path / "ros.mcap"
    truth = write_ros2_log(path, compression)
    scan = scan_log(path, [parse_selector(s) for s in truth])
    for sel, (t, v) in truth.items():
        np.testing.assert_array_equal(scan.series[sel].t_ns, t, err_msg=sel)
        np.testing.assert_array_equal(scan.series[sel].values, v, err_msg=sel)


def test_ros2_bad_selectors_name_file_topic_and_signals(tmp_path):
    path = tmp_path / "ros.mcap"
    write_ros2_log(path)
    with pytest.raises(FieldLogError) as e:
        read_signals(path, ["/joint_states:position[roll]", "/cmd"])
    msg = str(e.value)
    assert "ros.mcap" in msg and "/joint_states:position[roll]" in msg and "/joint_states:velocity[azimuth]" in msg
    with pytest.raises(FieldLogError, match=r"ros\.mcap.*'/joint_states'.*give a field|ros\.mcap.*'/joint_states'"):
        read_signals(path, ["/joint_states", "/cmd"])
    with pytest.raises(FieldLogError, match=r"ros\.mcap.*'/nope'.*no topic /nope.*/cmd \(std_msgs/msg/Float64\)"):
        read_signals(path, ["/cmd", "/nope"])


def test_unknown_selector_lists_topics(tmp_path):
    path = tmp_path / "log.mcap"
    write_json_log(path)
    with pytest.raises(FieldLogError) as e:
        read_signals(path, ["/fast", "/az/encoder"])
    msg = str(e.value)
    assert "\n" not in msg
    assert str(path) in msg and "/az/encoder" in msg and "/slow (antid.SampleBlock)" in msg and "/jitter" in msg
    with pytest.raises(FieldLogError, match="carries one number per sample"):
        read_signals(path, ["/fast:position"])
    with pytest.raises(FieldLogError, match="bad selector"):
        read_signals(path, [""])


def test_constant_and_too_short_signals(tmp_path):
    path = tmp_path / "log.mcap"
    with open(path, "wb") as f:
        w = mcap_writer(f)
        s = w.register_schema("antid.SampleBlock", "jsonschema", b"{}")
        ids = [w.register_channel(t, "json", s) for t in ("/flat", "/short", "/ok")]
        for cid, values in zip(ids, ([2.5] * 100, [1.0, 2.0], list(np.sin(np.arange(100.0))))):
            w.add_message(cid, log_time=T0, publish_time=T0,
                          data=json.dumps({"t0_ns": T0, "period_ns": 1_000_000, "values": values}).encode())
        w.finish()
    with pytest.raises(FieldLogError, match=r"log\.mcap: /flat: constant signal .*2\.5.*t_ns=1700000000000000000"):
        read_signals(path, ["/ok", "/flat"])
    with pytest.raises(FieldLogError, match=r"log\.mcap: /short: too few samples \(2"):
        read_signals(path, ["/ok", "/short"])


def test_nan_and_null_values_are_read_as_nan(tmp_path):
    path = tmp_path / "log.mcap"
    with open(path, "wb") as f:
        w = mcap_writer(f)
        s = w.register_schema("antid.SampleBlock", "jsonschema", b"{}")
        cid = w.register_channel("/y", "json", s)
        w.add_message(cid, log_time=T0, publish_time=T0,
                      data=b'{"t0_ns": %d, "period_ns": 1000000, "values": [1.0, NaN, Infinity, null, 5.0]}' % T0)
        w.finish()
    v = scan_log(path, [parse_selector("/y")]).series["/y"].values
    assert v[0] == 1.0 and np.isnan(v[1]) and v[2] == np.inf and np.isnan(v[3]) and v[4] == 5.0
