"""Plots of models, rendered in the helper processes (``service.offload``) and kept by model.

A model document never changes once written, so a plot is a function of the model's id and
the query: the PNGs are kept in an ``antid.lru.LRUCache`` (``PLOT_CACHE_SIZE`` plots, a few
tens of kB each), and concurrent requests for a plot not yet kept share one rendering
instead of queueing one each. A deleted model's plots are dropped (``forget``), and a
rendering that finishes after the delete is not kept.
"""
from __future__ import annotations

import threading
from collections.abc import Awaitable, Callable

from antid.lru import LRUCache

from .offload import Offload, Shared
from .response import render_bode

__all__ = ["BODE_POINTS", "PLOT_CACHE_SIZE", "Plots", "bode_key"]

PLOT_CACHE_SIZE = 256        # ~20 MB of 1 × 1 Bode plots at most; a matrix model's grid is a few times one
FORGOTTEN_SIZE = 4096        # ids of deleted models remembered against a late rendering (ids are never reused)
BODE_POINTS = 500            # frequencies of a Bode plot unless the query says (``n``)


def bode_key(model_id: str, fmin: float | None, fmax: float | None, n: int) -> tuple:
    """What a Bode plot is kept under: the model and the query (band in Hz, frequencies)."""
    return (model_id, "bode", fmin, fmax, n)


class Plots:
    """The kept plots and the renderings in flight.

    Parameters
    ----------
    offload : Offload
        Where plots are rendered.
    maxsize : int
        Plots kept.
    """

    def __init__(self, offload: Offload, maxsize: int = PLOT_CACHE_SIZE) -> None:
        self.offload = offload
        self.cache: LRUCache[bytes] = LRUCache(maxsize)
        self._forgotten: LRUCache[bool] = LRUCache(FORGOTTEN_SIZE)
        self._lock = threading.Lock()   # forget runs in the thread pool (the delete routes), the rest on the loop
        self._rendering: Shared[bytes] = Shared()

    async def bode(self, model_id: str, fmin: float | None, fmax: float | None, n: int,
                   document: Callable[[], Awaitable[bytes]]) -> bytes:
        """The Bode plot's PNG, kept or rendered.

        Parameters
        ----------
        model_id : str
            The model.
        fmin, fmax : float or None
            The band (Hz), as queried.
        n : int
            Frequencies.
        document : callable
            Returns the model's document as JSON (raising 404 if there is none); called only to render.

        Returns
        -------
        bytes
            The PNG.
        """
        key = bode_key(model_id, fmin, fmax, n)
        png = self.cache.get(key)
        if png is not None:
            return png
        return await self._rendering.run(key, lambda: self._render(key, document))

    async def _render(self, key: tuple, document: Callable[[], Awaitable[bytes]]) -> bytes:
        model_id, _, fmin, fmax, n = key
        doc = await document()
        png = await self.offload.run("the Bode plot", render_bode, doc, model_id, fmin, fmax, n)
        with self._lock:
            if self._forgotten.get(model_id) is None:
                self.cache.put(key, png)
        return png

    def forget(self, model_id: str) -> None:
        """Drop the plots of a deleted model (and keep none rendered for it from now on).

        Parameters
        ----------
        model_id : str
            The model.
        """
        with self._lock:
            self._forgotten.put(model_id, True)
            for key in self.cache:
                if key[0] == model_id:
                    self.cache.pop(key)

    def cancel(self) -> None:
        """Cancel the renderings in flight (at a stop)."""
        self._rendering.cancel()
