"""The one error type of :mod:`fieldlogs`."""
from __future__ import annotations


class FieldLogError(ValueError):
    """A field log or a request on it is bad: one line naming file / topic / field / time.

    Raised for anything a user can cause: an empty, truncated, corrupt or non-MCAP file,
    a selector that names no signal, a constant signal, too few samples.  It is the only
    exception the reader lets escape; the CLI prints it as ``error: ...`` (exit 2).

    A ``ValueError``, so code that already catches bad values catches it too.

    Parameters
    ----------
    message : str
        What is wrong, starting with the file; newlines and runs of blanks become one
        space, so the message is always one line.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from fieldlogs import FieldLogError, read_signals
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "notes.mcap"
    >>> _ = path.write_bytes(b"hello")
    >>> try:
    ...     read_signals(path, ["/az/encoder"])
    ... except FieldLogError as exc:
    ...     print(str(exc).split(": ", 1)[1])           # after the file name
    not an MCAP file (starts with b'hello')
    >>> str(FieldLogError("log.mcap: topic /az/encoder:\\n  no messages"))
    'log.mcap: topic /az/encoder: no messages'
    """

    def __init__(self, message: str) -> None:
        # Messages are built from file contents (topic names, decoder errors): keep one line.
        super().__init__(" ".join(str(message).split()))
