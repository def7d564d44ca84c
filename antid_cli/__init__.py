"""The ``antid`` command line.

Each command lives in its own module of this package with two functions:
``register(subparsers)`` adds its parser (:func:`add_command`, which sets ``func=run``),
``run(args) -> int`` does the work. Errors a user can cause (``AntidError``, ``FieldLogError``) end as one
line ``error: ...`` on stderr with exit status 2 (design.md), never a traceback; anything
else is a bug, reported as one line too, with exit status INTERNAL_ERROR.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence

from antid.errors import AntidError
from fieldlogs.errors import FieldLogError

INTERNAL_ERROR = 3   # not bad input (2) nor a model that disagrees with the data (1)

# Command modules, in the order ``antid --help`` lists them.
COMMANDS = ("inspect", "import_", "model", "simulate", "study", "identify", "validate", "serve", "demo")


class _Parser(argparse.ArgumentParser):
    """argparse that exits 2 with a one-line ``error:`` (its default prints usage too)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"error: {self.prog}: {message}\n")
        raise SystemExit(2)


def add_command(subparsers, name: str, run: Callable[[argparse.Namespace], int], *, help: str, description: str,
                antenna: bool = False) -> argparse.ArgumentParser:
    """The parser of command ``name``, which runs ``run``; with ``antenna`` its first argument
    is the antenna (a built-in name or a config file) that ``load_antenna`` reads.

    Parameters
    ----------
    subparsers
        What ``add_subparsers`` returned (``register``'s argument).
    name : str
        The command, as typed.
    run : callable
        ``run(args) -> int``, the exit status.
    help, description : str
        The one-line summary ``antid --help`` lists, and the text of ``antid NAME --help``.
    antenna : bool
        Add the positional ``antenna`` argument.

    Returns
    -------
    argparse.ArgumentParser
        For the command's own arguments.
    """
    p = subparsers.add_parser(name, help=help, description=description)
    if antenna:
        p.add_argument("antenna", metavar="dsn34|CONFIG.toml", help="built-in antenna name or antenna config file")
    p.set_defaults(func=run)
    return p


def add_selector_flags(p: argparse.ArgumentParser, input_help: str, output_help: str, *, metavar: str = "SEL",
                       required: bool = False) -> None:
    """``--input`` and ``--output`` of a command: repeatable, each a selector or a comma list
    (design.md, "Several inputs and outputs"); :func:`selector_values` reads them.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    input_help, output_help : str
        What each flag names.
    metavar : str
        ``SEL`` for log selectors, ``NAME`` for the columns of a legacy file.
    required : bool
        Whether both flags must be given.

    Returns
    -------
    None
    """
    for flag, text in (("--input", input_help), ("--output", output_help)):
        p.add_argument(flag, action="append", required=required, metavar=metavar,
                       help=f"{text}; repeat it, or give a comma list, for several")


def selector_values(args: argparse.Namespace) -> tuple[str | list[str] | None, str | list[str] | None]:
    """``--input`` / ``--output`` as the library takes them: one selector (or None) each, as
    before there were several; lists as soon as either names several.

    Parameters
    ----------
    args : argparse.Namespace
        With the lists :func:`add_selector_flags` collects.

    Returns
    -------
    input, output : str, list of str or None
        Canonical selectors (``fieldlogs.parse_selectors``); None where the flag was not
        given.

    Raises
    ------
    FieldLogError
        An empty item, a signal named twice, an output that is also an input.
    """
    from fieldlogs.selectors import parse_selectors

    ins, outs = parse_selectors(args.input, args.output, names=("--input", "--output"))
    if len(ins) <= 1 and len(outs) <= 1:
        return (ins[0] if ins else None), (outs[0] if outs else None)
    return ins or None, outs or None


def _command_name(module: str) -> str:
    return module.rstrip("_")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or of the command ``only`` alone.

    Building one command's parser imports only its module: ``antid serve`` and
    ``antid inspect`` start without loading the science stack of the other commands.
    """
    parser = _Parser(prog="antid", description="System identification of antenna servo axes from MCAP field logs.")
    from antid import __version__
    parser.add_argument("--version", action="version", version=f"antid {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        if only is not None and _command_name(name) != only:
            continue
        try:
            module = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{__name__}.{name}":
                continue  # command not built yet
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    first = next((a for a in argv if not a.startswith("-")), None)
    known = {_command_name(n) for n in COMMANDS}
    parser = build_parser(first if first in known and "-h" not in argv[:argv.index(first)] else None)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except (AntidError, FieldLogError) as exc:  # the user's input
        sys.stderr.write(f"error: {_first_line(exc)}\n")
        return 2
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        sys.stderr.write(f"error: {where}{exc.strerror or exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted\n")
        return 130
    except Exception as exc:  # a bug, not the input: said so, still one line
        sys.stderr.write(f"error: internal error (a bug in antid, please report it with the command): "
                         f"{type(exc).__name__}: {_first_line(exc)}\n")
        return INTERNAL_ERROR


def _first_line(exc: BaseException) -> str:
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__
