"""The one error type of :mod:`fieldlogs`."""
from __future__ import annotations


class FieldLogError(ValueError):
    """A field log or a request on it is bad: one line naming file / topic / field / time.

    Raised for anything a user can cause: an empty, truncated, corrupt or non-MCAP file,
    a selector that names no signal, a constant signal, too few samples.  It is the only
    exception the reader lets escape; the CLI prints it as ``error: ...`` (exit 2).
    """

    def __init__(self, message: str) -> None:
        # Messages are built from file contents (topic names, decoder errors): keep one line.
        super().__init__(" ".join(str(message).split()))
