"""Hostile MCAP files for the reader's decoding limits (tests/test_fieldlogs_bombs.py).

Each is built from raw records, so it says whatever its author wants: a chunk's declared
``uncompressed_size`` need not be what its data decompress to. Compressed data of any size
cost nothing to make: zeros are written as zstd RLE blocks (4 bytes per 128 KiB; 4 GiB of
zeros is a 128 KB frame, the issue's "122 KB zstd chunk") or streamed through lz4 1 MiB at a time.
"""
from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable
from pathlib import Path

import lz4.frame
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, MessageIndex, Schema

MAGIC = b"\x89MCAP0\r\n"
TOPIC = "/az/encoder"
_SCHEMA = Schema(id=1, name="antid.SampleBlock", encoding="jsonschema", data=b"{}")
_CHANNEL = Channel(id=1, topic=TOPIC, message_encoding="json", metadata={}, schema_id=1)
_ZSTD_BLOCK = 128 * 1024


def zstd_zeros(size: int, content_size: bool | int = True) -> bytes:
    """A zstd frame of ``size`` zero bytes in RLE blocks, declaring ``size`` in its header (``True``),
    no size (``False``) or the size given."""
    out = bytearray(struct.pack("<I", 0xFD2FB528))
    out += bytes([0x00 if content_size is False else 0xC0, 0x38])  # 8-byte content size or none; window 128 KiB
    if content_size is not False:
        out += struct.pack("<Q", size if content_size is True else content_size)
    full, rest = divmod(size, _ZSTD_BLOCK)
    sizes = [_ZSTD_BLOCK] * full + ([rest] if rest else [])
    for i, n in enumerate(sizes):
        out += struct.pack("<I", n << 3 | 1 << 1 | (i == len(sizes) - 1))[:3] + b"\0"  # RLE block of byte 0
    return bytes(out)


def lz4_zeros(size: int) -> bytes:
    """An lz4 frame of ``size`` zero bytes (about 4 KB per MiB)."""
    c = lz4.frame.LZ4FrameCompressor(block_size=lz4.frame.BLOCKSIZE_MAX4MB)
    piece = b"\0" * 2**20
    full, rest = divmod(size, len(piece))
    return b"".join([c.begin(), *(c.compress(piece) for _ in range(full)), c.compress(b"\0" * rest), c.flush()])


def block_message(n_values: int, t0_ns: int = 0) -> bytes:
    """One ``antid.SampleBlock`` message record of ``n_values`` zeros: 2 bytes of JSON per sample."""
    data = b'{"t0_ns":%d,"period_ns":1000000,"values":[' % t0_ns + b"0," * (n_values - 1) + b"0]}"
    b = RecordBuilder()
    Message(channel_id=1, log_time=t0_ns, data=data, publish_time=t0_ns, sequence=0).write(b)
    return b.end()


def chunk(compression: str, data: bytes, declared: int) -> Chunk:
    """A chunk record whose data ``data`` claim to decompress to ``declared`` bytes (no CRC)."""
    return Chunk(compression=compression, data=data, message_start_time=0, message_end_time=0,
                 uncompressed_crc=0, uncompressed_size=declared)


def write_bomb(path: str | Path, chunks: Iterable[Chunk], index: bool = False) -> Path:
    """An MCAP file without summary: header, the schema and channel of TOPIC, ``chunks``, footer.
    With ``index``, each chunk is followed by a message index (one message at log time 0), the data
    section carries its CRC, as an indexing writer's file does, and an honest chunk comes before
    and after ``chunks``: a reader that decompresses only a channel's first and last chunks by the
    index must still see through these."""
    b = RecordBuilder()
    Header(profile="", library="bomb").write(b)
    _SCHEMA.write(b)
    _CHANNEL.write(b)
    if index:
        honest = block_message(10)
        honest = chunk("zstd", zstandard.ZstdCompressor().compress(honest), len(honest))
        chunks = [honest, *chunks, honest]
    for c in chunks:
        c.write(b)
        if index:
            MessageIndex(channel_id=1, records=[(0, 0)]).write(b)
    data = MAGIC + b.end()
    b = RecordBuilder()
    DataEnd(data_section_crc=zlib.crc32(data) if index else 0).write(b)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(b)
    path = Path(path)
    path.write_bytes(data + b.end() + MAGIC)
    return path


def json_bomb(path: str | Path, chunk_bytes: int, n_chunks: int, index: bool = False) -> Path:
    """zstd chunks, each one ``antid.SampleBlock`` message of zeros of about ``chunk_bytes``, honestly declared."""
    records = block_message(chunk_bytes // 2)
    data = zstandard.ZstdCompressor(level=19).compress(records)
    return write_bomb(path, [chunk("zstd", data, len(records)) for _ in range(n_chunks)], index)


# each maker takes the path, and whether the file is indexed (write_bomb)
ATTACKS = {
    # a chunk declaring 1 KiB whose zstd frame (declaring 4 GiB itself) holds 4 GiB of zeros
    "zstd-lie": lambda p, i=False: write_bomb(p, [chunk("zstd", zstd_zeros(4 * 2**30), 1024)], i),
    # the same, its zstd frame declaring 1 KiB too
    "zstd-lie-frame": lambda p, i=False: write_bomb(
        p, [chunk("zstd", zstd_zeros(4 * 2**30, content_size=1024), 1024)], i),
    # the same, the frame not saying its size at all
    "zstd-lie-nosize": lambda p, i=False: write_bomb(
        p, [chunk("zstd", zstd_zeros(4 * 2**30, content_size=False), 1024)], i),
    # 4 GiB of zeros, declared as such
    "zstd-zeros": lambda p, i=False: write_bomb(p, [chunk("zstd", zstd_zeros(4 * 2**30), 4 * 2**30)], i),
    # 2 GiB of zeros in an 8 MB lz4 chunk, declared as 1 KiB
    "lz4-lie": lambda p, i=False: write_bomb(p, [chunk("lz4", lz4_zeros(2 * 2**30), 1024)], i),
    # the same, declared honestly
    "lz4-zeros": lambda p, i=False: write_bomb(p, [chunk("lz4", lz4_zeros(2 * 2**30), 2 * 2**30)], i),
    # 400 MB of JSON zeros in 1 MiB chunks (the mcap writer's default size), each honestly declared
    "json-1mib-chunks": lambda p, i=False: json_bomb(p, 2**20, 400, i),
    # 400 MB of JSON zeros in 16 chunks of 25 MB
    "json-big-chunks": lambda p, i=False: json_bomb(p, 25 * 2**20, 16, i),
}
