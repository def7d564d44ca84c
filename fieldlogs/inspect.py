"""What a field log holds: channels, counts, rates, duration, gaps, NaN, metadata."""
from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field

import numpy as np

from fieldlogs.align import series_issues, spacing
from fieldlogs.progress import Progress
from fieldlogs.reader import DecodeLimits, LogScan, scan_log


@dataclass
class SignalInfo:
    """One scalar signal (selector) of a log, as recorded (not resampled)."""

    selector: str
    samples: int
    rate_hz: float | None      # 1 / median sample spacing; None for fewer than 2 samples
    start_ns: int | None
    end_ns: int | None
    gaps: int                  # spacings above 2 nominal periods
    gap_s: float               # time inside those gaps
    nonfinite: int             # NaN / inf samples
    constant: bool = False     # every finite sample equal (or none): a command held still excites nothing


@dataclass
class ChannelSummary:
    topic: str
    message_encoding: str
    schema_name: str
    message_count: int
    decoded: bool


@dataclass
class LogInfo:
    """Result of :func:`inspect_log`; ``to_dict()`` is ``antid inspect --json``."""

    path: str
    size_bytes: int
    has_summary: bool
    compression: list[str]
    start_ns: int | None
    end_ns: int | None
    duration_s: float
    channels: list[ChannelSummary]
    signals: list[SignalInfo]
    metadata: dict[str, str]
    issues: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


def _constant(values: np.ndarray) -> bool:
    finite = np.isfinite(values)
    if not finite.any():
        return True
    return bool(np.min(values, where=finite, initial=np.inf) == np.max(values, where=finite, initial=-np.inf))


def inspect_log(path: str | os.PathLike, progress: Progress | None = None, *,
                limits: DecodeLimits | None = None) -> LogInfo:
    """Describe a field log, decoding every channel it can (files without summary by streaming).

    ``limits`` bounds what its chunks may decompress to (``fieldlogs.reader.DecodeLimits``;
    default: from the environment).

    Raises
    ------
    FieldLogError
        For an empty, truncated, corrupt or non-MCAP file, and chunks beyond ``limits``.
        Gaps, NaN and channels it cannot decode are reported, not raised.
    """
    return _describe(scan_log(path, None, progress, limits=limits), signals=True)


def check_log(path: str | os.PathLike, *, limits: DecodeLimits | None = None) -> LogInfo:
    """What :func:`inspect_log` says of a log's structure, without decoding every message.

    Every record outside chunks is read, every byte counted in the data section's CRC, every
    chunk held to ``limits`` on its declared size, and decompressed, CRC-checked and walked
    unless its message index, the data section's CRC and its compressed frame vouch for it
    (``scan_log``: of a log written with those, only the chunks holding a channel's first or
    last message are decompressed, for the log's time span). So a file refused by its
    structure, its bytes or its chunks' sizes (empty, truncated, corrupt, non-MCAP,
    compression bombs) is refused as :func:`inspect_log` refuses it, with the same message.
    ``signals`` is empty and ``issues`` names only the channels fieldlogs cannot decode.
    What only decoding shows is found by :func:`inspect_log`: a message's own damage (bad
    JSON, non-numeric values), and a chunk left compressed whose content contradicts its
    own header although the file's CRC vouches that it is as written.

    Raises
    ------
    FieldLogError
        As :func:`inspect_log` for the file's structure, bytes and chunk sizes.
    """
    return _describe(scan_log(path, None, limits=limits, decode=False), signals=False)


def _describe(scan: LogScan, signals: bool) -> LogInfo:
    """The ``LogInfo`` of a scan; with ``signals``, each series' samples, rate, gaps and issues."""
    starts = [int(s.t_ns[0]) for s in scan.series.values() if s.t_ns.size]
    ends = [int(s.t_ns[-1]) for s in scan.series.values() if s.t_ns.size]
    t0 = min(starts) if starts else None
    found, issues = [], []
    for name, s in scan.series.items() if signals else ():
        period, gaps = spacing(s.t_ns)
        found.append(SignalInfo(
            selector=name, samples=int(s.values.size),
            rate_hz=1e9 / period if period > 0 else None,
            start_ns=int(s.t_ns[0]) if s.t_ns.size else None, end_ns=int(s.t_ns[-1]) if s.t_ns.size else None,
            gaps=int(gaps.size), gap_s=float(np.sum(s.t_ns[gaps + 1] - s.t_ns[gaps])) / 1e9,
            nonfinite=int(np.count_nonzero(~np.isfinite(s.values))), constant=_constant(s.values)))
        if s.t_ns.size:
            issues += series_issues(f"{scan.path}: {name}", s.t_ns, s.values, gaps, t0)
    issues += [f"{scan.path}: {topic}: not decoded: {why}" for topic, why in scan.undecoded.items()]
    channels = [ChannelSummary(c.topic, c.message_encoding, c.schema_name, c.message_count,
                               c.topic not in scan.undecoded) for c in scan.channels.values()]
    return LogInfo(path=scan.path, size_bytes=scan.size, has_summary=scan.has_summary,
                   compression=sorted(scan.compressions), start_ns=t0, end_ns=max(ends) if ends else None,
                   duration_s=(max(ends) - t0) / 1e9 if starts else 0.0, channels=channels, signals=found,
                   metadata=scan.metadata, issues=issues)
