"""Records of equal length, processed as one stacked array.

A held-out split cuts a log into blocks of one length (``antid.validate.split_pieces``):
their DFTs, filters and simulations are one numpy call on a (records × samples) array
instead of a Python call per block.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np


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
