"""Records of equal length, processed as one stacked array.

A held-out split cuts a log into blocks of one length (``antid.validation.verdict.split_pieces``):
their DFTs, filters and simulations are one numpy call on a (records × samples) array
instead of a Python call per block.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np
import scipy.fft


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
