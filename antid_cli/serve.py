"""``antid serve``: the HTTP service (design.md "HTTP API") under uvicorn."""
from __future__ import annotations

import argparse
import os
import re
import socket
import sys

from antid.errors import AntidError


def parse_size(text: str) -> int:
    """Bytes from ``1048576``, ``512M``, ``2GiB`` (k/M/G/T are powers of 1000, KiB/MiB/GiB/TiB of 1024)."""
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([kmgt]?)(i?)b?\s*", text, re.IGNORECASE)
    if not m or (m.group(3) and not m.group(2)):
        raise argparse.ArgumentTypeError(f"not a size: {text!r} (e.g. 2GiB, 500M, 1048576)")
    power = "kmgt".find(m.group(2).lower()) + 1 if m.group(2) else 0
    return int(float(m.group(1)) * (1024 if m.group(3) else 1000) ** power)


def _check_port(host: str, port: int) -> None:
    """One line, before the workers start, rather than uvicorn's log and exit status 1."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET     # as uvicorn picks it
    try:
        socket.getaddrinfo(host, port, family)
    except socket.gaierror as exc:
        raise AntidError(f"--host {host}: {exc.strerror}") from None
    try:
        with socket.create_server((host, port), family=family):
            pass
    except OSError as exc:   # create_server's own text repeats the address
        raise AntidError(f"--host {host} --port {port}: cannot listen: {os.strerror(exc.errno)}") from None


def register(subparsers) -> None:
    p = subparsers.add_parser("serve", help="run the HTTP service",
                              description="Serve the antid HTTP API: upload logs, run identification jobs, "
                                          "fetch models. Bearer-token auth when ANTID_TOKEN or --token-file is set.")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="TCP port (default 8000)")
    p.add_argument("--db", metavar="URL", help="database: postgresql://... or a SQLite file "
                                               "(default STORE/antid.sqlite3)")
    p.add_argument("--store", default="antid-data", metavar="DIR",
                   help="directory of the log store (default ./antid-data)")
    p.add_argument("--workers", type=int, default=2, help="identification worker processes (default 2)")
    p.add_argument("--shutdown-grace", type=float, metavar="S",
                   help="on a stop, seconds to let running jobs finish before they are put back in the queue "
                        "for the next start (default 10)")
    p.add_argument("--max-upload", type=parse_size, default="2GiB", metavar="SIZE",
                   help="largest accepted log (default 2GiB)")
    p.add_argument("--token-file", metavar="FILE", help="file holding the bearer token (overrides ANTID_TOKEN)")
    p.add_argument("--log-level", default="info", choices=("critical", "error", "warning", "info", "debug"))
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import uvicorn
    from sqlalchemy.exc import SQLAlchemyError

    from service import Settings, create_app
    from service.db import Database
    from service.store import BlobStore

    grace = {} if args.shutdown_grace is None else {"shutdown_grace_s": args.shutdown_grace}
    settings = Settings(store=args.store, db=args.db, workers=args.workers, max_upload=args.max_upload,
                        token=Settings.token_from(args.token_file), **grace)
    settings.store.mkdir(parents=True, exist_ok=True)
    store = BlobStore(settings.store)
    store.lock()   # held while serving: the app's startup finds it taken by this process
    try:
        try:  # fail here with one line rather than with a traceback from the app's startup
            db = Database(settings.db_url)
            db.create_all()
            db.dispose()
        except SQLAlchemyError as exc:
            reason = str(getattr(exc, "orig", None) or exc).strip().splitlines()[0]
            raise AntidError(f"--db: cannot open the database: {reason}") from None
        _check_port(args.host, args.port)
        if settings.token is None and args.host not in ("127.0.0.1", "localhost", "::1"):
            sys.stderr.write(f"warning: serving on {args.host} without a token (set ANTID_TOKEN or --token-file)\n")
        uvicorn.run(create_app(settings), host=args.host, port=args.port, log_level=args.log_level)
    finally:
        store.unlock()
    return 0
