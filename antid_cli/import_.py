"""``antid import FILE [--rate HZ] --input NAME[,NAME...] --output NAME[,NAME...] -o LOG.mcap``: legacy data to a
field log.

Write the columns of a CSV / whitespace text table / MATLAB .mat (v5/v7) file as a native
field log: column NAME becomes topic /NAME at --rate (default: the file's own fs/Ts variable
or time column; a --rate that contradicts it needs --force-rate); --input and --output become the
antid.test selectors. A text file's first line names its columns, unless --columns does (for
headerless tables such as DaISy .dat files). A .mat matrix of k signals is the columns
NAME[0] .. NAME[k-1] (--input 'u[0],u[1]'); its samples run along its longer axis. Variables
that cannot be imported, or have another length than the input, are listed with the reason.
"""
from __future__ import annotations

import argparse

from antid_cli import add_command, add_selector_flags, selector_values
from antid_cli.paths import check_outputs


def _meta(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"--meta wants key=value, not {text!r}")
    return key, value


def register(subparsers) -> None:
    p = add_command(
        subparsers, "import", run,
        help="legacy measurements (CSV, text table, MATLAB .mat) into the field-log format",
        description=__doc__.partition("\n\n")[2])
    p.add_argument("file", metavar="FILE")
    p.add_argument("--rate", type=float, metavar="HZ",
                   help="sample rate of the rows (default: the file's own fs/Ts variable or time column)")
    p.add_argument("--force-rate", action="store_true",
                   help="write --rate even where it contradicts the file's own rate")
    add_selector_flags(p, "column of the excitation", "column of the response", metavar="NAME", required=True)
    p.add_argument("--signal", action="append", metavar="NAME",
                   help="a further column to write (repeatable; default: every column)")
    p.add_argument("--columns", metavar="A,B,...", help="names of a headerless text table's columns, in order")
    p.add_argument("--meta", action="append", type=_meta, default=[], metavar="KEY=VALUE",
                   help="a further antid.test metadata entry (repeatable), e.g. antenna=DSS-26")
    p.add_argument("--start-ns", type=int, default=0, metavar="NS", help="time of the first row (Unix ns; default 0)")
    p.add_argument("-o", "--out", required=True, metavar="LOG.mcap")


def run(args: argparse.Namespace) -> int:
    from fieldlogs import FieldLogError, import_legacy, read_metadata
    from fieldlogs.legacy import SKIPPED

    check_outputs([args.out], [args.file])
    columns = [c.strip() for c in args.columns.split(",")] if args.columns else None
    if columns is not None and not all(columns):
        raise FieldLogError(f"--columns {args.columns!r} has an empty name")
    inp, out = selector_values(args)
    written = import_legacy(args.file, args.out, rate_hz=args.rate, input=inp, output=out,
                            signals=args.signal, columns=columns, metadata=dict(args.meta), t0_ns=args.start_ns,
                            force_rate=args.force_rate)
    n = next(iter(written.values())).size
    meta = read_metadata(args.out)
    rate = float(meta["sample_rate_hz"])
    print(f"{args.out}: {len(written)} signals ({', '.join('/' + k for k in written)}), {n} samples "
          f"at {rate:g} Hz ({n / rate:.3f} s); input {meta['input'].replace(',', ', ')}, "
          f"output {meta['output'].replace(',', ', ')}")
    skipped = [f"{key[len(SKIPPED):]} ({why})" for key, why in meta.items() if key.startswith(SKIPPED)]
    if skipped:
        print(f"not imported: {'; '.join(skipped)}")
    return 0
