"""The measured frequency response of a model's log, for the page's Bode overlay.

H1 (Welch) of every output over every input of the model (``antid.identification.frf.
estimate_frf`` on the log's gap-free segments), the same estimate identification starts
from. For a model of several inputs each element is the single-input H1 of that pair,
which is the MIMO estimate when the inputs were excited one at a time (one log per input)
and biased where they were excited together. Lines are thinned to at most ``max_points``,
spaced evenly in log frequency, for drawing.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import fieldlogs
from antid.errors import AntidError
from antid.lru import LRUCache

__all__ = ["MIN_SEGMENT", "measured_frf", "thin_log"]

MIN_SEGMENT = 512           # samples: two Welch windows of the estimator's least length
_cache: LRUCache[dict[str, Any]] = LRUCache(32)   # keyed by the log's SHA-256: content-addressed, never stale


def thin_log(f: np.ndarray, max_points: int) -> np.ndarray:
    """Indices of at most ``max_points`` lines of ``f`` (ascending, > 0), evenly spaced in log f.

    Parameters
    ----------
    f : numpy.ndarray
        Ascending positive frequencies.
    max_points : int
        How many to keep at most.

    Returns
    -------
    numpy.ndarray of int
        The indices kept, ascending, each once; the first and last line always.

    Examples
    --------
    >>> import numpy as np
    >>> thin_log(np.arange(1.0, 11.0), 100).tolist()        # fewer lines than asked: all of them
    [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
    >>> thin_log(np.arange(1.0, 1001.0), 4).tolist()         # 1, 10, 100, 1000 Hz
    [0, 9, 99, 999]
    """
    if len(f) <= max_points:
        return np.arange(len(f))
    targets = np.geomspace(f[0], f[-1], max_points)
    idx = np.clip(np.searchsorted(f, targets), 0, len(f) - 1)
    nearer = np.where((idx > 0) & (np.abs(f[np.maximum(idx - 1, 0)] - targets) < np.abs(f[idx] - targets)),
                      idx - 1, idx)
    return np.unique(nearer)


def _finite(x: np.ndarray) -> list[float | None]:
    return [float(v) if np.isfinite(v) else None for v in x]


def measured_frf(path: str | Path, sha256: str, inputs: Sequence[str], outputs: Sequence[str],
                 max_points: int = 1000) -> dict[str, Any]:
    """H1 of each output over each input of the log at ``path`` (module docstring).

    Parameters
    ----------
    path : str or Path
        The log (its bytes already checked against ``sha256``).
    sha256 : str
        Its SHA-256: the cache key.
    inputs, outputs : sequence of str
        Selectors, in the model's channel order.
    max_points : int
        Lines kept at most.

    Returns
    -------
    dict
        ``frequency_hz``, ``H`` ([output][input] of ``{"re", "im"}``), ``coherence``
        ([output][input] lists), ``band_hz`` (the first element's excited band), ``method``.

    Raises
    ------
    AntidError
        A selector the log lacks, no gap-free segment long enough, no excitation (one line,
        from the reader or the estimator).
    """
    key = (sha256, tuple(inputs), tuple(outputs), max_points)
    hit = _cache.get(key)
    if hit is not None:
        return hit
    # the FRF estimator's scipy.signal is half the web process's start-up: loaded when first asked
    from antid.identification.frf import estimate_frf

    if not inputs or not outputs:
        raise AntidError("the model names no input or output signal")
    rec = fieldlogs.read_signals(str(path), list(dict.fromkeys([*inputs, *outputs])))
    segs = rec.segment_arrays(MIN_SEGMENT)
    if not segs:
        raise AntidError(f"{rec.path}: no gap-free segment of {MIN_SEGMENT} samples for an FRF")
    names = {s: str(fieldlogs.parse_selector(s)) for s in [*inputs, *outputs]}
    frfs = [[estimate_frf([g[names[u]] for g in segs], [g[names[y]] for g in segs], rec.rate_hz)
             for u in inputs] for y in outputs]
    f = frfs[0][0].f
    keep = thin_log(f, max_points)
    out = {"frequency_hz": f[keep].tolist(),
           "H": [[{"re": _finite(e.H[keep].real), "im": _finite(e.H[keep].imag)} for e in row] for row in frfs],
           "coherence": [[e.coherence[keep].tolist() for e in row] for row in frfs],
           "band_hz": [float(frfs[0][0].band[0]), float(frfs[0][0].band[1])],
           "method": f"H1 (Welch, {frfs[0][0].n_averages} averages) per input-output pair"}
    _cache.put(key, out)
    return out
