"""Serving: settings → checks → app → uvicorn, for ``antid serve`` (``antid/cli/serve.py``).

Everything that can fail because of the options or the machine is checked before the
workers start, so that it ends as one ``error: ...`` line (``AntidError``): the store is
taken (one server per store), the database's lease too (one server per database,
``service.lease``), the database opened and migrated, the port bound once.
"""
from __future__ import annotations

import gc
import ipaddress
import os
import socket
import sys
from collections.abc import Callable

from sqlalchemy.exc import SQLAlchemyError

from antid.errors import AntidError

from .config import Settings
from .db import Database
from .lease import LEASE_TTL_S, acquire_lease, lease_lost, release_lease
from .protocol import HeadTimeoutProtocol
from .store import BlobStore

__all__ = ["SWITCH_INTERVAL_S", "check_port", "is_loopback", "migrate_database", "serve"]

# How long the event loop's thread may keep the GIL while a handler's thread waits for it
# (Python's default: 5 ms). A database read in the thread pool gives the GIL up and takes it
# back dozens of times, and with the loop busy each take can wait the whole interval.
SWITCH_INTERVAL_S = 0.0005
STARTUP_FAILURE = 3   # uvicorn's exit status when the app does not start


def is_loopback(host: str) -> bool:
    """Whether ``host`` is a loopback address (127.0.0.0/8, ::1) or ``localhost``.

    Parameters
    ----------
    host : str
        As given to ``--host``.

    Returns
    -------
    bool
        True for an address only this machine can reach.
    """
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False   # a name: it may resolve to anything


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
        Address to bind: a server without a token binds only a loopback address.
    port : int
        TCP port.
    log_level : str
        uvicorn's log level.

    Raises
    ------
    AntidError
        A non-loopback ``host`` without a token, another server holds the store or the
        database, the database cannot be opened, the port is taken; or, after serving, another
        server took the database over (this one's lease had expired: frozen, cut off), which
        stopped this one.
    """
    import uvicorn

    from .app import create_app

    if settings.token is None and not is_loopback(host):
        raise AntidError(f"--host {host}: a server without a token binds only loopback (127.0.0.1, ::1, "
                         "localhost); set ANTID_TOKEN or --token-file to serve beyond this machine")
    settings.store.mkdir(parents=True, exist_ok=True)
    store = BlobStore(settings.store)
    store.lock()   # held while serving: the app's startup finds it taken by this process
    server = uvicorn.Server(uvicorn.Config(create_app(settings, host=host), host=host, port=port,
                                           log_level=log_level, http=HeadTimeoutProtocol))
    # what the imports made lives as long as the server: out of the full collections, which
    # would otherwise walk it all, holding every request (gc.freeze, as CPython's docs advise
    # for long-lived servers)
    gc.freeze()

    def stop() -> None:
        # as Ctrl-C: no new connections, requests in progress finished, the workers stopped
        # (their writes are fenced by their jobs' attempts)
        server.should_exit = True

    leased = False
    try:
        # so is the database's lease: before a migration, which a second server must not run
        leased = _take_lease(settings, stop, if_table=True)
        migrate_database(settings)
        leased = leased or _take_lease(settings, stop)
        check_port(host, port)
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        server.run()
        if lease_lost(settings.db_url):
            raise AntidError(f"--db: another antid serve took the database over while this one did not renew its "
                             f"lease (frozen or cut off for {LEASE_TTL_S:g} s); stopped")
        if not server.started:
            sys.exit(STARTUP_FAILURE)   # as uvicorn.run: the app's startup failed, and uvicorn said why
    finally:
        if leased:
            release_lease(settings.db_url)
        store.unlock()


def _take_lease(settings: Settings, on_lost: Callable[[], None], if_table: bool = False) -> bool:
    try:
        return acquire_lease(settings.db_url, settings.store, if_table=if_table, on_lost=on_lost)
    except SQLAlchemyError as exc:
        reason = str(getattr(exc, "orig", None) or exc).strip().splitlines()[0]
        raise AntidError(f"--db: cannot open the database: {reason}") from None
