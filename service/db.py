"""The database: engines and sessions (SQLite or PostgreSQL), and its schema migrations.

SQLite runs in WAL mode with a busy timeout, so the web process and the worker
processes can write to one file at once. Write transactions there start with
``BEGIN IMMEDIATE``: a deferred transaction that reads and then writes can fail at
once with "database is locked" when another writer got in between, without waiting.

The schema is made and upgraded by Alembic (``service/migrations``), applied by
``Database.migrate`` at every start, in one transaction. A database that today's
``create_all`` made before migrations existed (the three tables, no ``alembic_version``)
is adopted: checked, stamped with the initial revision, then upgraded like any other.
"""
from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Connection, create_engine, event, inspect
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session, sessionmaker

from antid.errors import AntidError

from .tables import Base

__all__ = ["INITIAL_REVISION", "LEGACY_TABLES", "MIGRATIONS", "Database", "alembic_config", "make_engine"]

SQLITE_BUSY_TIMEOUT_S = 30.0
MIGRATIONS = Path(__file__).with_name("migrations")
INITIAL_REVISION = "0001"          # the tables as ``create_all`` made them before migrations
LEGACY_TABLES = frozenset({"logs", "jobs", "models"})   # ...which were these
MIGRATION_LOCK = 0x616E746964      # PostgreSQL advisory lock key ("antid"): one migrator at a time


def make_engine(url: str, pool_size: int = 10, max_overflow: int = 30) -> Engine:
    """An engine for ``url``; SQLite gets WAL, a busy timeout and explicit BEGINs.

    Parameters
    ----------
    url : str
        A SQLAlchemy URL (``service.config.database_url``).
    pool_size, max_overflow : int
        Connections kept, and opened beyond those when all are in use.

    Returns
    -------
    Engine
        The engine. Connections with the execution option ``antid_write=True`` begin their
        SQLite transactions with ``BEGIN IMMEDIATE``.
    """
    if not url.startswith("sqlite"):
        return create_engine(url, pool_size=pool_size, max_overflow=max_overflow, pool_pre_ping=True)
    engine = create_engine(url, pool_size=pool_size, max_overflow=max_overflow,
                           connect_args={"timeout": SQLITE_BUSY_TIMEOUT_S, "check_same_thread": False})

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_conn, _record) -> None:
        dbapi_conn.isolation_level = None  # the driver's own BEGIN handling is replaced by _on_begin
        cur = dbapi_conn.cursor()
        cur.execute("PRAGMA journal_mode=WAL")
        cur.execute(f"PRAGMA busy_timeout={int(SQLITE_BUSY_TIMEOUT_S * 1000)}")
        cur.execute("PRAGMA synchronous=FULL")  # a committed row survives power loss, like the blob
        cur.execute("PRAGMA foreign_keys=ON")
        cur.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn) -> None:
        conn.exec_driver_sql("BEGIN IMMEDIATE" if conn.get_execution_options().get("antid_write") else "BEGIN")

    return engine


def alembic_config(connection: Connection | None = None) -> Config:
    """The Alembic configuration of the service's migrations, built in code (no ``alembic.ini``).

    Parameters
    ----------
    connection : Connection or None
        The connection ``migrations/env.py`` runs on (``Config.attributes["connection"]``).

    Returns
    -------
    Config
        For ``alembic.command`` (``upgrade``, ``stamp``, ``current``, ...).
    """
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS).replace("%", "%%"))
    cfg.attributes["connection"] = connection
    return cfg


def _adoptable(conn: Connection, found: set[str]) -> None:
    """Refuse a database with only some of the antid tables, or with other columns than
    ``create_all`` made: stamping it would hide the difference until a query fails."""
    missing = sorted(LEGACY_TABLES - found)
    if missing:
        raise AntidError(f"--db: the database has antid tables but not {', '.join(missing)} "
                         "(and no alembic_version): not a database this service made")
    insp = inspect(conn)
    for name in sorted(LEGACY_TABLES):
        table = Base.metadata.tables[name]
        lacking = sorted({c.name for c in table.columns} - {c["name"] for c in insp.get_columns(name)})
        if lacking:
            raise AntidError(f"--db: table {name} lacks column(s) {', '.join(lacking)}: "
                             "not a database this service made")


class Database:
    """Sessions for reading and for writing (one transaction each, committed on exit).

    Parameters
    ----------
    url : str
        A SQLAlchemy URL (``service.config.database_url``).
    """

    def __init__(self, url: str) -> None:
        self.url = url
        self.engine = make_engine(url)
        self._read = sessionmaker(self.engine, expire_on_commit=False)
        self._write = sessionmaker(self.engine.execution_options(antid_write=True), expire_on_commit=False)
        self._loop_engine: Engine | None = None

    def migrate(self) -> str:
        """Bring the schema to the newest migration, in one transaction.

        An empty database gets every migration; one made by ``create_all`` before
        migrations existed (antid's tables, no ``alembic_version``) is checked and stamped
        with ``INITIAL_REVISION`` first, keeping its rows.

        Returns
        -------
        str
            ``"created"``, ``"adopted"``, ``"upgraded"`` or ``"current"`` (nothing to do).

        Raises
        ------
        AntidError
            The database holds some of antid's tables but cannot be adopted.
        """
        with self.engine.execution_options(antid_write=True).connect() as conn, conn.begin():
            if conn.dialect.name == "postgresql":
                conn.exec_driver_sql(f"SELECT pg_advisory_xact_lock({MIGRATION_LOCK})")
            found = set(inspect(conn).get_table_names())
            before = MigrationContext.configure(conn).get_current_revision()
            cfg = alembic_config(conn)
            outcome = "upgraded"
            if before is None and found & LEGACY_TABLES:
                _adoptable(conn, found)
                command.stamp(cfg, INITIAL_REVISION)
                outcome = "adopted"
            elif before is None:
                outcome = "created"
            head = ScriptDirectory.from_config(cfg).get_current_head()
            if outcome == "upgraded" and before == head:
                return "current"
            command.upgrade(cfg, "head")
            return outcome

    def revision(self) -> str | None:
        """The database's migration revision (None: not under migrations).

        Returns
        -------
        str or None
            The revision id in ``alembic_version``.
        """
        with self.engine.connect() as conn:
            return MigrationContext.configure(conn).get_current_revision()

    @contextmanager
    def read(self) -> Iterator[Session]:
        """A session for reading.

        Returns
        -------
        Iterator[Session]
            A context manager giving the session.
        """
        with self._read() as session:
            yield session

    @contextmanager
    def loop_read(self) -> Iterator[Session]:
        """A session for a point read made on the event loop itself, not in the thread pool.

        Under load a trip to the pool waits twice for the loop's turn (the call, then its
        result), each a round of every busy connection; a primary-key read is shorter than
        one such wait. Its connection is its own (one, kept), so it never waits for the
        pool's; use it only from the loop's thread, with no ``await`` inside.

        Returns
        -------
        Iterator[Session]
            A context manager giving the session.
        """
        if self._loop_engine is None:
            self._loop_engine = make_engine(self.url, pool_size=1, max_overflow=0)
        with Session(self._loop_engine, expire_on_commit=False) as session:
            yield session

    @contextmanager
    def write(self) -> Iterator[Session]:
        """A session in a write transaction, committed on exit (rolled back on an exception).

        Returns
        -------
        Iterator[Session]
            A context manager giving the session.
        """
        with self._write() as session, session.begin():
            yield session

    def dispose(self) -> None:
        """Close the engines' pooled connections."""
        self.engine.dispose()
        if self._loop_engine is not None:
            self._loop_engine.dispose()
