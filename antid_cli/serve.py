"""``antid serve``: the HTTP service (design.md "HTTP API"); the serving itself is ``service.main``.

Options not given are left to ``service.config.Settings``: its defaults, or the environment
(``ANTID_STORE``, ``ANTID_WORKERS``, ``ANTID_MAX_UPLOAD``, ``ANTID_TOKEN``, ...).
"""
from __future__ import annotations

import argparse


def parse_size(text: str) -> int:
    """``--max-upload``'s type: bytes from ``1048576``, ``512M``, ``2GiB`` (``service.config.parse_size``)."""
    from service.config import parse_size as parse

    try:
        return parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def register(subparsers) -> None:
    p = subparsers.add_parser("serve", help="run the HTTP service",
                              description="Serve the antid HTTP API: upload logs, run identification jobs, "
                                          "fetch models. Bearer-token auth when ANTID_TOKEN or --token-file is set; "
                                          "without a token the server binds loopback only. "
                                          "Every option but --host, --port and --log-level can also be set in the "
                                          "environment: ANTID_STORE, ANTID_DB, ANTID_WORKERS, ANTID_MAX_UPLOAD, "
                                          "ANTID_TOKEN_FILE, ANTID_SHUTDOWN_GRACE_S.")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="TCP port (default 8000)")
    p.add_argument("--db", metavar="URL", help="database: postgresql://... or a SQLite file "
                                               "(default STORE/antid.sqlite3)")
    p.add_argument("--store", metavar="DIR", help="directory of the log store (default ./antid-data)")
    p.add_argument("--workers", type=int, help="identification worker processes (default 2)")
    p.add_argument("--shutdown-grace", type=float, metavar="S",
                   help="on a stop, seconds to let running jobs finish before they are put back in the queue "
                        "for the next start (default 10)")
    p.add_argument("--max-upload", type=parse_size, metavar="SIZE", help="largest accepted log (default 2GiB)")
    p.add_argument("--token-file", metavar="FILE", help="file holding the bearer token (overrides ANTID_TOKEN)")
    p.add_argument("--no-auth", action="store_true", default=None,
                   help="serve without a token, explicitly (loopback only); an empty ANTID_TOKEN or token file "
                        "is refused without it")
    p.add_argument("--log-level", default="info", choices=("critical", "error", "warning", "info", "debug"))
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from service.config import load_settings
    from service.main import serve

    settings = load_settings(store=args.store, db=args.db, workers=args.workers, max_upload=args.max_upload,
                             token_file=args.token_file, shutdown_grace_s=args.shutdown_grace,
                             no_auth=args.no_auth)
    serve(settings, host=args.host, port=args.port, log_level=args.log_level)
    return 0
