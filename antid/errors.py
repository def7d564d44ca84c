"""Errors a user can cause. Each carries a one-line message for ``error: ...``."""
from __future__ import annotations


class AntidError(ValueError):
    """Bad input, bad parameters or data that cannot support the requested model.

    The one error contract of antid: the message is one line naming the file, key, field
    or time at fault; the CLI prints it as ``error: ...`` (exit 2) and the service answers
    it with an HTTP 4xx. A ``ValueError``, so code that already catches bad values
    catches it too.

    Parameters
    ----------
    message : str
        What is wrong and where.

    Examples
    --------
    >>> from antid import AntidError, load_antenna
    >>> try:
    ...     load_antenna("nope")
    ... except AntidError as exc:
    ...     print(exc)
    nope: no such antenna (built-in: dsn34, dsn34-2axis, dsn70, dss26; or a .toml config file)
    >>> issubclass(AntidError, ValueError)
    True
    """


class IdentificationError(AntidError):
    """The data cannot give the requested model (too short, no excitation, ...).

    An :class:`AntidError`, raised by :func:`antid.identify` and :func:`antid.identify_logs`;
    the message says what the data lack and how much would do.

    Parameters
    ----------
    message : str
        What the data cannot give, and why.

    Examples
    --------
    One second of data is far too little for a model of the smallest size identified:

    >>> import numpy as np
    >>> from fieldlogs import Recording
    >>> from antid import AntidError, IdentificationError, identify
    >>> rng = np.random.default_rng(0)
    >>> rec = Recording("short.mcap", 100.0, 0, {"u": rng.standard_normal(100), "y": rng.standard_normal(100)},
    ...                 [(0, 100)], {}, [])
    >>> try:
    ...     identify([rec], "u", "y")
    ... except IdentificationError as exc:
    ...     print(exc)
    short.mcap: too few samples: no segment of u, y has the 320 samples a model of 7 states needs; the longest has 100
    >>> issubclass(IdentificationError, AntidError)
    True
    """
