"""Records of equal length, processed as one stacked array.

A held-out split cuts a log into blocks of one length (``antid.validate.split_pieces``):
their DFTs, filters and simulations are one numpy call on a (records × samples) array
instead of a Python call per block.
"""
from __future__ import annotations

from collections.abc import Iterable


def by_length(lengths: Iterable[int]) -> list[list[int]]:
    """Indices of the records of each length, the lengths in order of first appearance."""
    groups: dict[int, list[int]] = {}
    for i, n in enumerate(lengths):
        groups.setdefault(n, []).append(i)
    return list(groups.values())
