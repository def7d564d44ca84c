"""Legacy measurements (CSV, whitespace tables, MATLAB .mat v5) into the native field log.

Table forms
-----------
* ``.mat`` (MATLAB v4/v5/v7, read by ``scipy.io.loadmat``): every real numeric variable
  of N x 1 or 1 x N samples is a column; N is the length of the (first) input.  A 2-D
  variable of k > 1 signals is k columns ``NAME[0]`` .. ``NAME[k-1]``; its samples run
  along its longer axis (N x k, or k x N saved a row per signal: a recording has more
  samples than signals), and a square one is refused, since either reading could be
  meant.  Every column written must have N samples, so a matrix read the wrong way
  round (more signals than samples) fails that check, named, rather than importing;
  only one that holds the first input itself sets N by the rule.  1 x 1 real scalars go
  into the metadata as ``mat:<name>`` (e.g. a gain stored beside the data).  Anything else (3-D
  arrays, text, cells, structs, objects, sparse or complex matrices), and, when every
  column is written, columns of another length than N (a reference period, say), is not
  imported: an error naming it if it was asked for, else listed with the reason as
  ``skipped:<name>`` metadata.  MATLAB v7.3 (HDF5) is refused.
* Text (``.csv``, ``.txt``, ``.dat``, anything else, read by ``numpy.loadtxt``): one row per
  sample; the delimiter is ``,`` or ``;`` if the first line has one, else runs of white
  space (tabs included).  Without ``columns`` the first line is the header naming the columns;
  with ``columns`` (``antid import --columns u,y``) the file has no header and the names
  are given in column order.

Every column ``NAME`` becomes topic ``/NAME`` of the log, sampled at ``rate_hz`` from
``t0_ns``; the ``antid.test`` metadata gets ``input`` / ``output`` selectors (comma lists
when there are several: ``/u[0],/u[1]``) and ``sample_rate_hz``.
"""
from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import scipy.io

from fieldlogs.errors import FieldLogError
from fieldlogs.selectors import parse_selectors
from fieldlogs.writer import atomic_output, write_log

# a name that makes topic /NAME a plain selector; [K] only as a matrix column's index
_NAME = re.compile(r"^[^\s:\[\]]+(?:\[\d+\])?$")
#: metadata key prefix of a source variable that was not imported, with the reason
SKIPPED = "skipped:"
_MATRIX_COLUMN = re.compile(r"\[\d+\]$")   # the [K] of column K of a matrix


def _mat_columns(path: str) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    try:
        data = scipy.io.loadmat(path)
    except NotImplementedError:
        raise FieldLogError(f"{path}: MATLAB v7.3 (HDF5) files are not supported; save with -v7") from None
    except (ValueError, TypeError, OSError, EOFError, KeyError, IndexError, OverflowError) as exc:
        raise FieldLogError(f"{path}: not a readable MATLAB .mat file: {exc}") from None
    columns, metadata = {}, {}
    for name, value in data.items():
        if name.startswith("__"):
            continue
        reason = _not_signals(value)
        if reason:
            metadata[f"{SKIPPED}{name}"] = reason
        elif value.size == 1:
            metadata[f"mat:{name}"] = repr(float(value.ravel()[0]))
        elif 1 in value.shape:
            columns[name] = value.ravel().astype(np.float64)
        else:  # samples along the longer axis: N x k, or k x N saved a row per signal
            signals = value if value.shape[0] > value.shape[1] else value.T
            columns.update((f"{name}[{j}]", signals[:, j].astype(np.float64)) for j in range(signals.shape[1]))
    return columns, metadata


def _not_signals(value) -> str | None:
    """Why a .mat variable is neither a scalar nor signals; None when it is."""
    if isinstance(value, (scipy.io.matlab.MatlabOpaque, scipy.io.matlab.MatlabFunction,
                          scipy.io.matlab.MatlabObject)):
        return "a MATLAB object"
    if not isinstance(value, np.ndarray):
        return f"a {type(value).__name__}: save it as a full numeric array"
    kind = value.dtype.kind
    reason = ("a struct" if value.dtype.names else "a cell array" if kind == "O" else "text" if kind in "US"
              else "complex" if kind == "c" else None if kind in "biuf" else f"of type {value.dtype}")
    if reason is None and value.size == 0:
        reason = "empty"
    elif reason is None and value.ndim != 2:
        reason = f"a {' x '.join(map(str, value.shape))} array: signals are vectors or 2-D matrices"
    elif reason is None and value.size > 1 and value.shape[0] == value.shape[1]:
        reason = f"a square {value.shape[0]} x {value.shape[1]} matrix: which axis holds the samples?"
    return reason


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _text_columns(path: str, columns: Sequence[str] | None) -> dict[str, np.ndarray]:
    try:
        with open(path, encoding="utf-8-sig") as f:
            first = f.readline()
    except (OSError, UnicodeDecodeError) as exc:
        raise FieldLogError(f"{path}: cannot read as text: {exc}") from None
    delimiter = next((d for d in (",", ";") if d in first), None)
    header = first.split(delimiter) if delimiter else first.split()
    names = list(columns) if columns else [h.strip().strip('"') for h in header]
    if not columns and all(_is_float(h) for h in names):
        raise FieldLogError(f"{path}: the first line holds numbers, not column names: name the columns (--columns u,y)")
    try:
        table = np.loadtxt(path, delimiter=delimiter, skiprows=0 if columns else 1, ndmin=2, encoding="utf-8-sig")
    except ValueError as exc:
        hint = " (with --columns the file has no header line)" if columns else ""
        raise FieldLogError(f"{path}: not a numeric table{hint}: {exc}") from None
    if table.shape[1] != len(names):
        raise FieldLogError(f"{path}: {table.shape[1]} columns but {len(names)} names ({', '.join(names)})")
    return {name: table[:, k].copy() for k, name in enumerate(names)}


def load_table(path: str | os.PathLike, columns: Sequence[str] | None = None
               ) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Columns of a legacy file (module docstring) and the metadata it carries.

    Returns
    -------
    columns : dict
        Column name -> float64 samples, in file order.
    metadata : dict
        ``mat:<name>`` for scalars of a .mat file, ``skipped:<name>`` (the reason) for its
        variables that are neither scalars nor signals; empty for text.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FieldLogError(f"{path}: no such file")
    if Path(path).suffix.lower() == ".mat":
        if columns:
            raise FieldLogError(f"{path}: --columns is for headerless text tables; .mat variables have names")
        return _mat_columns(path)
    return _text_columns(path, columns), {}


#: .mat scalars that state the rows' sample rate (Hz) or sample time (s), by name
RATE_NAMES = ("fs", "Fs", "FS", "fsamp", "sample_rate", "sample_rate_hz", "srate")
PERIOD_NAMES = ("Ts", "ts", "dt", "DT", "sample_time", "sample_time_s")
#: time columns whose steps give the rate
TIME_NAMES = ("t", "time", "Time", "t_s")
#: relative disagreement between a given rate and the file's own above which the import refuses
RATE_TOLERANCE = 1e-3


def file_rate(columns: Mapping[str, np.ndarray], metadata: Mapping[str, str]) -> tuple[float, str] | None:
    """The sample rate a legacy file states itself, and where it states it.

    A ``.mat`` scalar named like a rate (``fs``, ``Fs``, …: Hz) or a sample time (``Ts``,
    ``dt``, …: s), else a time column (``t``, ``time``) whose steps are uniform to 1 %.

    Parameters
    ----------
    columns : mapping
        The file's columns (:func:`load_table`).
    metadata : mapping
        Its ``mat:<name>`` scalars.

    Returns
    -------
    (float, str) or None
        Hz and the variable it came from; None when the file states no rate.

    Examples
    --------
    >>> import numpy as np
    >>> from fieldlogs.legacy import file_rate
    >>> file_rate({}, {"mat:fs": "2500.0"})
    (2500.0, 'variable fs')
    >>> file_rate({"t": np.arange(5) * 0.01}, {})
    (100.0, 'time column t')
    >>> file_rate({"u": np.zeros(5)}, {}) is None
    True
    """
    for name in RATE_NAMES + PERIOD_NAMES:
        value = metadata.get(f"mat:{name}")
        if value is not None and float(value) > 0:
            hz = float(value) if name in RATE_NAMES else 1.0 / float(value)
            return hz, f"variable {name}"
    for name in TIME_NAMES:
        t = columns.get(name)
        if t is not None and t.size >= 3:
            steps = np.diff(t)
            step = float(np.median(steps))
            if step > 0 and np.all(np.abs(steps - step) <= 0.01 * step):
                return float(round(1.0 / step, 9)), f"time column {name}"
    return None


def import_legacy(src: str | os.PathLike, dest: str | os.PathLike, *, rate_hz: float | None,
                  input: str | Sequence[str], output: str | Sequence[str], signals: Sequence[str] | None = None,
                  columns: Sequence[str] | None = None, metadata: Mapping[str, str] | None = None, t0_ns: int = 0,
                  compression: str = "zstd", force_rate: bool = False) -> dict[str, np.ndarray]:
    """Write a legacy file's columns as a native field log.

    Parameters
    ----------
    src, dest
        Legacy file; MCAP file to write.
    rate_hz
        Sample rate of the rows; None takes the file's own (:func:`file_rate`). A rate that
        contradicts the file's own is refused unless ``force_rate``.
    input, output
        Column names of the excitation and the response, each one name, a comma list or a
        sequence of names (``"u[0],u[1]"``: two columns of matrix ``u``); metadata
        ``input=/U1,/U2``, ``output=/Y``. Each must have the first input's length.
    signals
        Further columns to write; ``None`` writes every column of the first input's length
        and lists the others, with the reason, as ``skipped:NAME`` metadata.
    columns
        Names of a headerless text table's columns, in order.
    metadata
        Further ``antid.test`` entries (they override the file's ``mat:`` scalars).
    t0_ns
        Time of the first row.
    force_rate
        Write ``rate_hz`` even where the file states another rate.

    Returns
    -------
    dict
        The columns written, name -> samples.

    Raises
    ------
    FieldLogError
        One line naming the file and the column or variable: no such column, a variable
        that cannot be imported (named with the reason), columns of other lengths than the
        first input's, a name given twice or as both input and output, a bad rate.
    """
    table, found = load_table(src, columns)
    src = os.fspath(src)
    rate_hz = _rate(src, rate_hz, file_rate(table, found), force_rate)
    ins, outs = parse_selectors(input, output, where=f"{src}: ")
    if not ins or not outs:
        raise FieldLogError(f"{src}: name the {'input' if not ins else 'output'} column")
    chosen, skipped = _choose(src, table, found, [*ins, *outs], signals)
    period = int(round(1e9 / rate_hz))
    meta = {**found, **skipped, "input": ",".join(f"/{name}" for name in ins),
            "output": ",".join(f"/{name}" for name in outs), "sample_rate_hz": f"{rate_hz:g}", **(metadata or {})}
    with atomic_output(dest) as tmp:
        write_log(tmp, {f"/{name}": (int(t0_ns), period, v) for name, v in chosen.items()}, meta,
                  compression=compression)
    return chosen


def _choose(src: str, table: Mapping[str, np.ndarray], found: Mapping[str, str], named: list[str],
            signals: Sequence[str] | None) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The columns to write (the inputs and outputs ``named`` first), and the ``skipped:`` entries
    of the columns ``signals=None`` would write but whose length is not the first input's."""
    wanted = list(dict.fromkeys([*named, *(table if signals is None else signals)]))
    for name in wanted:
        if name in table:
            continue
        if f"{SKIPPED}{name}" in found:
            raise FieldLogError(f"{src}: variable {name!r} cannot be imported: {found[SKIPPED + name]}")
        if f"mat:{name}" in found:
            raise FieldLogError(f"{src}: variable {name!r} is a scalar (written as metadata mat:{name}), not a signal")
        k = sum(1 for c in table if _MATRIX_COLUMN.sub("", c) == name and c != name)
        if k:
            raise FieldLogError(f"{src}: variable {name!r} is a matrix of {k} signals: name its columns "
                                f"{name}[0] to {name}[{k - 1}]")
        raise FieldLogError(f"{src}: no column {name!r}; columns: {', '.join(table) or 'none'}")
    n = table[named[0]].size
    chosen, skipped = {}, {}
    for name in wanted:
        size = table[name].size
        if size != n and signals is None and name not in named:
            variable = _MATRIX_COLUMN.sub("", name)   # a matrix is listed once, not once a column
            skipped[f"{SKIPPED}{variable}"] = (f"{size} samples, the input {named[0]!r} has {n}"
                                               + ("; a matrix's samples run along its longer axis"
                                                  if variable != name else ""))
            continue
        if size != n:
            raise FieldLogError(f"{src}: column {name!r} has {size} samples, {named[0]!r} has {n}: the signals of "
                                f"one log share one length and rate")
        if not _NAME.match(name):
            raise FieldLogError(f"{src}: column name {name!r} cannot be a topic (no spaces or ':', and '[]' only "
                                f"around a column index); name the columns with --columns")
        chosen[name] = table[name]
    return chosen, skipped


def _rate(src: str, given: float | None, stated: tuple[float, str] | None, force: bool) -> float:
    """The rate to write: the given one, checked against the file's own, or the file's."""
    if given is None:
        if stated is None:
            raise FieldLogError(f"{src}: the file states no sample rate (no fs/Ts variable or time column): "
                                f"give --rate")
        return stated[0]
    if not (np.isfinite(given) and given > 0):
        raise FieldLogError(f"--rate must be a positive number of Hz, not {given!r}")
    if stated is not None and not force and abs(given / stated[0] - 1) > RATE_TOLERANCE:
        raise FieldLogError(f"{src}: --rate {given:g} Hz contradicts the file's own {stated[0]:g} Hz "
                            f"({stated[1]}); leave --rate out, or give --force-rate")
    return float(given)
