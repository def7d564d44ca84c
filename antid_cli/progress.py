"""The commands' stderr progress bar: shown on a terminal only, never in pipes or CI logs."""
from __future__ import annotations

import sys

from fieldlogs.progress import Progress


def progress_bar(lo: float = 0.0, hi: float = 1.0) -> Progress | None:
    """A ``progress(fraction, message)`` callback drawing one line on stderr, or None off a TTY.

    ``lo``/``hi`` map the callback's 0..1 onto a part of the bar, so that the stages of a
    command (simulate, then write) fill one bar.
    """
    if not sys.stderr.isatty():
        return None

    def show(fraction: float, message: str) -> None:
        f = min(1.0, max(0.0, lo + (hi - lo) * fraction))
        filled = int(30 * f)
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {100 * f:5.1f}% {message[:32]:<32}")
        if f >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show
