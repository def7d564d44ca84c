"""inspect_log on ROS 2 logs, undecodable channels, gaps (truth from what was written)."""
from __future__ import annotations

import json
import struct
import zlib

import numpy as np
import pytest
from mcap.opcode import Opcode
from mcap.writer import IndexType, Writer
from mcap_ros2.writer import Writer as Ros2Writer

from fieldlogs import FieldLogError, check_log, inspect_log, read_signals, reader
from fieldlogs.ros2 import JOINT_STATE

T0 = 1_700_000_000_000_000_000


def _same_but_signals(checked, info) -> None:
    """``check_log`` says what ``inspect_log`` says, but for the signals, which it does not decode."""
    assert checked.signals == []
    assert {**checked.to_dict(), "signals": None} == {**info.to_dict(), "signals": None}


def test_inspect_ros2_log(tmp_path):
    path = tmp_path / "ros.mcap"
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        s64 = w.register_msgdef("std_msgs/msg/Float64", "float64 data")
        sjs = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        for k in range(400):
            t = T0 + k * 2_500_000
            w.write_message("/cmd", s64, {"data": float(np.sin(k))}, log_time=t)
            if k % 2 == 0:
                w.write_message("/joint_states", sjs, {
                    "header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": ""},
                    "name": ["az", "el"], "position": [float(k), -float(k)], "velocity": [1.0, float(k % 3)],
                    "effort": []}, log_time=t + 1)
        w.finish()
    info = inspect_log(path)
    assert {c.topic: (c.message_encoding, c.schema_name, c.message_count) for c in info.channels} == {
        "/cmd": ("cdr", "std_msgs/msg/Float64", 400), "/joint_states": ("cdr", "sensor_msgs/msg/JointState", 200)}
    sig = {s.selector: s for s in info.signals}
    assert set(sig) == {"/cmd", "/joint_states:position[az]", "/joint_states:position[el]",
                        "/joint_states:velocity[az]", "/joint_states:velocity[el]"}
    assert sig["/cmd"].rate_hz == 400 and sig["/joint_states:position[el]"].rate_hz == 200
    assert sig["/joint_states:velocity[el]"].samples == 200 and info.issues == []
    assert info.duration_s == pytest.approx(399 * 2.5e-3) and info.has_summary
    _same_but_signals(check_log(path), info)
    rec = read_signals(path, ["/joint_states:velocity[el]", "/joint_states:position[az]"])
    np.testing.assert_array_equal(rec.signals["/joint_states:position[az]"], np.arange(0, 400, 2.0))


def test_inspect_reports_undecodable_channel_and_gaps(tmp_path):
    path = tmp_path / "mixed.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        pb = w.register_schema("foo.Bar", "protobuf", b"\x00")
        sb = w.register_schema("antid.SampleBlock", "jsonschema", b"{}")
        cpb, cy = w.register_channel("/pb", "protobuf", pb), w.register_channel("/y", "json", sb)
        for k, t0 in enumerate([T0, T0 + 100_000_000, T0 + 700_000_000]):  # a 0.5 s hole after 0.2 s
            w.add_message(cy, log_time=t0, publish_time=t0, data=json.dumps(
                {"t0_ns": t0, "period_ns": 1_000_000, "values": [float(k * 100 + i) for i in range(100)]}).encode())
            w.add_message(cpb, log_time=t0, publish_time=t0, data=b"\x08\x01")
        w.finish()
    info = inspect_log(path)
    assert [(c.topic, c.decoded, c.message_count) for c in info.channels] == [("/pb", False, 3), ("/y", True, 3)]
    (y,) = info.signals
    assert (y.selector, y.samples, y.gaps, y.gap_s) == ("/y", 300, 1, pytest.approx(0.501))
    assert any("/pb: not decoded: message encoding 'protobuf'" in i for i in info.issues)
    assert any("/y: gap of 0.501 s" in i for i in info.issues)
    json.dumps(info.to_dict())  # JSON-serialisable as the CLI prints it
    checked = check_log(path)
    assert [i for i in checked.issues if "/pb: not decoded" in i] == checked.issues and checked.issues
    checked.issues = info.issues
    _same_but_signals(checked, info)
    with pytest.raises(FieldLogError, match=r"selector '/pb' names no signal: message encoding 'protobuf'"):
        read_signals(path, ["/y", "/pb"])


def _records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, offset, length) of each record of an MCAP file, from its framing alone."""
    out, pos = [], 8
    while pos < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        out.append((opcode, pos, length))
        pos += 9 + length
    return out


def _chunked_log(path, data_crc: bool = True, indexed: bool = True) -> tuple[int, dict[str, int]]:
    """Three interleaved JSON channels in small zstd chunks; returns the number of chunks and the
    messages written per topic."""
    options = {} if indexed else dict(index_types=IndexType.NONE, repeat_channels=False, repeat_schemas=False,
                                      use_statistics=False, use_summary_offsets=False)
    counts = {"/a": 0, "/b": 0, "/c": 0}
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=4096, enable_data_crcs=data_crc, **options)
        w.start()
        sb = w.register_schema("antid.SampleBlock", "jsonschema", b"{}")
        ids = {topic: w.register_channel(topic, "json", sb) for topic in counts}
        for k in range(300):
            topic = "/a" if k % 2 else ("/b" if k % 4 else "/c")
            t0 = T0 + k * 10_000_000
            w.add_message(ids[topic], log_time=t0, publish_time=t0, data=json.dumps(
                {"t0_ns": t0, "period_ns": 2_000_000 if topic == "/a" else 4_000_000,  # blocks that tile
                 "values": [float(k + i) for i in range(10)]}).encode())
            counts[topic] += 1
        w.finish()
    return sum(op == Opcode.CHUNK for op, _, _ in _records(path.read_bytes())), counts


@pytest.mark.parametrize("data_crc,indexed", [(True, True), (False, True), (True, False)])
def test_check_decompresses_only_what_the_crc_and_index_cannot_vouch_for(tmp_path, monkeypatch, data_crc, indexed):
    """With a data-section CRC and message indexes, the check decompresses the chunks holding some
    channel's first or last message (here the first and the last chunk); without either, every chunk.
    It says what inspect says either way."""
    path = tmp_path / "log.mcap"
    n_chunks, counts = _chunked_log(path, data_crc, indexed)
    assert n_chunks >= 10
    calls = []
    real = reader._decompress
    monkeypatch.setattr(reader, "_decompress", lambda *a: calls.append(a) or real(*a))
    checked = check_log(path)
    assert len(calls) == (2 if data_crc and indexed else n_chunks)
    info = inspect_log(path)
    assert {c.topic: c.message_count for c in info.channels} == counts
    _same_but_signals(checked, info)


def test_check_refuses_bytes_changed_in_a_chunk_it_leaves_compressed(tmp_path):
    path = tmp_path / "log.mcap"
    _chunked_log(path)
    data = bytearray(path.read_bytes())
    _, offset, length = [r for r in _records(data) if r[0] == Opcode.CHUNK][10]
    data[offset + length // 2] ^= 0x40
    path.write_bytes(data)
    with pytest.raises(FieldLogError, match="crc validation failed in DataEnd"):
        check_log(path)


def test_check_leaves_a_chunk_that_lies_consistently_to_the_full_read(tmp_path):
    """A middle chunk whose own CRC is wrong, in a file whose data-section CRC vouches for its bytes
    as written: only decompressing finds it, which the log's full read does (the service's
    description of an upload: its error then refuses identifications)."""
    path = tmp_path / "log.mcap"
    _chunked_log(path)
    data = bytearray(path.read_bytes())
    _, offset, _ = [r for r in _records(data) if r[0] == Opcode.CHUNK][10]
    data[offset + 9 + 24] ^= 0x01    # the chunk's uncompressed_crc
    _, end, _ = next(r for r in _records(data) if r[0] == Opcode.DATA_END)
    struct.pack_into("<I", data, end + 9, zlib.crc32(data[:end]))
    path.write_bytes(data)
    assert check_log(path).duration_s == pytest.approx(2.98 + 9 * 4e-3)   # /b at k = 298
    with pytest.raises(FieldLogError, match=r"corrupt chunk \(size or CRC mismatch\)"):
        inspect_log(path)
