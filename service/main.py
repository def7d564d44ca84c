"""Serving: settings → checks → app → uvicorn, for ``antid serve`` (``antid/cli/serve.py``).

Everything that can fail because of the options or the machine is checked before the
workers start, so that it ends as one ``error: ...`` line (``AntidError``): the store is
taken (one server per store), the database opened and migrated, the port bound once.
"""
from __future__ import annotations

import os
import socket
import sys

from sqlalchemy.exc import SQLAlchemyError

from antid.errors import AntidError

from .config import Settings
from .db import Database
from .store import BlobStore

__all__ = ["LOOPBACK", "check_port", "migrate_database", "serve"]

LOOPBACK = ("127.0.0.1", "localhost", "::1")


def check_port(host: str, port: int) -> None:
    """Check that the server can listen on ``host``:``port``.

    Parameters
    ----------
    host : str
        Address or name to bind.
    port : int
        TCP port.

    Raises
    ------
    AntidError
        The name does not resolve or the address cannot be bound, in one line (rather than
        uvicorn's log and exit status 1 after the workers started).
    """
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


def migrate_database(settings: Settings) -> str:
    """Open the database and bring its schema up to date (``Database.migrate``).

    Parameters
    ----------
    settings : Settings
        The service's settings (``db_url``).

    Returns
    -------
    str
        What was done: ``"created"``, ``"adopted"``, ``"upgraded"`` or ``"current"``.

    Raises
    ------
    AntidError
        The database cannot be opened or migrated (one line: the driver's first).
    """
    db = Database(settings.db_url)
    try:
        return db.migrate()
    except SQLAlchemyError as exc:
        reason = str(getattr(exc, "orig", None) or exc).strip().splitlines()[0]
        raise AntidError(f"--db: cannot open the database: {reason}") from None
    finally:
        db.dispose()


def serve(settings: Settings, host: str = "127.0.0.1", port: int = 8000, log_level: str = "info") -> None:
    """Run the service under uvicorn until it is stopped (SIGINT, SIGTERM).

    Parameters
    ----------
    settings : Settings
        The service's settings.
    host : str
        Address to bind (a warning on stderr when it is not loopback and there is no token).
    port : int
        TCP port.
    log_level : str
        uvicorn's log level.

    Raises
    ------
    AntidError
        Another server holds the store, the database cannot be opened, the port is taken.
    """
    import uvicorn

    from .app import create_app

    settings.store.mkdir(parents=True, exist_ok=True)
    store = BlobStore(settings.store)
    store.lock()   # held while serving: the app's startup finds it taken by this process
    try:
        migrate_database(settings)
        check_port(host, port)
        if settings.token is None and host not in LOOPBACK:
            sys.stderr.write(f"warning: serving on {host} without a token (set ANTID_TOKEN or --token-file)\n")
        uvicorn.run(create_app(settings), host=host, port=port, log_level=log_level)
    finally:
        store.unlock()
