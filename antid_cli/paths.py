"""Output paths checked before a command does its work: an error found after minutes of
identification, or after the model is written and only its plot fails, leaves the user
with nothing, or with half of what was asked."""
from __future__ import annotations

import os
from collections.abc import Iterable

from antid.errors import AntidError


def check_outputs(outputs: Iterable[str | os.PathLike | None], inputs: Iterable[str | os.PathLike] = (),
                  plots: Iterable[str | os.PathLike | None] = ()) -> None:
    """Raise AntidError unless every given output (and plot) can be written as a file of its own.

    Refused: a missing or unwritable directory; an existing path that is not a regular file (a
    directory, a device: the atomic write by rename would replace it); a path naming one of
    ``inputs`` that are files (``-o`` on the log being identified would overwrite it; a built-in
    antenna's name is no file) or another output; a plot in a format matplotlib cannot write.
    Symbolic links are followed, here as when writing (``fieldlogs.atomic_output``).
    """
    plots = [p for p in plots if p is not None]
    if plots:
        from matplotlib.backend_bases import FigureCanvasBase
        formats = FigureCanvasBase.get_supported_filetypes()
        for p in plots:
            ext = os.path.splitext(os.fspath(p))[1].lstrip(".").lower()
            if ext and ext not in formats:
                raise AntidError(f"{p}: cannot write plots as .{ext} (use one of {', '.join(sorted(formats))})")
    outputs = [*outputs, *plots]
    seen: dict[str, str] = {}
    ins = {os.path.realpath(p): str(p) for p in inputs if os.path.isfile(p)}
    for out in outputs:
        if out is None:
            continue
        real = os.path.realpath(out)
        parent = os.path.dirname(real) or "."
        if not os.path.isdir(parent):
            raise AntidError(f"{out}: directory {os.path.dirname(os.fspath(out)) or '.'} does not exist")
        if not os.access(parent, os.W_OK):
            raise AntidError(f"{out}: directory {os.path.dirname(os.fspath(out)) or '.'} is not writable")
        if os.path.exists(real) and not os.path.isfile(real):
            raise AntidError(f"{out}: exists and is not a regular file")
        if real in ins:
            raise AntidError(f"{out}: would overwrite the input {ins[real]}")
        if real in seen:
            raise AntidError(f"{out}: named for two outputs")
        seen[real] = str(out)
