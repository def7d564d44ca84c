"""Writing the native field-log format: ``json`` / ``antid.SampleBlock`` messages."""
from __future__ import annotations

import json
import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import orjson
from mcap.writer import CompressionType, IndexType, Writer

from fieldlogs.errors import FieldLogError
from fieldlogs.reader import BLOCK_SCHEMA, METADATA_NAME

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
BLOCK_JSONSCHEMA = json.dumps({
    "type": "object", "required": ["t0_ns", "period_ns", "values"],
    "properties": {"t0_ns": {"type": "integer"}, "period_ns": {"type": "integer", "minimum": 1},
                   "values": {"type": "array", "items": {"type": "number"}}},
}).encode()


@contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path`` that replaces it when the block ends without error: a
    crash or an error never leaves a half-written file. A symbolic link is followed: its target
    is replaced and the link kept."""
    final = Path(os.path.realpath(path))
    tmp = final.with_name(f".{final.name}.{os.getpid()}.tmp")
    try:
        yield tmp
        os.replace(tmp, final)
    finally:
        tmp.unlink(missing_ok=True)


def write_log(path: str | os.PathLike, channels: Mapping[str, tuple[int, int, np.ndarray]],
              metadata: Mapping[str, str] | None = None, *, compression: str = "zstd", block: int = 100,
              summary: bool = True) -> None:
    """Write uniformly sampled signals as a field log.

    Parameters
    ----------
    path
        Output MCAP file (overwritten).
    channels
        ``topic -> (t0_ns, period_ns, values)``: sample ``i`` of a topic is at
        ``t0_ns + i * period_ns``.  Non-finite values are written as the JSON literals
        ``NaN`` / ``Infinity`` (what Python's json reads and writes).
    metadata
        The ``antid.test`` record (values are converted to strings); none when ``None``.
    compression
        ``"zstd"``, ``"lz4"`` or ``"none"``.
    block
        Samples per message; the last block of a topic may be shorter.
    summary
        ``False`` writes what a streaming recorder writes: no summary section, no indexes.

    Messages of all topics are written in time order, so the channels interleave in
    every chunk, as a recorder writes them.
    """
    if compression not in _COMPRESSION:
        raise FieldLogError(f"unknown compression {compression!r} (use one of {', '.join(_COMPRESSION)})")
    if block < 1:
        raise FieldLogError(f"block size must be >= 1, not {block}")
    blocks = []  # (t0_ns, topic index, start)
    arrays = []
    for k, (topic, (t0, period, values)) in enumerate(channels.items()):
        values = np.asarray(values, dtype=np.float64).ravel()
        if int(period) < 1:
            raise FieldLogError(f"{topic}: period_ns must be >= 1, not {period}")
        arrays.append((topic, int(t0), int(period), values))
        blocks.extend((int(t0) + start * int(period), k, start) for start in range(0, values.size, block))
    blocks.sort()
    options = {} if summary else dict(index_types=IndexType.NONE, repeat_channels=False, repeat_schemas=False,
                                       use_statistics=False, use_summary_offsets=False)
    with open(path, "wb") as f:
        # The data-section CRC lets a reader detect damage outside chunks too (metadata).
        writer = Writer(f, compression=_COMPRESSION[compression], enable_data_crcs=True, **options)
        writer.start(profile="", library="antid-fieldlogs")
        schema = writer.register_schema(BLOCK_SCHEMA, "jsonschema", BLOCK_JSONSCHEMA)
        ids = [writer.register_channel(topic, "json", schema) for topic, *_ in arrays]
        if metadata is not None:
            writer.add_metadata(METADATA_NAME, {str(k): str(v) for k, v in metadata.items()})
        for t0, k, start in blocks:
            _, _, period, values = arrays[k]
            part = values[start:start + block]
            message = {"t0_ns": t0, "period_ns": period, "values": part}
            if np.isfinite(part).all():  # orjson: ~10x faster, shortest round-trip floats
                data = orjson.dumps(message, option=orjson.OPT_SERIALIZE_NUMPY)
            else:  # orjson would write null for NaN and inf alike
                data = json.dumps({**message, "values": part.tolist()}, separators=(",", ":")).encode()
            writer.add_message(ids[k], log_time=t0, data=data, publish_time=t0)
        writer.finish()
