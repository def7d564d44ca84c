"""One server per database: a lease row in the database itself (table ``server_lease``).

The store's ``flock`` (``service.store.BlobStore.lock``) keeps two servers off one store;
two servers on one database with different stores are kept apart here, since the second
one's start would re-queue the first one's running jobs and run them against its own store.
The lease is a single row (``id`` 1) naming its holder (a random id per server run), where
it runs (host name, pid, and the machine key: host, boot and pid namespace, where that pid
means something) and until when it holds (``expires_at``). SQLite (``BEGIN IMMEDIATE``) and
PostgreSQL (``SELECT ... FOR UPDATE``, the primary key against a racing insert) both
serialise the take-over, so of two servers starting at once one gets it.

A server takes the lease at start, before it recovers or runs any job; renews it every
``RENEW_S`` (a thread of its own, with its own engine); and deletes it at a stop. A lease
is free when it has expired (its server stopped renewing ``LEASE_TTL_S`` ago: killed,
frozen, cut off), or at once when its holder ran on this machine (same machine key) and its
pid is gone: a crashed server restarted here is not kept waiting. A server that finds its
lease taken over at a renewal (it was frozen past the TTL) logs it as an error, and
``antid serve`` then stops (``on_lost``): another server runs the jobs and writes the
database now.

Times are the servers' clocks (UTC): servers on different machines sharing a PostgreSQL
database need clocks within a small part of ``LEASE_TTL_S`` (NTP gives milliseconds).
"""
from __future__ import annotations

import logging
import os
import socket
import threading
from collections.abc import Callable
from datetime import timedelta
from pathlib import Path

from sqlalchemy import delete, inspect, update
from sqlalchemy.engine import make_url
from sqlalchemy.exc import IntegrityError, SQLAlchemyError

from antid.errors import AntidError

from .db import Database
from .tables import LeaseRow, new_id, utcnow

__all__ = ["LEASE_TTL_S", "RENEW_S", "DatabaseInUse", "ServerLease", "acquire_lease", "lease_lost", "machine_key",
           "release_lease"]

log = logging.getLogger("antid.service")

LEASE_TTL_S = 30.0   # a lease not renewed for this long is free
RENEW_S = 5.0        # how often the holder renews it

_HELD: dict[str, ServerLease] = {}    # database URL -> the lease this process holds on it
_HELD_LOCK = threading.Lock()


class DatabaseInUse(AntidError):
    """Another server holds the database's lease."""


def machine_key() -> str:
    """Where a pid means this process table: host name, kernel boot id and pid namespace.

    Returns
    -------
    str
        ``host|boot-id|pid:[inode]`` (parts that cannot be read are left empty).
    """
    try:
        boot = Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        boot = ""
    try:
        pidns = os.readlink("/proc/self/ns/pid")
    except OSError:
        pidns = ""
    return f"{socket.gethostname()}|{boot}|{pidns}"[:255]


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # someone else's process: alive
        return True
    return True


def _shown(url: str) -> str:
    """The database as the message names it: the URL without its password."""
    try:
        parsed = make_url(url)
    except Exception:   # noqa: BLE001 - a URL the engine took; only for the message
        return url
    if parsed.drivername.startswith("sqlite"):
        return parsed.database or url
    return parsed.render_as_string(hide_password=True)


class ServerLease:
    """This server's lease on a database.

    Parameters
    ----------
    url : str
        The database's SQLAlchemy URL (an engine of its own is opened for the renewals).
    store : Path
        This server's store (named to a second server that is refused).
    """

    def __init__(self, url: str, store: Path, on_lost: Callable[[], None] | None = None) -> None:
        self.url = url
        self.on_lost = on_lost
        self.store = str(Path(store).resolve())
        self.holder = new_id()
        self.machine = machine_key()
        self.lost = False
        self._db = Database(url)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def table_exists(self) -> bool:
        """Whether the database has the lease table (not before its first migration to 0002)."""
        with self._db.engine.connect() as conn:
            return inspect(conn).has_table(LeaseRow.__tablename__)

    def acquire(self) -> None:
        """Take the lease, or raise ``DatabaseInUse`` naming its holder; then renew it in a thread.

        Raises
        ------
        DatabaseInUse
            Another server holds a live lease on the database.
        """
        for _ in range(3):
            try:
                self._take()
                break
            except IntegrityError:   # another server inserted the row between our read and write
                continue
        else:
            raise DatabaseInUse(f"--db {_shown(self.url)}: another antid serve is taking it right now")
        self._thread = threading.Thread(target=self._renew_loop, name="antid-lease", daemon=True)
        self._thread.start()

    def _take(self) -> None:
        now = utcnow()
        with self._db.write() as s:
            row = s.get(LeaseRow, 1, with_for_update=True)
            if row is not None and row.holder != self.holder and not self._free(row, now):
                raise DatabaseInUse(
                    f"--db {_shown(self.url)}: in use by another antid serve (pid {row.pid} on {row.hostname}, "
                    f"store {row.store}); one server per database")
            if row is None:
                row = LeaseRow(id=1)
                s.add(row)
            row.holder, row.machine, row.hostname = self.holder, self.machine, socket.gethostname()
            row.pid, row.store = os.getpid(), self.store
            row.started_at, row.expires_at = now, now + timedelta(seconds=LEASE_TTL_S)

    def _free(self, row: LeaseRow, now) -> bool:
        if row.expires_at <= now:
            return True
        return row.machine == self.machine and row.pid != os.getpid() and not _pid_alive(row.pid)

    def _renew_loop(self) -> None:
        while not self._stop.wait(RENEW_S):
            try:
                with self._db.write() as s:
                    renewed = s.execute(update(LeaseRow).where(LeaseRow.id == 1, LeaseRow.holder == self.holder)
                                        .values(expires_at=utcnow() + timedelta(seconds=LEASE_TTL_S))).rowcount
            except SQLAlchemyError as exc:   # the database is away for a while: try again
                log.warning("cannot renew the database lease: %s", str(exc).splitlines()[0])
                continue
            if renewed != 1:
                self.lost = True
                log.error("the database lease was taken over by another server (this one did not renew it "
                          "for %.0f s): %s", LEASE_TTL_S, "stopping" if self.on_lost else "stop this server")
                if self.on_lost is not None:
                    self.on_lost()
                return

    def release(self) -> None:
        """Stop renewing and delete the lease (if still ours)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        try:
            with self._db.write() as s:
                s.execute(delete(LeaseRow).where(LeaseRow.id == 1, LeaseRow.holder == self.holder))
        except SQLAlchemyError as exc:   # it expires by itself
            log.warning("cannot release the database lease: %s", str(exc).splitlines()[0])
        finally:
            self._db.dispose()


def acquire_lease(url: str, store: Path, *, if_table: bool = False,
                  on_lost: Callable[[], None] | None = None) -> bool:
    """Take the database ``url`` for this process (``ServerLease.acquire``), once per process.

    Parameters
    ----------
    url : str
        The database URL.
    store : Path
        This server's store.
    if_table : bool
        Only if the lease table exists (before migrating: a database not yet migrated to it
        is taken after the migration).
    on_lost : callable or None
        Called (from the renewing thread) when the lease is found taken over: ``antid serve``
        stops then.

    Returns
    -------
    bool
        True if taken now; False if this process holds it already, or ``if_table`` and
        there is no table yet.

    Raises
    ------
    DatabaseInUse
        Another server holds it.
    """
    with _HELD_LOCK:
        if url in _HELD:
            return False
        lease = ServerLease(url, store, on_lost)
        try:
            if if_table and not lease.table_exists():
                lease._db.dispose()
                return False
            lease.acquire()
        except BaseException:
            lease._db.dispose()
            raise
        _HELD[url] = lease
        return True


def lease_lost(url: str) -> bool:
    """Whether this process's lease on ``url`` was taken over by another server.

    Parameters
    ----------
    url : str
        The database URL.

    Returns
    -------
    bool
        False too when this process holds no lease on it.
    """
    with _HELD_LOCK:
        lease = _HELD.get(url)
    return lease is not None and lease.lost


def release_lease(url: str) -> None:
    """Release this process's lease on ``url`` (nothing if it holds none).

    Parameters
    ----------
    url : str
        The database URL.
    """
    with _HELD_LOCK:
        lease = _HELD.pop(url, None)
    if lease is not None:
        lease.release()
