"""MCAP field logs -> per-signal sample times and values, as recorded.

One streaming pass (``mcap.stream_reader.StreamReader``) reads every variant of
fieldlogs-format.md alike: with or without a summary section, chunks uncompressed / lz4 /
zstd.  A file with a summary is not read through its index because the data of a field
test's channels are interleaved in every chunk: the index could skip nothing, and the
streaming pass also checks the whole data section's CRCs.

Only chunks are decompressed and only the requested channels' messages are decoded;
other topics' messages are skipped by channel id without touching their payload.

Decoding
--------
* ``json`` / ``antid.SampleBlock``: sample ``i`` of a block is at ``t0_ns + i * period_ns``.
  Parsed with orjson (4x faster than :mod:`json` on float arrays, measured in
  bench/bench_ingest.py); blocks with the non-standard ``NaN`` / ``Infinity`` literals
  that Python's json writes fall back to :mod:`json`.  ``null`` reads as NaN.
* other ``json`` messages (``antid.Sample`` and any flat JSON object): time = ``log_time``.
* ``cdr`` with a ``ros2msg`` schema (``std_msgs/msg/Float64``, ``sensor_msgs/msg/JointState``,
  ...): decoded by mcap-ros2-support's decoder factory; time = ``header.stamp`` when the
  message has one, else ``log_time``.

Robustness
----------
Whatever mcap, zstd, lz4, orjson or the CDR decoder raise on a damaged file is turned
into one :class:`FieldLogError` naming the file and byte offset here, at the boundary.
A file must end with the MCAP magic right after its footer: data after the end magic
(a concatenation or a garbage tail) is rejected with the offset where it starts, rather
than read in part, because a tail means the file is not what its writer produced.

Decoding limits
---------------
A chunk's declared ``uncompressed_size`` comes from whoever wrote the file: 4 GiB of zeros
is a 128 KB zstd chunk, 2 GiB an 8 MB lz4 one. So a chunk is decompressed by streaming
into at most its declared size + 1 bytes (one byte more tells a chunk that holds more
than it says), and is refused before any decompression when it declares more than
:data:`MAX_CHUNK_BYTES` or more than is left of the log's budget: the decoded bytes of
all its chunks together may reach :data:`MAX_DECODE_RATIO` times the file's size, and at
least :data:`MIN_DECODE_BUDGET`. Whole chunks are decoded whichever channels are asked
for (a field test's channels share every chunk), so the budget follows the file, not the
selection. :class:`DecodeLimits` holds the three; ``ANTID_MAX_CHUNK_BYTES``,
``ANTID_MAX_DECODE_RATIO`` and ``ANTID_MIN_DECODE_BUDGET`` set them from the environment.
"""
from __future__ import annotations

import io
import json
import mmap
import os
import re
import struct
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import lz4.frame
import numpy as np
import orjson
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from fieldlogs.errors import FieldLogError
from fieldlogs.progress import Progress
from fieldlogs.selectors import Selector

MAGIC = b"\x89MCAP0\r\n"
METADATA_NAME = "antid.test"
BLOCK_SCHEMA = "antid.SampleBlock"
# The number a one-number-per-sample message carries, by schema name.
SCALAR_FIELD = {"antid.Sample": "value", "std_msgs/msg/Float64": "data"}

#: Most bytes one chunk may decompress to: 16x the 4 MiB chunks of the mcap CLI and
#: rosbag2 (the mcap Python writer's are 1 MiB). A chunk of this many bytes of JSON zeros
#: is 33 M samples: inspect_log peaks 1.0 GB above its start on it, read_signals too.
MAX_CHUNK_BYTES = 64 * 2**20
#: Decoded chunk bytes per byte of file. Field logs with sensor noise decompress 1.2x (lz4)
#: to 2.7x (zstd), ROS 2 logs 1.9x; only constant channels go further (9x to 160x for a
#: signal of zeros in 1000-sample blocks), and those small logs fit in MIN_DECODE_BUDGET.
MAX_DECODE_RATIO = 100.0
#: Budget of a log however small its file: 16 MiB of JSON is at most 8 M samples (64 MB of float64).
MIN_DECODE_BUDGET = 16 * 2**20

_SIZE = re.compile(r"\s*(\d+)\s*([kmg]?)(i?b)?\s*", re.IGNORECASE)


@dataclass(frozen=True)
class DecodeLimits:
    """How much a log's chunks may decompress to: per chunk, and per log as a budget.

    Parameters
    ----------
    max_chunk_bytes : int
        Most bytes one chunk may decompress to (:data:`MAX_CHUNK_BYTES`).
    max_ratio : float
        The log's decoded chunk bytes may reach this many times its file size
        (:data:`MAX_DECODE_RATIO`) ...
    min_budget : int
        ... and at least this many bytes (:data:`MIN_DECODE_BUDGET`).

    Examples
    --------
    >>> limits = DecodeLimits()
    >>> limits.budget(1_000_000) // 10**6, limits.budget(1_000) == MIN_DECODE_BUDGET
    (100, True)
    >>> DecodeLimits.from_env({"ANTID_MAX_CHUNK_BYTES": "8MiB"}).max_chunk_bytes
    8388608
    """

    max_chunk_bytes: int = MAX_CHUNK_BYTES
    max_ratio: float = MAX_DECODE_RATIO
    min_budget: int = MIN_DECODE_BUDGET

    def budget(self, file_size: int) -> int:
        """Decoded bytes allowed for a file of ``file_size`` bytes."""
        return max(self.min_budget, int(self.max_ratio * file_size))

    @classmethod
    def from_env(cls, environ: Mapping[str, str] = os.environ) -> DecodeLimits:
        """The defaults, overridden by ``ANTID_MAX_CHUNK_BYTES`` and ``ANTID_MIN_DECODE_BUDGET`` (bytes,
        or with a K/M/G or KiB/MiB/GiB suffix, all powers of 1024) and ``ANTID_MAX_DECODE_RATIO``."""
        def size(name: str, default: int) -> int:
            text = environ.get(name, "").strip()
            if not text:
                return default
            m = _SIZE.fullmatch(text)
            if not m or int(m.group(1)) <= 0:
                raise FieldLogError(f"{name}={text!r}: not a size in bytes (e.g. 67108864, 64M, 64MiB)")
            return int(m.group(1)) * 1024 ** " kmg".index((m.group(2) or " ").lower())

        text = environ.get("ANTID_MAX_DECODE_RATIO", "").strip()
        ratio = cls.max_ratio
        if text:
            try:
                ratio = float(text)
            except ValueError:
                ratio = float("nan")
            if not ratio > 0:
                raise FieldLogError(f"ANTID_MAX_DECODE_RATIO={text!r}: not a number > 0")
        return cls(size("ANTID_MAX_CHUNK_BYTES", cls.max_chunk_bytes), ratio,
                   size("ANTID_MIN_DECODE_BUDGET", cls.min_budget))

# What mcap and its codecs raise on damaged input (RuntimeError: lz4; ZstdError: zstd;
# ValueError covers UnicodeDecodeError, JSON errors and mcap's CRCValidationError).
_DAMAGE = (McapError, struct.error, EOFError, KeyError, IndexError, ValueError, TypeError,
           AttributeError, OverflowError, MemoryError, RuntimeError, zstandard.ZstdError)

_RECORD = struct.Struct("<BQ")     # opcode, length: every MCAP record
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time; then data


@dataclass
class ChannelInfo:
    """One MCAP channel as found in the file."""

    topic: str
    message_encoding: str
    schema_name: str
    message_count: int = 0


class Series:
    """One signal as recorded: times ``t_ns`` (int64 ns, ascending) and ``values`` (float64, may hold NaN).

    A block channel keeps each block's (t0_ns, period_ns, count) in ``blocks`` and builds
    ``t_ns`` on first use: built eagerly, a log's times would double the memory of its values.
    """

    def __init__(self, t_ns: np.ndarray | None, values: np.ndarray,
                 blocks: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None:
        self.values = values
        self._t = t_ns
        self.blocks = blocks

    @property
    def t_ns(self) -> np.ndarray:
        if self._t is None:
            t0, period, count = self.blocks
            # t = t0 + (i - start) * period for sample i of each block, built in place.
            t = np.arange(self.values.size, dtype=np.int64)
            t -= np.repeat(np.cumsum(count) - count, count)
            t *= np.repeat(period, count)
            t += np.repeat(t0, count)
            self._t = t
        return self._t

    def span(self) -> tuple[int, int]:
        """First and last sample time (ns) of a sorted series, without building ``t_ns``."""
        if self._t is None:
            t0, period, count = self.blocks
            return int(t0[0]), int(t0[-1] + (count[-1] - 1) * period[-1])
        return int(self._t[0]), int(self._t[-1])

    def is_sorted(self) -> bool:
        if self._t is None:
            t0, period, count = self.blocks
            return bool(np.all(t0[1:] >= (t0 + (count - 1) * period)[:-1]))
        return bool(np.all(self._t[1:] >= self._t[:-1]))


@dataclass
class LogScan:
    """Everything one pass over a log found."""

    path: str
    size: int
    has_summary: bool
    compressions: set[str]
    channels: dict[int, ChannelInfo]
    metadata: dict[str, str]
    series: dict[str, Series]
    undecoded: dict[str, str] = field(default_factory=dict)  # topic -> why it was not decoded

    def topics(self) -> str:
        """``/a (antid.SampleBlock), /b (...)`` for error messages."""
        names = {f"{c.topic} ({c.schema_name or c.message_encoding})" for c in self.channels.values()}
        return ", ".join(sorted(names)) or "none"


def _loads_json(data: bytes) -> Any:
    try:
        return orjson.loads(data)
    except orjson.JSONDecodeError:
        return json.loads(data)  # NaN / Infinity literals, which orjson rejects


class _BlockSink:
    """``antid.SampleBlock`` messages of one channel."""

    def __init__(self, where: str) -> None:
        self.where = where
        self.t0: list[int] = []
        self.period: list[int] = []
        self.count: list[int] = []
        self.pending: list[float] = []
        self.parts: list[np.ndarray] = []

    def add(self, log_time: int, data: bytes) -> None:
        try:
            block = _loads_json(data)
            values = block["values"]
            self.t0.append(int(block["t0_ns"]))
            self.period.append(int(block["period_ns"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise FieldLogError(f"{self.where}: bad {BLOCK_SCHEMA} message at log_time {log_time} ns: "
                                f"{type(exc).__name__}: {exc}") from None
        self.count.append(len(values))
        self.pending.extend(values)

    def flush(self) -> None:
        # Called per chunk: Python floats take 4x the memory of the array they become.
        if self.pending:
            try:
                self.parts.append(np.array(self.pending, dtype=np.float64))
            except (TypeError, ValueError) as exc:
                raise FieldLogError(f"{self.where}: non-numeric sample value near t0_ns {self.t0[-1]}: {exc}") from None
            self.pending = []

    def series(self) -> dict[str, Series]:
        self.flush()
        count = np.array(self.count, dtype=np.int64)
        period = np.array(self.period, dtype=np.int64)
        if np.any(period <= 0):
            first = self.t0[int(np.argmax(period <= 0))]
            raise FieldLogError(f"{self.where}: {BLOCK_SCHEMA} with period_ns <= 0 at t0_ns {first}")
        values = np.concatenate(self.parts) if self.parts else np.empty(0)
        self.parts = []
        keep = count > 0
        return {"": Series(None, values, (np.array(self.t0, dtype=np.int64)[keep], period[keep], count[keep]))}


class _ObjectSink:
    """Messages decoded to objects (JSON dicts or ROS 2 messages) of one channel.

    ``wanted`` None means every numeric signal the first message shows (for inspect):
    then a message lacking one of them gives NaN instead of an error.
    """

    def __init__(self, where: str, topic: str, schema_name: str, decode: Callable[[bytes], Any],
                 wanted: Sequence[Selector] | None) -> None:
        self.where, self.topic, self.schema_name, self.decode = where, topic, schema_name, decode
        self.lenient = wanted is None
        self.times: list[int] = []
        self.values: dict[Selector, list[float]] | None = None if wanted is None else {sel: [] for sel in wanted}
        self.time_parts: list[np.ndarray] = []
        self.value_parts: dict[Selector, list[np.ndarray]] = {}

    def _available(self, fields: dict[str, Any]) -> list[Selector]:
        """The scalar signals in one decoded message."""
        scalar = SCALAR_FIELD.get(self.schema_name)
        names = fields.get("name")
        out = []
        for key, value in fields.items():
            if _is_number(value):
                out.append(Selector(self.topic) if key == scalar or len(fields) == 1 else Selector(self.topic, key))
            elif isinstance(value, (list, tuple)) and value and all(_is_number(v) for v in value):
                if isinstance(names, (list, tuple)) and len(names) == len(value):
                    out.extend(Selector(self.topic, key, str(n)) for n in names)
                else:
                    out.append(Selector(self.topic, key))
        return out

    def _extract(self, fields: dict[str, Any], sel: Selector) -> float:
        if sel.field is None:
            key = SCALAR_FIELD.get(self.schema_name) or (next(iter(fields)) if len(fields) == 1 else None)
            if key is None:
                raise KeyError(f"{self.topic} is not a one-number message: give a field")
            value = fields[key]
        else:
            value = fields[sel.field]
            if isinstance(value, (list, tuple)):
                value = value[0 if sel.name is None else list(fields.get("name") or ()).index(sel.name)]
        if not _is_number(value):
            raise TypeError(str(sel))
        return np.nan if value is None else float(value)

    def add(self, log_time: int, data: bytes) -> None:
        try:
            obj = self.decode(data)
        except _DAMAGE as exc:
            raise FieldLogError(f"{self.where}: undecodable {self.schema_name or 'message'} at log_time "
                                f"{log_time} ns: {type(exc).__name__}: {exc}") from None
        fields = _fields(obj)
        if self.values is None:  # inspect: the signals the first message shows
            self.values = {sel: [] for sel in self._available(fields)}
        self.times.append(_stamp(fields, log_time))
        for sel, out in self.values.items():
            try:
                out.append(self._extract(fields, sel))
            except (KeyError, ValueError, IndexError, TypeError, AttributeError):
                if self.lenient:
                    out.append(np.nan)
                    continue
                signals = ", ".join(map(str, self._available(fields))) or "none"
                raise FieldLogError(f"{self.where}: selector '{sel}' names no number in the "
                                    f"{self.schema_name or 'message'} at t={self.times[-1]} ns "
                                    f"(signals there: {signals})") from None

    def flush(self) -> None:
        """Per chunk, the lists become arrays (Python ints and floats take 4x the memory)."""
        if self.times:
            self.time_parts.append(np.array(self.times, dtype=np.int64))
            self.times = []
            for sel, v in self.values.items():
                self.value_parts.setdefault(sel, []).append(np.array(v, dtype=np.float64))
                v.clear()

    def series(self) -> dict[str, Series]:
        self.flush()
        t = np.concatenate(self.time_parts) if self.time_parts else np.empty(0, dtype=np.int64)
        return {str(sel): Series(t, np.concatenate(parts)) for sel, parts in self.value_parts.items()}


def _fields(obj: Any) -> dict[str, Any]:
    if isinstance(obj, dict):
        return obj
    slots = getattr(obj, "__slots__", None)
    return {k: getattr(obj, k) for k in slots} if slots is not None else dict(getattr(obj, "__dict__", {}))


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) or value is None


def _stamp(fields: dict[str, Any], log_time: int) -> int:
    """``header.stamp`` (ROS 2 sec + nanosec) when the message has one, else ``log_time``."""
    stamp = getattr(fields.get("header"), "stamp", None)
    if stamp is None:
        return log_time
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@dataclass
class _Skim:
    """What a pass that does not decode keeps of the chunks it leaves compressed."""

    held: tuple[Chunk, int] | None = None   # the last chunk and its record's offset, until its indexes are read
    indexed: set[int] = field(default_factory=set)      # chunks (by that offset) with a message index
    skipped: list[int] = field(default_factory=list)    # those left compressed
    counts: dict[int, int] = field(default_factory=dict)   # channel id -> messages, by the indexes
    spans: dict[int, tuple[tuple[int, int], tuple[int, int]]] = field(default_factory=dict)  # id -> (t, chunk) x 2
    data_crc: int = 0

    def index(self, channel_id: int, t_min: int, t_max: int, n: int, offset: int) -> None:
        self.indexed.add(offset)
        self.counts[channel_id] = self.counts.get(channel_id, 0) + n
        first, last = self.spans.get(channel_id, ((t_min, offset), (t_max, offset)))
        self.spans[channel_id] = (min(first, (t_min, offset)), max(last, (t_max, offset)))


class _Scan:
    """State of one pass: channels, sinks, metadata."""

    def __init__(self, path: str, size: int, selectors: Sequence[Selector] | None, limits: DecodeLimits,
                 start: Callable[[], int], decode: bool = True) -> None:
        self.path, self.size = path, size
        self.decode = decode
        self.ends: dict[int, list] = {}   # not decoding: channel id -> [first time, data, last time, data]
        self.limits, self.budget, self.decoded = limits, limits.budget(size), 0
        self.start = start  # the byte offset of the record being handled
        self.all = selectors is None
        self.by_topic: dict[str, list[Selector]] = {}
        for sel in selectors or ():
            self.by_topic.setdefault(sel.topic, []).append(sel)
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.sinks: dict[int, _BlockSink | _ObjectSink] = {}
        self.undecoded: dict[str, str] = {}
        self.metadata: dict[str, str] = {}
        self.compressions: set[str] = set()
        self.has_summary = False
        self.ros2 = DecoderFactory()
        self.counting = True    # messages walked count (not those of a chunk its index counted)
        self.skim = _Skim() if not decode and selectors is None else None

    def channel(self, ch: Channel) -> None:
        if ch.id in self.channels:
            return  # repeated in the summary or in another chunk
        schema = self.schemas.get(ch.schema_id)
        info = ChannelInfo(ch.topic, ch.message_encoding, schema.name if schema else "")
        self.channels[ch.id] = info
        if not (self.all or ch.topic in self.by_topic):
            return
        where = f"{self.path}: {ch.topic}"
        wanted = None if self.all else self.by_topic[ch.topic]
        if ch.message_encoding == "json" and info.schema_name == BLOCK_SCHEMA:
            bad = [s for s in wanted or () if s.name is not None or s.field not in (None, "values")]
            if bad:
                raise FieldLogError(f"{self.path}: selector '{bad[0]}': {ch.topic} carries one number per "
                                    f"sample ({BLOCK_SCHEMA}); select it as '{ch.topic}'")
            self.sinks[ch.id] = _BlockSink(where)
            return
        decode = None
        if ch.message_encoding == "json":
            decode = _loads_json
        elif ch.message_encoding == "cdr" and schema is not None:
            try:
                decode = self.ros2.decoder_for(ch.message_encoding, schema)
            except _DAMAGE as exc:
                raise FieldLogError(f"{where}: cannot parse schema {schema.name!r}: {exc}") from None
        if decode is None:
            self.undecoded[ch.topic] = f"message encoding {ch.message_encoding!r} with schema " \
                                       f"{info.schema_name!r} is not one fieldlogs decodes"
            return
        self.sinks[ch.id] = _ObjectSink(where, ch.topic, info.schema_name, decode, wanted)

    def message(self, channel_id: int, log_time: int, data: bytes) -> None:
        info = self.channels.get(channel_id)
        if info is None:
            raise FieldLogError(f"{self.path}: message for unknown channel id {channel_id} at log_time {log_time} ns")
        info.message_count += self.counting
        sink = self.sinks.get(channel_id)
        if sink is None:
            return
        if self.decode:
            sink.add(log_time, data)
            return
        ends = self.ends.get(channel_id)
        if ends is None:
            self.ends[channel_id] = [log_time, data, log_time, data]
        elif log_time < ends[0]:
            ends[0:2] = log_time, data
        elif log_time >= ends[2]:
            ends[2:4] = log_time, data

    def decode_ends(self) -> None:
        """Not decoding every message: decode each channel's first and last (by log time), which
        give its time span."""
        for channel_id, (t_first, first, t_last, last) in self.ends.items():
            sink = self.sinks[channel_id]
            sink.add(t_first, first)
            if last is not first:
                sink.add(t_last, last)
            sink.flush()

    def chunk(self, chunk: Chunk, offset: int | None = None, admitted: bool = False) -> None:
        """The records of one chunk (its record at byte ``offset``: by default the one read).

        Message records are unpacked here rather than by ``mcap.stream_reader.breakup_chunk``,
        which builds a record object per message of every channel: this skips unwanted
        messages by channel id and took a block log's scan from 5.9 to 7.0 M samples/s.
        Other records in chunks (schemas, channels) go through mcap's record classes.
        """
        data = self.decompress(chunk, self.start() if offset is None else offset, admitted)
        pos, end = 0, len(data)
        while pos < end:
            opcode, length = _RECORD.unpack_from(data, pos)
            pos += _RECORD.size
            if pos + length > end:
                raise FieldLogError(f"{self.path}: corrupt chunk (record of {length} bytes runs past its end) "
                                    f"with messages from log_time {chunk.message_start_time} ns")
            if opcode == Opcode.MESSAGE:
                channel_id, _, log_time, _ = _MESSAGE.unpack_from(data, pos)
                self.message(channel_id, log_time, data[pos + _MESSAGE.size:pos + length])
            elif opcode == Opcode.SCHEMA:
                self.schema(Schema.read(ReadDataStream(io.BytesIO(data[pos:pos + length]))))
            elif opcode == Opcode.CHANNEL:
                self.channel(Channel.read(ReadDataStream(io.BytesIO(data[pos:pos + length]))))
            elif opcode == 0:  # reserved: a run of zeros, not records
                raise FieldLogError(f"{self.path}: corrupt chunk (a record with the reserved opcode 0x00) "
                                    f"with messages from log_time {chunk.message_start_time} ns")
            pos += length
        for sink in self.sinks.values():
            sink.flush()

    def schema(self, schema: Schema) -> None:
        self.schemas.setdefault(schema.id, schema)

    def admit(self, chunk: Chunk, where: str) -> None:
        """Refuse a chunk beyond the limits (module docstring) on its declared size, before any
        decompression; else count it in the log's budget."""
        declared = chunk.uncompressed_size
        if declared > self.limits.max_chunk_bytes:
            raise FieldLogError(f"{where} declares {declared} bytes uncompressed, above the limit of "
                                f"{self.limits.max_chunk_bytes} bytes a chunk (ANTID_MAX_CHUNK_BYTES)")
        if self.decoded + declared > self.budget:
            raise FieldLogError(f"{where}: its {declared} bytes uncompressed would bring the log's decoded "
                                f"data to {self.decoded + declared} bytes, above the log's budget of {self.budget} "
                                f"({self.limits.max_ratio:g} x its {self.size} bytes, at least "
                                f"{self.limits.min_budget}; ANTID_MAX_DECODE_RATIO, ANTID_MIN_DECODE_BUDGET)")
        self.decoded += declared

    def where(self, chunk: Chunk, offset: int) -> str:
        """A chunk's name in messages, from the byte ``offset`` of its record."""
        return f"{self.path}: {chunk.compression or 'uncompressed'} chunk at byte offset {offset}"

    def decompress(self, chunk: Chunk, offset: int, admitted: bool = False) -> bytes:
        """A chunk's records within the limits, which are checked on its declared size first
        (unless ``admitted`` already)."""
        where = self.where(chunk, offset)
        if not admitted:
            self.admit(chunk, where)
        return _decompress(self.path, chunk, where)

    def records(self, records) -> None:
        for record in records:
            kind = type(record)
            if self.skim is not None and self.skim.held is not None:
                self.skim_held()
            if kind is Chunk:
                self.compressions.add(record.compression or "none")
                if self.skim is not None:
                    self.skim_chunk(record)
                elif self.sinks or self.all or self.by_topic:
                    self.chunk(record)
            elif kind is Message:
                self.message(record.channel_id, record.log_time, record.data)
            elif kind is Schema:
                self.schema(record)
            elif kind is Channel:
                self.channel(record)
            elif kind is Metadata:
                if record.name == METADATA_NAME:
                    self.metadata.update({str(k): str(v) for k, v in record.metadata.items()})
            elif kind is Footer:
                self.has_summary = record.summary_start != 0
            elif kind is DataEnd and self.skim is not None:
                self.skim.data_crc = record.data_section_crc

    def skim_chunk(self, chunk: Chunk) -> None:
        """Not decoding: a chunk is admitted on its declared size, and decompressed now only when
        its compressed frame does not say the size the chunk says; otherwise held until the
        records after it tell whether it has a message index (``skim_held``)."""
        offset = self.start()
        self.admit(chunk, self.where(chunk, offset))
        if _frame_vouches(chunk):
            self.skim.held = (chunk, offset)
        else:
            self.chunk(chunk, offset, admitted=True)

    def skim_held(self) -> None:
        """The chunk held, now that its message indexes (if any) were read: indexed, it is left
        compressed (its bytes are in the data section's CRC, its messages counted by the index);
        without an index, walked as every chunk is when decoding."""
        chunk, offset = self.skim.held
        self.skim.held = None
        if offset in self.skim.indexed:
            self.skim.skipped.append(offset)
        else:
            self.chunk(chunk, offset, admitted=True)

    def message_index(self, data: bytes) -> None:
        """A message index record (read by ``_Reader``), of the chunk held: its messages' count and
        time span by channel."""
        if self.skim is None or self.skim.held is None:
            return   # the index of a chunk walked: its messages were counted there
        channel_id, length = struct.unpack_from("<HI", data)
        if length % 16 or 6 + length > len(data):
            raise FieldLogError(f"{self.path}: corrupt message index (records of {length} bytes) of the "
                                f"chunk at byte offset {self.skim.held[1]}")
        times = np.frombuffer(data, "<u8", length // 16 * 2, 6)[::2]
        if times.size:
            self.skim.index(channel_id, int(times.min()), int(times.max()), times.size, self.skim.held[1])

    def skim_finish(self, read_chunk: Callable[[int], Chunk]) -> None:
        """After the pass: walk the chunks left compressed that hold a channel's first or last message
        (for the log's time span), every one of them when the data section has no CRC to vouch for
        their bytes, or when a channel they index is defined nowhere else; then the index's counts."""
        skim = self.skim
        if skim.held is not None:
            self.skim_held()
        todo = set(skim.skipped) if not skim.data_crc else \
            {off for first, last in skim.spans.values() for off in (first[1], last[1])}
        self.counting = False
        for offset in sorted(todo & set(skim.skipped)):
            self.chunk(read_chunk(offset), offset, admitted=True)
        if any(cid not in self.channels for cid in skim.counts):
            for offset in sorted(set(skim.skipped) - todo):
                self.chunk(read_chunk(offset), offset, admitted=True)
        self.counting = True
        for cid, n in skim.counts.items():
            if cid not in self.channels:
                raise FieldLogError(f"{self.path}: message index for unknown channel id {cid}")
            self.channels[cid].message_count += n


class _Reader(StreamReader):
    """mcap's ``StreamReader`` that hands message index records to ``on_index`` as bytes (still
    counted in the data section's CRC) instead of parsing them: mcap parses their entries one
    ``read8`` at a time, a third of a structural pass over a block log."""

    on_index: Callable[[bytes], None] | None = None   # given each message index record's bytes
    record_start = 0   # byte offset of the record read last (the stream counts from the file's start)

    def _read_record(self, opcode: int, length: int):
        self.record_start = self._stream.count - 9
        if opcode == Opcode.MESSAGE_INDEX:
            data = self._stream.read(length)
            if self.on_index is not None:
                self.on_index(data)
            return None
        return super()._read_record(opcode, length)


def _frame_vouches(chunk: Chunk) -> bool:
    """Whether a chunk's compressed frame says it holds the size the chunk declares, in no more
    compressed bytes than any compressor spends on incompressible data: as every writer's one-shot
    compression makes them. Else only decompressing it tells (``_decompress``)."""
    declared, n = chunk.uncompressed_size, len(chunk.data)
    if chunk.compression == "":
        return True
    if n > declared + declared // 64 + 4096:
        return False
    try:
        if chunk.compression == "zstd":
            return zstandard.frame_content_size(chunk.data) == declared
        if chunk.compression == "lz4":
            return lz4.frame.get_frame_info(chunk.data)["content_size"] == declared
    except (zstandard.ZstdError, RuntimeError):
        pass
    return False


def _decompress(path: str, chunk: Chunk, where: str) -> bytes:
    """A chunk's records, CRC-checked (as mcap's ``get_chunk_data_stream``, returning bytes),
    never more than its declared size + 1 bytes of them."""
    declared = chunk.uncompressed_size
    if chunk.compression == "zstd" and zstandard.frame_content_size(chunk.data) == declared:
        # the frame says what the chunk says (as every writer's one-shot compression does): one call,
        # whose output libzstd holds to that size
        try:
            data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=declared)
        except zstandard.ZstdError as exc:
            raise FieldLogError(f"{where} does not decompress to the {declared} bytes it and its zstd frame "
                                f"declare (a compression bomb or a corrupt chunk): {exc}") from None
    elif chunk.compression == "zstd":
        with zstandard.ZstdDecompressor().stream_reader(chunk.data, read_across_frames=True) as reader:
            data = reader.read(declared + 1)
            while len(data) <= declared and (more := reader.read(declared + 1 - len(data))):
                data += more
    elif chunk.compression == "lz4":
        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=declared + 1)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise FieldLogError(f"{path}: chunk compression {chunk.compression!r} is not one of zstd, lz4, none")
    if len(data) > declared:
        raise FieldLogError(f"{where} decompresses to more than the {declared} bytes it declares "
                            f"(a compression bomb or a corrupt chunk); refused")
    if len(data) != declared or (chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc):
        raise FieldLogError(f"{path}: corrupt chunk (size or CRC mismatch) with messages from "
                            f"log_time {chunk.message_start_time} ns")
    return data


def _check_frame(path: str, f) -> int:
    """Size of a file that starts and ends with the MCAP magic; else a FieldLogError saying why."""
    size = os.fstat(f.fileno()).st_size
    if size == 0:
        raise FieldLogError(f"{path}: empty file")
    head = f.read(len(MAGIC))
    if head != MAGIC:
        raise FieldLogError(f"{path}: not an MCAP file (starts with {head[:8]!r})")
    f.seek(max(size - len(MAGIC), 0))
    if size >= 2 * len(MAGIC) and f.read(len(MAGIC)) == MAGIC:
        f.seek(0)
        return size
    # Tell a truncated file from one with bytes after its end: a footer record (opcode
    # 0x02, length 20) right before an end magic marks where a complete file ended.
    footer = b"\x02" + struct.pack("<Q", 20)
    with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as m:
        pos = m.rfind(MAGIC, len(MAGIC))
        while pos >= len(MAGIC) + 29 and m[pos - 29:pos - 20] != footer:
            pos = m.rfind(MAGIC, len(MAGIC), pos)
    if pos >= len(MAGIC) + 29:
        raise FieldLogError(f"{path}: {size - pos - len(MAGIC)} bytes after the end of the MCAP data "
                            f"(end magic at byte offset {pos}); refusing a file with a garbage tail")
    raise FieldLogError(f"{path}: truncated MCAP file: no end magic ({size} bytes)")


def _collect(scan: _Scan) -> dict[str, Series]:
    """The sinks' signals by selector, each in time order."""
    series: dict[str, Series] = {}
    for cid, sink in scan.sinks.items():
        topic = scan.channels[cid].topic
        for key, s in sink.series().items():
            name = key or topic
            if name in series:  # the same topic on two channels
                s = Series(np.concatenate([series[name].t_ns, s.t_ns]), np.concatenate([series[name].values, s.values]))
            series[name] = s
    for name, s in series.items():
        if not s.is_sorted():
            order = np.argsort(s.t_ns, kind="stable")
            series[name] = Series(s.t_ns[order], s.values[order])
    return series


def _chunk_at(f, offset: int) -> Chunk:
    """The chunk record at byte ``offset`` of ``f``, read again."""
    f.seek(offset + 9)
    return Chunk.read(ReadDataStream(f))


def scan_log(path: str | os.PathLike, selectors: Sequence[Selector] | None,
             progress: Progress | None = None, *, limits: DecodeLimits | None = None,
             decode: bool = True) -> LogScan:
    """Read a field log in one pass.

    Parameters
    ----------
    path
        The MCAP file.
    selectors
        Signals to decode; ``[]`` decodes none (structure and metadata only, chunks are not
        decompressed); ``None`` decodes every numeric signal of every channel (inspect).
    progress
        Called with (fraction of the file read, "reading") after each chunk.
    limits
        How much the chunks may decompress to; None: :meth:`DecodeLimits.from_env`.
    decode
        False: of the selected signals only each channel's first and last message is decoded,
        so the series hold those alone: the structure and the time span of the log at a
        fraction of the cost of decoding every message. Every chunk is admitted on its declared
        size (``limits``), and its records walked and counted, except, with ``selectors`` None,
        a chunk that all of these vouch for, which is left compressed: a message index follows
        it (its messages are counted from it), the data section's CRC covers its bytes, its
        compressed frame declares the chunk's size, and it holds no channel's first or last
        message.

    Raises
    ------
    FieldLogError
        For any damaged file, for chunks beyond ``limits`` and for selectors that name no
        signal; nothing else escapes.
    """
    path = os.fspath(path)
    limits = DecodeLimits.from_env() if limits is None else limits
    try:
        f = open(path, "rb")
    except OSError as exc:
        raise FieldLogError(f"{path}: cannot open: {exc.strerror or exc}") from None
    with f:
        size = _check_frame(path, f)
        reader = _Reader(f, emit_chunks=True, validate_crcs=True, record_size_limit=size)
        scan = _Scan(path, size, selectors, limits, lambda: reader.record_start, decode)
        reader.on_index = scan.message_index

        def records():
            for record in reader.records:
                yield record
                if progress is not None and type(record) is Chunk:
                    progress(f.tell() / size, "reading")

        try:
            scan.records(records())
            end = f.tell()
            if scan.skim is not None:
                scan.skim_finish(lambda offset: _chunk_at(f, offset))
            scan.decode_ends()
        except FieldLogError:
            raise
        except _DAMAGE as exc:
            detail = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            raise FieldLogError(f"{path}: corrupt or truncated MCAP data near byte offset {f.tell()}: "
                                f"{detail}") from None
        if end != size:
            raise FieldLogError(f"{path}: {size - end} bytes after the end of the MCAP data at byte offset {end}; "
                                f"refusing a file with a garbage tail")
    try:
        series = _collect(scan)
    except (OverflowError, ValueError, TypeError) as exc:
        raise FieldLogError(f"{path}: sample times outside the int64 nanosecond range: {exc}") from None
    if progress is not None:
        progress(1.0, "reading")
    return LogScan(path, size, scan.has_summary, scan.compressions, scan.channels, scan.metadata, series,
                   scan.undecoded)


def read_metadata(path: str | os.PathLike) -> dict[str, str]:
    """The ``antid.test`` metadata record of a log (``{}`` when it has none).

    What a caller reads first to learn the test's input and output selectors and its sample
    rate. A log with a summary that indexes its metadata is read there: the footer, the
    summary and the one record (a seek each), not the whole file — the reading of the signals
    that follows checks every byte. Without such an index, one pass over the file that
    decodes no signal (chunks are not decompressed).

    Parameters
    ----------
    path : str or path-like
        The MCAP file.

    Returns
    -------
    dict of str to str
        The record's keys and values, as written (fieldlogs-format.md).

    Raises
    ------
    FieldLogError
        An empty, truncated, corrupt or non-MCAP file.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import numpy as np
    >>> from fieldlogs import read_metadata, write_log
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "bench.mcap"
    >>> write_log(path, {"/az/rate_cmd": (0, 5_000_000, np.zeros(10))},
    ...           metadata={"antenna": "bench", "input": "/az/rate_cmd", "sample_rate_hz": 200})
    >>> read_metadata(path)
    {'antenna': 'bench', 'input': '/az/rate_cmd', 'sample_rate_hz': '200'}
    """
    path = os.fspath(path)
    try:
        f = open(path, "rb")
    except OSError as exc:
        raise FieldLogError(f"{path}: cannot open: {exc.strerror or exc}") from None
    with f:
        indexed = _indexed_metadata(f, _check_frame(path, f))
    return indexed if indexed is not None else scan_log(path, []).metadata


def _indexed_metadata(f, size: int) -> dict[str, str] | None:
    """The ``antid.test`` metadata through the summary's metadata index; None when the file has
    no summary, a summary that indexes no metadata (a writer may leave it out), or anything
    that does not read cleanly: the full pass then decides, and names what is wrong."""
    try:
        summary = SeekingReader(f, validate_crcs=True, record_size_limit=size).get_summary()
        if summary is None or not summary.metadata_indexes:
            return None
        out: dict[str, str] = {}
        for index in summary.metadata_indexes:
            if index.name != METADATA_NAME:
                continue
            f.seek(index.offset)
            record = next(StreamReader(f, skip_magic=True, record_size_limit=size).records)
            if type(record) is not Metadata or record.name != METADATA_NAME:
                return None
            out.update({str(k): str(v) for k, v in record.metadata.items()})
        return out
    except Exception:  # noqa: BLE001 — any failure here is decided by the full pass
        return None
