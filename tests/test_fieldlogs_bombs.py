"""Compression bombs: chunks that lie about their size, zeros, an lz4 chunk, a JSON bomb.

Each attack (built in ``_bombs``) is refused with one line naming the file, the chunk's byte
offset and the sizes, through ``read_signals``, ``inspect_log`` and ``antid inspect`` (exit 2),
and the peak memory of the CLI run stays bounded (measured in a fresh interpreter; the bound
is said at ``test_cli_refuses_with_bounded_memory``). Before the limits, the same files took
4-8 GB and up to minutes: bench figures in the commit that added them.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import lz4.frame
import numpy as np
import pytest
import zstandard
from _bombs import ATTACKS, TOPIC, block_message, chunk, json_bomb, write_bomb, zstd_zeros

from fieldlogs import DecodeLimits, FieldLogError, check_log, inspect_log, read_signals, write_log
from fieldlogs.reader import MAX_CHUNK_BYTES, MIN_DECODE_BUDGET

REPO = Path(__file__).resolve().parents[1]
# What each attack is refused for; the single-chunk ones name the chunk at this offset:
# magic + header + schema + channel records.
WHY = {"zstd-lie": "decompresses to more than the 1024 bytes it declares",
       "zstd-lie-frame": "does not decompress to the 1024 bytes it and its zstd frame declare",
       "zstd-lie-nosize": "decompresses to more than the 1024 bytes it declares",
       "zstd-zeros": f"declares 4294967296 bytes uncompressed, above the limit of {MAX_CHUNK_BYTES} bytes a chunk",
       "lz4-lie": "decompresses to more than the 1024 bytes it declares",
       "lz4-zeros": f"declares 2147483648 bytes uncompressed, above the limit of {MAX_CHUNK_BYTES} bytes a chunk",
       "json-1mib-chunks": f"above the log's budget of {MIN_DECODE_BUDGET}",
       "json-big-chunks": f"above the log's budget of {MIN_DECODE_BUDGET}"}
FIRST_CHUNK = 121


@pytest.fixture(scope="module")
def bombs(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("bombs")
    return {name: make(d / f"{name}.mcap") for name, make in ATTACKS.items()}


def _check_message(text: str, path: Path, name: str) -> None:
    assert "\n" not in text and text.startswith(f"{path}: "), text
    assert WHY[name] in text, text
    if not name.startswith("json-1mib"):
        assert f"chunk at byte offset {FIRST_CHUNK}" in text, text


@pytest.mark.parametrize("name", sorted(ATTACKS))
def test_reader_refuses(bombs, name):
    path = bombs[name]
    for read in (lambda: inspect_log(path), lambda: read_signals(path, [TOPIC]), lambda: check_log(path)):
        with pytest.raises(FieldLogError) as exc:
            read()
        _check_message(str(exc.value), path, name)


@pytest.mark.parametrize("name", sorted(ATTACKS))
def test_check_refuses_bombs_in_an_indexed_file(tmp_path, name):
    """``check_log`` leaves compressed the chunks a data-section CRC and a message index vouch for,
    except where the compressed frame does not bear out the chunk's size: every attack still is."""
    path = ATTACKS[name](tmp_path / f"{name}.mcap", True)
    with pytest.raises(FieldLogError) as exc:
        check_log(path)
    assert WHY[name] in str(exc.value)


_CHILD = """
import json, sys
def hwm_kib():  # VmHWM, not ru_maxrss: that one keeps the parent's peak across fork + exec
    return next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM"))
import io, contextlib
from antid_cli import main
import fieldlogs.inspect  # what inspect imports, before the baseline
rss0 = hwm_kib()
err = io.StringIO()
with contextlib.redirect_stderr(err):
    status = main(["inspect", sys.argv[1]])
print(json.dumps({"status": status, "stderr": err.getvalue(), "growth_kib": hwm_kib() - rss0}))
"""


@pytest.mark.parametrize("name", sorted(ATTACKS))
def test_cli_refuses_with_bounded_memory(bombs, name):
    """``antid inspect`` exits 2 with one line, its peak RSS growing by less than the budget's worth
    of samples (MIN_DECODE_BUDGET of JSON zeros: 2 bytes each, 8 as float64, so 4x) plus 3x the
    file (its bytes as read, the chunk's data, a copy) plus 32 MiB of allocator slack: 97-121 MiB
    for these files, where the same attacks took 4-8 GB before the limits."""
    path = bombs[name]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", _CHILD, str(path)], capture_output=True, text=True, env=env,
                         cwd=REPO, timeout=120, check=True).stdout
    result = json.loads(out.splitlines()[-1])
    assert result["status"] == 2
    lines = result["stderr"].splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    _check_message(lines[0][len("error: "):], path, name)
    bound = 4 * MIN_DECODE_BUDGET + 3 * path.stat().st_size + 32 * 2**20
    assert result["growth_kib"] * 1024 < bound, (result["growth_kib"] / 1024, bound / 2**20)


def test_zero_records_are_corrupt(tmp_path):
    # 1.1 MiB of zeros, declared as such: within every limit, and 131 072 whole 9-byte records of
    # the reserved opcode 0, which read as nothing rather than as the damage they are
    path = write_bomb(tmp_path / "zeros.mcap", [chunk("zstd", zstd_zeros(9 * 2**17), 9 * 2**17)])
    with pytest.raises(FieldLogError, match="reserved opcode 0x00"):
        inspect_log(path)


def test_limits_are_configurable(tmp_path, monkeypatch):
    path = tmp_path / "log.mcap"
    t0 = 1_700_000_000_000_000_000
    write_log(path, {"/az/encoder": (t0, 5_000_000, np.sin(np.arange(4000.0)))}, compression="lz4")
    assert read_signals(path, ["/az/encoder"]).signals["/az/encoder"].size == 4000
    with pytest.raises(FieldLogError, match=r"above the limit of 1000 bytes a chunk \(ANTID_MAX_CHUNK_BYTES\)$"):
        read_signals(path, ["/az/encoder"], limits=DecodeLimits(max_chunk_bytes=1000))
    monkeypatch.setenv("ANTID_MAX_CHUNK_BYTES", "1K")
    with pytest.raises(FieldLogError, match="above the limit of 1024 bytes a chunk"):
        inspect_log(path)
    monkeypatch.setenv("ANTID_MAX_CHUNK_BYTES", "lots")
    with pytest.raises(FieldLogError, match="ANTID_MAX_CHUNK_BYTES='lots': not a size"):
        inspect_log(path)
    monkeypatch.delenv("ANTID_MAX_CHUNK_BYTES")
    size = path.stat().st_size
    with pytest.raises(FieldLogError, match=f"above the log's budget of {size} "):
        inspect_log(path, limits=DecodeLimits(max_ratio=1.0, min_budget=1))
    monkeypatch.setenv("ANTID_MAX_DECODE_RATIO", "0")
    with pytest.raises(FieldLogError, match="ANTID_MAX_DECODE_RATIO='0': not a number > 0"):
        inspect_log(path)


def test_a_larger_budget_reads_what_the_default_refuses(tmp_path):
    # 17 honest 1 MiB chunks of JSON: past the 16 MiB a small file gets, fine with 32 MiB (checked
    # without decoding their messages); a larger budget reads what a smaller one refuses, decoded,
    # on 3 such chunks
    path = json_bomb(tmp_path / "zeros.mcap", 2**20, 17)
    with pytest.raises(FieldLogError, match="budget"):
        check_log(path)
    assert check_log(path, limits=DecodeLimits(min_budget=32 * 2**20)).channels[0].message_count == 17
    small = json_bomb(tmp_path / "three.mcap", 2**20, 3)
    with pytest.raises(FieldLogError, match="budget"):
        inspect_log(small, limits=DecodeLimits(min_budget=2 * 2**20))
    info = inspect_log(small, limits=DecodeLimits(min_budget=4 * 2**20))
    assert info.signals[0].samples == 3 * (2**20 // 2)


def test_honest_lz4_and_multiframe_zstd_chunks_still_read(tmp_path):
    # a chunk of two zstd frames (a streaming compressor's flushes) is one chunk's data
    records = block_message(1000) + block_message(1000, t0_ns=10**9)
    half = len(records) // 2
    frames = zstandard.ZstdCompressor().compress(records[:half]) + zstandard.ZstdCompressor().compress(records[half:])
    path = write_bomb(tmp_path / "frames.mcap", [chunk("zstd", frames, len(records))])
    assert inspect_log(path).signals[0].samples == 2000
    path = write_bomb(tmp_path / "lz4.mcap", [chunk("lz4", lz4.frame.compress(records), len(records))])
    assert inspect_log(path).signals[0].samples == 2000


@pytest.mark.parametrize("name", ["zstd-lie", "zstd-zeros", "json-1mib-chunks", "json-big-chunks"])
def test_service_refuses_a_bomb_upload(api, bombs, name):
    # the upload route checks with check_log, so it inherits the limits: 422, one line, nothing stored
    before = api.get("/v1/logs").json()
    r = api.post("/v1/logs", content=bombs[name].read_bytes(), headers={"Content-Type": "application/octet-stream"})
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert "\n" not in detail and detail.startswith("upload: ") and WHY[name] in detail, detail
    assert api.get("/v1/logs").json() == before
