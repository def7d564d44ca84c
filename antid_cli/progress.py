"""The commands' progress bar on stderr (tqdm): shown on a terminal only, never in pipes or CI logs."""
from __future__ import annotations

import sys

from fieldlogs.progress import Progress


def progress_bar() -> Progress | None:
    """A ``progress(fraction, message)`` callback drawing one tqdm bar on stderr, or None off a TTY.

    Returns
    -------
    callable or None
        The bar closes itself when the fraction reaches 1. Stages of one command share the
        bar through ``fieldlogs.progress.scaled``.
    """
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    bar = tqdm(total=1.0, file=sys.stderr, leave=True, dynamic_ncols=True,
               bar_format="{l_bar}{bar}| {elapsed}<{remaining}")

    def show(fraction: float, message: str) -> None:
        if bar.disable:
            return
        bar.n = min(1.0, max(0.0, fraction))
        bar.set_description_str(message[:32], refresh=False)
        bar.refresh()
        if bar.n >= 1.0:
            bar.close()

    return show
