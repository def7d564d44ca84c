"""The progress callback every long operation of fieldlogs, antid and the service takes.

A callback ``progress(fraction, message)`` receives the fraction done (0..1) and what is
being done. It lives here, at the bottom of the data flow (fieldlogs → antid → service),
so that every layer speaks the same one.
"""
from __future__ import annotations

from collections.abc import Callable

__all__ = ["Progress", "report", "scaled"]

#: ``progress(fraction, message)``: fraction done in 0..1, and the stage.
Progress = Callable[[float, str], None]


def report(progress: Progress | None, fraction: float, message: str) -> None:
    """Call ``progress(fraction, message)`` unless ``progress`` is None.

    Parameters
    ----------
    progress : callable or None
        The callback.
    fraction : float
        Fraction done, 0..1.
    message : str
        The stage.
    """
    if progress is not None:
        progress(fraction, message)


def scaled(progress: Progress | None, lo: float, hi: float) -> Progress | None:
    """A callback that maps its 0..1 onto ``lo``..``hi`` of ``progress`` (a stage of a longer job).

    Parameters
    ----------
    progress : callable or None
        The callback of the whole job.
    lo, hi : float
        The part of it this stage fills.

    Returns
    -------
    callable or None
        None when ``progress`` is None.

    Examples
    --------
    >>> from fieldlogs.progress import scaled
    >>> seen = []
    >>> half = scaled(lambda f, m: seen.append((f, m)), 0.5, 1.0)
    >>> half(0.5, "refining")
    >>> seen
    [(0.75, 'refining')]
    """
    if progress is None:
        return None
    return lambda fraction, message: progress(lo + (hi - lo) * fraction, message)
