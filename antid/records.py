"""Records: the gap-free stretches of (input, output) samples that identification and
validation work on, their splits, and records of equal length processed as one array.

A record is a pair (u, y) of equal-length arrays cut from one segment of a log (a log's
gaps split it into segments; ``fieldlogs.Recording.segments``). A held-out split cuts the
records into blocks of one length (:func:`split_records`): their DFTs, filters and
simulations are one numpy call on a (records × samples) array (:func:`map_by_length`)
instead of a Python call per block.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np
import scipy.fft

from antid.errors import AntidError

#: (u, y) pairs of equal-length arrays, in time order.
Records = list[tuple[np.ndarray, np.ndarray]]


def by_length(lengths: Iterable[int]) -> list[list[int]]:
    """Indices of the records of each length, the lengths in order of first appearance."""
    groups: dict[int, list[int]] = {}
    for i, n in enumerate(lengths):
        groups.setdefault(n, []).append(i)
    return list(groups.values())


def map_by_length(fn: Callable, *records: Sequence[np.ndarray]) -> list:
    """``fn`` applied once per length to the records of that length stacked (records × …; one
    sequence of records per argument), its output's rows given back one per record, in the
    records' order; a tuple output gives a tuple per record."""
    out: list = [None] * len(records[0])
    for idx in by_length(len(r) for r in records[0]):
        res = fn(*(np.array([seq[i] for i in idx]) for seq in records))
        for k, i in enumerate(idx):
            out[i] = tuple(x[k] for x in res) if isinstance(res, tuple) else res[k]
    return out


def lagged_products(a: Sequence[np.ndarray], b: Sequence[np.ndarray], max_lag: int) -> np.ndarray:
    """S[M + τ] = Σ_records Σ_k a[k + τ] b[k]ᵀ for τ = −M..M (M = ``max_lag``), k over each record's
    overlap: records (samples × channels) of a and b pairwise of one length; shape (2M + 1, p_a, p_b).

    By FFT, the records of a length at once: with both zero-padded to n ≥ N + M, the inverse
    transform of A·conj(B) is the lagged sum at τ (n + τ for τ < 0) without wrap-around; its
    rounding is ε log n · ‖a‖‖b‖, against one dot product per lag and record in a loop."""
    p_a, p_b = np.shape(a[0])[1], np.shape(b[0])[1]
    out = np.zeros((2 * max_lag + 1, p_a, p_b))
    lags = np.arange(-max_lag, max_lag + 1)
    for idx in by_length(len(x) for x in a):
        A, B = np.array([a[i] for i in idx], float), np.array([b[i] for i in idx], float)
        n = scipy.fft.next_fast_len(A.shape[1] + max_lag, real=True)
        FA, FB = np.fft.rfft(A, n, axis=1), np.fft.rfft(B, n, axis=1)
        S = np.fft.irfft(np.einsum("rfi,rfj->fij", FA, FB.conj()), n, axis=0)
        out += S[lags % n]
    return out


def auto_split_mode(metadata: dict[str, str]) -> str:
    """``interleaved`` for a swept (chirp) test — its tail holds only the top of the band —, else ``tail``."""
    return "interleaved" if (metadata or {}).get("excitation") == "chirp" else "tail"


def split_records(records: Records, split: float, mode: str, blocks: int = 10, min_len: int = 256
                  ) -> tuple[Records, Records, str]:
    """Training and validation records from ``records`` ((u, y) pairs in time order).

    ``tail``: the first ``split`` of all samples train, the rest validate. ``interleaved``:
    the timeline is cut into ``blocks`` equal blocks, the first ``split`` of each trains and
    the rest validates — for swept (chirp) tests, where a tail would hold only the top of
    the band. Parts shorter than ``min_len`` samples are dropped.
    """
    if not 0 < split < 1:
        raise AntidError(f"split must be a fraction between 0 and 1, got {split}")
    if mode not in ("tail", "interleaved"):
        raise AntidError(f"unknown split mode {mode!r}; choose tail or interleaved")
    total = sum(len(u) for u, _ in records)
    nb = 1 if mode == "tail" else blocks
    edges = np.linspace(0, total, nb + 1)
    starts = np.concatenate([np.arange(edges[i], edges[i] + split * (edges[i + 1] - edges[i])) for i in range(nb)])
    is_val = np.ones(total, dtype=bool)
    is_val[starts.astype(int)] = False
    train: Records = []
    val: Records = []
    offset = 0
    for u, y in records:
        m = is_val[offset:offset + len(u)]
        cuts = np.flatnonzero(np.diff(m.astype(int))) + 1
        for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(u)]):
            if b - a >= min_len:
                (val if m[a] else train).append((u[a:b], y[a:b]))
        offset += len(u)
    desc = (f"last {100 * (1 - split):.0f} % of the log" if mode == "tail"
            else f"interleaved: last {100 * (1 - split):.0f} % of each of {blocks} blocks")
    if not train or not val:
        raise AntidError(f"log too short to split ({total} samples): no {'training' if not train else 'validation'} "
                         f"record of at least {min_len} samples")
    return train, val, desc
