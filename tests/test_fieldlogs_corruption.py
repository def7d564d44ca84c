"""Bad files: only FieldLogError escapes, with one line naming the file; nothing silently wrong."""
from __future__ import annotations

import io

import numpy as np
import pytest
from mcap.writer import CompressionType, IndexType, Writer

from fieldlogs import FieldLogError, inspect_log, read_metadata, read_signals, write_log

T0 = 1_600_000_000_000_000_000
U = np.sin(np.arange(600) * 0.37)
Y = np.cos(np.arange(600) * 0.11)
META = {"sample_rate_hz": "1000", "input": "/u", "output": "/y"}


@pytest.fixture(scope="module")
def valid_files(tmp_path_factory) -> dict[str, bytes]:
    d = tmp_path_factory.mktemp("valid")
    out = {}
    for compression, summary in (("zstd", True), ("lz4", False), ("none", True)):
        p = d / f"{compression}{summary}.mcap"
        write_log(p, {"/u": (T0, 1_000_000, U), "/y": (T0, 1_000_000, Y)}, META, compression=compression,
                  block=50, summary=summary)
        out[p.name] = p.read_bytes()
    # A foreign writer's file: per-sample messages, no chunking, no summary.
    buf = io.BytesIO()
    w = Writer(buf, compression=CompressionType.NONE, use_chunking=False, index_types=IndexType.NONE,
               repeat_channels=False, repeat_schemas=False, use_statistics=False, use_summary_offsets=False)
    w.start()
    s = w.register_schema("antid.Sample", "jsonschema", b"{}")
    cu, cy = w.register_channel("/u", "json", s), w.register_channel("/y", "json", s)
    w.add_metadata("antid.test", META)
    for k in range(200):
        t = T0 + k * 1_000_000
        w.add_message(cu, log_time=t, publish_time=t, data=b'{"value": %r}' % float(U[k]))
        w.add_message(cy, log_time=t, publish_time=t, data=b'{"value": %r}' % float(Y[k]))
    w.finish()
    out["foreign.mcap"] = buf.getvalue()
    return out


def outcome(path, crc: bool = True) -> str:
    """'ok' or 'error'; fails the test on any exception but a one-line FieldLogError.

    With ``crc`` (files written by write_log, which has mcap write chunk and data-section
    CRCs) a read that succeeds must give the samples written.
    """
    try:
        rec = read_signals(path, ["/u", "/y"])
        inspect_log(path)
    except FieldLogError as exc:
        msg = str(exc)
        assert "\n" not in msg and str(path) in msg, msg
        return "error"
    if not crc:
        return "ok"  # an unchunked file without data CRC cannot tell a changed digit
    n = rec.signals["/u"].size
    np.testing.assert_array_equal(rec.signals["/u"], U[:n])
    np.testing.assert_array_equal(rec.signals["/y"], Y[:n])
    return "ok"


def sweep_offsets(size: int, count: int) -> list[int]:
    return sorted(set(np.linspace(0, size - 1, count).astype(int).tolist()))


@pytest.mark.parametrize("name", ["zstdTrue.mcap", "lz4False.mcap", "noneTrue.mcap", "foreign.mcap"])
def test_truncated_and_flipped_bytes_only_raise_field_log_error(tmp_path, valid_files, name):
    data = valid_files[name]
    path = tmp_path / name
    path.write_bytes(data)
    assert outcome(path) == "ok"
    for cut in sweep_offsets(len(data), 40):
        path.write_bytes(data[:cut])
        assert outcome(path) == "error", cut
    results = []
    for k, pos in enumerate(sweep_offsets(len(data), 120)):
        damaged = bytearray(data)
        damaged[pos] ^= (0xFF, 0x01, 0x80)[k % 3]
        path.write_bytes(bytes(damaged))
        results.append(outcome(path, crc=name != "foreign.mcap"))
    assert "error" in results


def test_empty_nonmcap_and_magic_only(tmp_path):
    cases = {"empty.mcap": b"", "text.mcap": b"time,u,y\n0,1,2\n", "magic.mcap": b"\x89MCAP0\r\n",
             "two_magics.mcap": b"\x89MCAP0\r\n\x89MCAP0\r\n"}
    expect = {"empty.mcap": "empty file", "text.mcap": "not an MCAP file", "magic.mcap": "truncated",
              "two_magics.mcap": "corrupt or truncated"}
    for name, data in cases.items():
        p = tmp_path / name
        p.write_bytes(data)
        for call in (lambda: read_signals(p, ["/u"]), lambda: inspect_log(p), lambda: read_metadata(p)):
            with pytest.raises(FieldLogError, match=expect[name]) as e:
                call()
            assert str(p) in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(FieldLogError, match="cannot open"):
        inspect_log(tmp_path / "missing.mcap")
    with pytest.raises(FieldLogError, match="cannot open"):
        inspect_log(tmp_path)


def test_garbage_tail_is_rejected_naming_the_offset(tmp_path, valid_files):
    data = valid_files["zstdTrue.mcap"]
    p = tmp_path / "tail.mcap"
    p.write_bytes(data + b"garbage!")
    end_magic = rf"\(end magic at byte offset {len(data) - 8}\)"
    with pytest.raises(FieldLogError, match=rf"8 bytes after the end of the MCAP data {end_magic}"):
        read_signals(p, ["/u"])
    p.write_bytes(data + data)  # two files glued: the first footer is not the end
    with pytest.raises(FieldLogError,
                       match=rf"{len(data)} bytes after the end of the MCAP data at byte offset {len(data)}"):
        inspect_log(p)
