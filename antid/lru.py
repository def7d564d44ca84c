"""A small thread-safe least-recently-used cache for factorisations computed once per system.

``antid.lti`` keeps the lifted operators of the systems it simulates and
``antid.validation.kalman`` the initial-state designs of the filters it runs: both key on
the bytes of a system's matrices, both may be used from several threads (the pipeline
validates on a second core while it refits), and both decide per value whether it is small
enough to keep. ``functools.lru_cache`` does neither the key nor the size test, so the
lookup and the insertion are separate calls here and the computation runs outside the lock.
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Hashable, Iterator
from typing import Generic, NamedTuple, TypeVar

V = TypeVar("V")


class CacheInfo(NamedTuple):
    """What :meth:`LRUCache.info` reports, as ``functools.lru_cache``'s ``cache_info()`` does.

    Attributes
    ----------
    hits, misses : int
        ``get`` calls that found a value, and that did not, since the cache was made or cleared.
    maxsize : int
        Values kept at most.
    currsize : int
        Values kept now.
    """

    hits: int
    misses: int
    maxsize: int
    currsize: int


class LRUCache(Generic[V]):
    """At most ``maxsize`` values by key, the least recently used dropped first.

    Every method takes the cache's lock, so one instance can serve several threads; a value
    computed by two threads at once is stored twice (the second replaces the first), which
    is harmless for values that depend on the key only.

    Parameters
    ----------
    maxsize : int
        Number of values kept.

    Examples
    --------
    >>> cache = LRUCache(2)
    >>> cache.put("a", 1); cache.put("b", 2); cache.get("a")
    1
    >>> cache.put("c", 3)          # "b" is now the least recently used
    >>> sorted(cache)
    ['a', 'c']
    >>> cache.info()
    CacheInfo(hits=1, misses=0, maxsize=2, currsize=2)
    """

    def __init__(self, maxsize: int):
        self.maxsize = int(maxsize)
        self._data: OrderedDict[Hashable, V] = OrderedDict()
        self._lock = threading.Lock()
        self._hits = self._misses = 0

    def get(self, key: Hashable) -> V | None:
        """The value stored under a key, which becomes the most recently used.

        Parameters
        ----------
        key : hashable

        Returns
        -------
        object or None
            None when nothing is stored under ``key``.
        """
        with self._lock:
            value = self._data.get(key)
            if value is not None:
                self._data.move_to_end(key)
                self._hits += 1
            else:
                self._misses += 1
            return value

    def put(self, key: Hashable, value: V) -> None:
        """Store a value, dropping the least recently used beyond ``maxsize``.

        Parameters
        ----------
        key : hashable
        value : object
            Not None (``get`` returns None for a miss).
        """
        with self._lock:
            self._data[key] = value
            while len(self._data) > self.maxsize:
                self._data.popitem(last=False)

    def pop(self, key: Hashable) -> V | None:
        """Remove the value stored under ``key`` and return it, or None if there was none; neither a
        hit nor a miss for :meth:`info`."""
        with self._lock:
            return self._data.pop(key, None)

    def clear(self) -> None:
        """Drop every value, and reset the counts of :meth:`info`."""
        with self._lock:
            self._data.clear()
            self._hits = self._misses = 0

    def info(self) -> CacheInfo:
        """The hits, misses and sizes of the cache.

        Returns
        -------
        CacheInfo
        """
        with self._lock:
            return CacheInfo(self._hits, self._misses, self.maxsize, len(self._data))

    def __len__(self) -> int:
        with self._lock:
            return len(self._data)

    def __iter__(self) -> Iterator[Hashable]:
        """The keys, least recently used first (a snapshot: the cache may change meanwhile)."""
        with self._lock:
            return iter(list(self._data))
