"""Signals onto one uniform time grid; gaps, NaN/inf runs and the segments between them.

The grid
--------
Grid sample ``k`` is at ``t0_ns + k * period_ns`` with ``period_ns = round(1e9 / rate_hz)``:
MCAP times are whole nanoseconds, so a grid on whole nanoseconds lands exactly on the
samples of a recorder that wrote ``period_ns`` (1 kHz, 200 Hz, 2.5 kHz are exact).
``t0_ns`` is the earliest first sample of the selected signals; the grid runs to the
latest last sample.

Placing a signal (linear interpolation within segments)
-------------------------------------------------------
A signal's *nominal period* is the median spacing of its samples.  Two consecutive
samples are *joined* when both are finite and at most 2 nominal periods apart; a grid
point between joined samples gets the linear interpolation of the two (``numpy.interp``),
a grid point on a finite sample gets that sample exactly, and every other grid point is
NaN: never interpolated across a gap or a NaN/inf sample.  Jittered timestamps are thus
resampled by linear interpolation (not snapped to the nearest grid point, which would
shift the phase by up to half a period).  Samples already on the grid at the grid rate
are copied, not interpolated (same result, less memory).
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fieldlogs.errors import FieldLogError
from fieldlogs.progress import Progress, scaled
from fieldlogs.reader import DecodeLimits, Series, scan_log
from fieldlogs.selectors import parse_selector

GAP_PERIODS = 2.0  # a spacing above this many nominal periods is a gap (fieldlogs-format.md)
MIN_SAMPLES = 3    # fewer finite samples than this is no signal to align


@dataclass
class Recording:
    """Signals of one log on one uniform grid (see the module docstring).

    Grid sample ``k`` of every signal is at ``t0_ns + k * round(1e9 / rate_hz)`` ns; a
    *segment* is a stretch of the grid on which every signal is finite, so a gap or a
    NaN/inf run in any one signal splits the segments of all.

    Attributes
    ----------
    path : str
        The log the signals were read from (the name errors and issues start with).
    rate_hz : float
        Grid rate.
    t0_ns : int
        Time of grid sample 0 (MCAP log time, ns): the earliest first sample.
    signals : dict of str to numpy.ndarray
        One float array per selector, keyed by its canonical text, all of one length;
        NaN where the signal has no sample to place.
    segments : list of (int, int)
        ``[start, stop)`` grid ranges on which every signal is finite, in time order.
    metadata : dict of str to str
        The log's ``antid.test`` metadata record (``{}`` when it has none).
    issues : list of str
        One line per gap and per NaN/inf run found while aligning.

    Examples
    --------
    >>> import numpy as np
    >>> from fieldlogs import Recording
    >>> u, y = np.arange(6.0), np.array([0.0, 1.0, np.nan, 3.0, 4.0, 5.0])
    >>> rec = Recording("bench.mcap", 100.0, 0, {"u": u, "y": y}, [(0, 2), (3, 6)], {}, [])
    >>> [seg["y"].tolist() for seg in rec.segment_arrays(min_samples=3)]      # long enough
    [[3.0, 4.0, 5.0]]
    """

    path: str
    rate_hz: float
    t0_ns: int
    signals: dict[str, np.ndarray]
    segments: list[tuple[int, int]]
    metadata: dict[str, str]
    issues: list[str] = field(default_factory=list)

    def segment_arrays(self, min_samples: int) -> list[dict[str, np.ndarray]]:
        """The signals of each segment of at least ``min_samples`` grid samples (views);
        ``[]`` when none is that long (the caller names what it needed)."""
        return [{k: v[a:b] for k, v in self.signals.items()} for a, b in self.segments if b - a >= min_samples]


def spacing(t_ns: np.ndarray) -> tuple[float, np.ndarray]:
    """Nominal period (ns) of ascending sample times and the gaps.

    Returns
    -------
    period : float
        Median sample spacing (robust to gaps and jitter); 0 for fewer than 2 samples.
    gaps : ndarray
        Indices ``j`` where samples ``j`` and ``j + 1`` are more than GAP_PERIODS periods apart.
    """
    if t_ns.size < 2:
        return 0.0, np.empty(0, dtype=np.int64)
    step = np.diff(t_ns)
    period = float(np.median(step))
    return period, np.flatnonzero(step > GAP_PERIODS * period)


def nonfinite_runs(values: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` index ranges of consecutive NaN/inf samples."""
    return _runs(~np.isfinite(values))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` ranges where a boolean array is True."""
    edges = np.flatnonzero(np.diff(np.concatenate(([False], mask, [False])).view(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def _report(where: str, gaps: list[tuple[int, int]], nonfinite: list[tuple[int, int, int]], t0_ns: int,
            limit: int = 20) -> list[str]:
    """Issue lines for gaps (time before, time after) and NaN/inf runs (count, first, last time):
    at most ``limit`` of each, then a count of the rest; times in s from ``t0_ns``."""
    def at(t: int) -> str:
        return f"{(t - t0_ns) / 1e9:.6g}"

    def capped(lines: list[str], what: str) -> list[str]:
        return lines[:limit] + ([f"{where}: ... and {len(lines) - limit} more {what}"] if len(lines) > limit else [])

    return (capped([f"{where}: gap of {(b - a) / 1e9:.6g} s without samples from t={at(a)} s to t={at(b)} s "
                    f"(segments split there)" for a, b in gaps], "gaps")
            + capped([f"{where}: {k} NaN/inf sample{'s' if k > 1 else ''} from t={at(a)} s to t={at(b)} s (excluded)"
                      for k, a, b in nonfinite], "NaN/inf runs"))


def series_issues(where: str, t_ns: np.ndarray, values: np.ndarray, gaps: np.ndarray, t0_ns: int) -> list[str]:
    """Issue lines for a signal's gaps (indices from ``spacing``) and NaN/inf runs."""
    return _report(where, [(int(t_ns[j]), int(t_ns[j + 1])) for j in gaps.tolist()],
                   [(b - a, int(t_ns[a]), int(t_ns[b - 1])) for a, b in nonfinite_runs(values)], t0_ns)


@dataclass
class _Runs:
    """A block signal as stretches of samples exactly ``period`` apart, separated by gaps."""

    period: int
    t_start: np.ndarray  # time of each stretch's first sample
    i_start: np.ndarray  # its index in the values
    length: np.ndarray

    def time_of(self, i: int) -> int:
        r = int(np.searchsorted(self.i_start, i, side="right")) - 1
        return int(self.t_start[r] + (i - self.i_start[r]) * self.period)


def _block_runs(s: Series) -> _Runs | None:
    """The stretches of a block signal of one period whose blocks either continue each other
    exactly or leave a gap (> GAP_PERIODS periods), and whose nominal period (median
    spacing) is that period; ``None`` for anything else (overlaps, single missing samples,
    mixed periods, per-sample signals), which then takes the general path."""
    if s.blocks is None or s.blocks[0].size == 0:
        return None
    t0, period, count = s.blocks
    p = int(period[0])
    if np.any(period != p):
        return None
    between = t0[1:] - (t0[:-1] + (count[:-1] - 1) * p)  # last sample of a block -> first of the next
    if np.any((between != p) & (between <= GAP_PERIODS * p)):
        return None
    breaks = np.flatnonzero(between != p)
    first = np.concatenate(([0], breaks + 1))
    last = np.concatenate((breaks, [count.size - 1]))
    start = np.cumsum(count) - count
    runs = _Runs(p, t0[first], start[first], start[last] + count[last] - start[first])
    if (runs.length - 1).sum() <= runs.length.size - 1:  # then the median spacing is not p
        return None
    return runs


def _place_runs(runs: _Runs, values: np.ndarray, t0_ns: int, n: int) -> np.ndarray:
    """``place_on_grid`` for stretches on the grid at the grid rate: slice copies, no times."""
    out = np.full(n, np.nan)
    for k, i, length in zip(((runs.t_start - t0_ns) // runs.period).tolist(), runs.i_start.tolist(),
                            runs.length.tolist()):
        out[k:k + length] = values[i:i + length]
    out[np.isinf(out)] = np.nan  # inf is no data either
    return out


def place_on_grid(t_ns: np.ndarray, values: np.ndarray, nominal_ns: float, t0_ns: int, period_ns: int,
                  n: int) -> np.ndarray:
    """One signal on the grid ``t0_ns + k * period_ns``, ``k < n``; NaN where it has no data.

    ``nominal_ns`` is the signal's own nominal period (``spacing``): samples further apart
    than GAP_PERIODS of it are not joined.
    """
    rel = t_ns - t0_ns
    finite = np.isfinite(values)
    step = np.diff(rel)
    joined = (step <= GAP_PERIODS * nominal_ns) & finite[:-1] & finite[1:]
    on_rate = rel[0] % period_ns == 0 and not np.any(step % period_ns) and np.all(step[joined] == period_ns)
    del step  # memory: one signal's temporaries at a time
    out = np.full(n, np.nan)
    if on_rate:
        # On the grid at the grid rate: nothing between samples to interpolate.
        rel //= period_ns
        out[rel] = values
        out[rel[~finite]] = np.nan  # inf is no data either
        return out
    x = rel / period_ns  # exact for times on the grid (integers below 2**53)
    lo = np.ceil(x[:-1][joined]).astype(np.int64)
    hi = np.floor(x[1:][joined]).astype(np.int64) + 1
    cover = np.cumsum(np.bincount(lo, minlength=n + 1)[:n + 1] - np.bincount(hi, minlength=n + 1)[:n + 1])[:n] > 0
    on = finite & (x == np.round(x))
    cover[x[on].astype(np.int64)] = True
    k = np.flatnonzero(cover)
    out[k] = np.interp(k, x[finite], values[finite])
    return out


def align(path: str, series: dict[str, Series], rate_hz: float, metadata: dict[str, str] | None = None,
          constant_ok: Sequence[str] = ()) -> Recording:
    """Put recorded signals on one grid at ``rate_hz`` (module docstring); consumes ``series``.

    Raises
    ------
    FieldLogError
        For a signal with fewer than MIN_SAMPLES finite samples or without variance (unless
        named in ``constant_ok``), and for a grid far denser than the signals.
    """
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise FieldLogError(f"{path}: sample rate must be a positive number of Hz, not {rate_hz!r}")
    period = max(int(round(1e9 / rate_hz)), 1)
    for name, s in series.items():
        finite = np.isfinite(s.values)
        count = int(np.count_nonzero(finite))
        if count < MIN_SAMPLES:
            raise FieldLogError(f"{path}: {name}: too few samples ({count} finite of {s.values.size})")
        low = np.min(s.values, where=finite, initial=np.inf)
        if name not in constant_ok and low == np.max(s.values, where=finite, initial=-np.inf):
            first, last = s.span()
            raise FieldLogError(f"{path}: {name}: constant signal (every sample is {low:g} from "
                                f"t_ns={first} to t_ns={last}): no variance to identify from")
    t0 = min(s.span()[0] for s in series.values())
    n = (max(s.span()[1] for s in series.values()) - t0) // period + 1
    most = max(s.values.size for s in series.values())
    if n > 4 * most + 16:
        raise FieldLogError(f"{path}: a {rate_hz:g} Hz grid from t_ns={t0} needs {n} samples for signals of at "
                            f"most {most}: the rate is far above the signals' rate, or a time is far off")
    signals, issues = {}, []
    for name in list(series):
        s = series.pop(name)  # free each recorded signal (and its times) once it is on the grid
        where = f"{path}: {name}"
        runs = _block_runs(s)
        if runs is not None and runs.period == period and not np.any((runs.t_start - t0) % period):
            # The native format's usual case: no sample times needed (speed and memory).
            ends = runs.t_start + (runs.length - 1) * period
            issues += _report(where, list(zip(ends[:-1].tolist(), runs.t_start[1:].tolist())),
                              [(b - a, runs.time_of(a), runs.time_of(b - 1)) for a, b in nonfinite_runs(s.values)], t0)
            signals[name] = _place_runs(runs, s.values, t0, n)
            continue
        t = s.t_ns
        nominal, gaps = spacing(t)
        issues += series_issues(where, t, s.values, gaps, t0)
        signals[name] = place_on_grid(t, s.values, nominal, t0, period, n)
        del s, t
    usable = np.logical_and.reduce([np.isfinite(v) for v in signals.values()])
    return Recording(path, 1e9 / period, t0, signals, _runs(usable), dict(metadata or {}), issues)


def read_signals(path: str | os.PathLike, selectors: Sequence[str], rate_hz: float | None = None, *,
                 progress: Progress | None = None, limits: DecodeLimits | None = None,
                 constant_ok: Sequence[str] = (), optional: Sequence[str] = ()) -> Recording:
    """Read signals of a field log onto one uniform grid.

    Grid sample ``k`` is at ``t0_ns + k * round(1e9 / rate_hz)`` ns; each signal is placed
    on it by linear interpolation between joined samples only, never across a gap or a
    NaN/inf sample (module docstring).

    Parameters
    ----------
    path : str or path-like
        The MCAP file.
    selectors : sequence of str
        ``TOPIC``, ``TOPIC:FIELD`` or ``TOPIC:FIELD[NAME]``; the first is the input signal.
        ``Recording.signals`` is keyed by their canonical text (``str(parse_selector(s))``).
    rate_hz : float, optional
        Grid rate; ``None`` takes the metadata's ``sample_rate_hz``, else the first
        signal's median sample rate.
    progress : callable, optional
        Called with (fraction done, stage).
    limits : DecodeLimits, optional
        How much the log's chunks may decompress to (``fieldlogs.reader``); default: from
        the environment.
    constant_ok : sequence of str
        Selectors that may be constant: the command of an axis held still while another is
        tested (the caller decides whether any log excites it).
    optional : sequence of str
        Selectors that may be absent from the log (an axis's command a one-axis test did not
        record): left out of ``Recording.signals`` instead of an error.

    Returns
    -------
    Recording
        The signals on the grid, the segments where all are finite, the log's metadata,
        and one issue line per gap or NaN/inf run.

    Raises
    ------
    FieldLogError
        Damaged file, chunks that decompress beyond ``limits``, selector naming no signal (the
        message lists the topics), constant or too short signal, bad ``sample_rate_hz``.

    Examples
    --------
    A 100 Hz log whose encoder lost three samples: the grid keeps them as NaN and the
    segments stop around them.

    >>> import pathlib, tempfile
    >>> import numpy as np
    >>> from fieldlogs import read_signals, write_log
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "bench.mcap"
    >>> t = np.arange(50) / 100.0
    >>> encoder = np.sin(2 * np.pi * t)
    >>> encoder[20:23] = np.nan
    >>> write_log(path, {"/az/rate_cmd": (0, 10_000_000, np.cos(2 * np.pi * t)),
    ...                  "/az/encoder": (0, 10_000_000, encoder)}, metadata={"sample_rate_hz": "100"})
    >>> rec = read_signals(path, ["/az/rate_cmd", "/az/encoder"])
    >>> rec.rate_hz, list(rec.signals), rec.segments
    (100.0, ['/az/rate_cmd', '/az/encoder'], [(0, 20), (23, 50)])
    >>> rec.issues
    ['...bench.mcap: /az/encoder: 3 NaN/inf samples from t=0.2 s to t=0.22 s (excluded)']
    """
    path = os.fspath(path)
    sels = list(dict.fromkeys(parse_selector(s) for s in selectors))
    if not sels:
        raise FieldLogError(f"{path}: no signals selected")
    scan = scan_log(path, sels, progress=scaled(progress, 0.0, 0.9), limits=limits)
    series = {}
    absent_ok = {str(parse_selector(c)) for c in optional}
    for sel in sels:
        key = str(sel)
        if key not in scan.series and key in absent_ok:
            continue
        if key not in scan.series:
            topics = {c.topic for c in scan.channels.values()}
            if sel.topic in scan.undecoded:
                why = scan.undecoded[sel.topic]
            elif sel.topic in topics:
                why = f"topic {sel.topic} has no messages"
            else:
                why = f"no topic {sel.topic}; topics: {scan.topics()}"
            raise FieldLogError(f"{path}: selector '{key}' names no signal: {why}")
        series[key] = scan.series.pop(key)
    if rate_hz is None and "sample_rate_hz" in scan.metadata:
        text = scan.metadata["sample_rate_hz"]
        try:
            rate_hz = float(text)
        except ValueError:
            raise FieldLogError(f"{path}: metadata sample_rate_hz={text!r} is not a number") from None
    if rate_hz is None:
        first = series[str(sels[0])]
        period, _ = spacing(first.t_ns)
        if period <= 0:
            raise FieldLogError(f"{path}: {sels[0]}: cannot tell its rate from {first.t_ns.size} samples "
                                f"(median spacing {period:g} ns); give the rate")
        rate_hz = 1e9 / period
    if progress is not None:
        progress(0.9, "aligning")
    rec = align(path, series, rate_hz, scan.metadata, {str(parse_selector(c)) for c in constant_ok})
    if progress is not None:
        progress(1.0, "done")
    return rec
