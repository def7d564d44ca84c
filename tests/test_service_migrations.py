"""Schema migrations (Alembic, ``service/migrations``) on SQLite and PostgreSQL.

Truth: the DDL that ``create_all`` emitted before there were migrations
(``_service_server.LEGACY_DDL``), compared table by table as the database reflects it;
Alembic's own autogenerate comparison against the ORM's metadata.
"""
from __future__ import annotations

import contextlib
import tomllib
from fnmatch import fnmatch
from pathlib import Path

import pytest
from _service_server import REPO, database, legacy_ddl
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, inspect, text

from antid.errors import AntidError
from service import JobState, Settings, create_app
from service.db import INITIAL_REVISION, LEGACY_TABLES, MIGRATIONS, Database, alembic_config
from service.tables import Base

HEAD = ScriptDirectory.from_config(alembic_config()).get_current_head()


def _settings(tmp_path, db_url) -> Settings:
    return Settings(store=tmp_path / "store", db=db_url, token=None, workers=1, shutdown_grace_s=0.0)


def _schema(url: str, tables=LEGACY_TABLES) -> dict:
    """Each of antid's ``tables`` as the database reflects it: columns (type, nullable, key),
    indexes, unique constraints, foreign keys."""
    engine = create_engine(url)
    try:
        insp = inspect(engine)
        out = {}
        for t in sorted(tables):
            cols = {c["name"]: (str(c["type"]), c["nullable"]) for c in insp.get_columns(t)}
            out[t] = {"columns": cols, "pk": insp.get_pk_constraint(t)["constrained_columns"],
                      "indexes": sorted((i["name"], tuple(i["column_names"]), bool(i["unique"]))
                                        for i in insp.get_indexes(t)),
                      "unique": sorted(tuple(u["column_names"]) for u in insp.get_unique_constraints(t)),
                      "fks": sorted((tuple(f["constrained_columns"]), f["referred_table"],
                                     tuple(f["referred_columns"])) for f in insp.get_foreign_keys(t))}
        return out
    finally:
        engine.dispose()


def _make_legacy(url: str) -> None:
    """A database as the service made it before migrations: the tables, a log, a job left
    running, a model."""
    engine = create_engine(url)
    with engine.begin() as conn:
        for stmt in legacy_ddl(engine.dialect.name):
            conn.execute(text(stmt))
        now = "2024-05-01 12:00:00+00:00"
        conn.execute(text("INSERT INTO logs VALUES ('l1', :sha, 10, '[]', 60.0, '{}', '{}', 'a.mcap', :t)"),
                     {"sha": "ab" * 32, "t": now})
        conn.execute(text("INSERT INTO jobs (id, log_id, params, state, progress, attempt, created_at) "
                          "VALUES ('j1', 'l1', '{}', 'running', 0.5, 1, :t)"), {"t": now})
        conn.execute(text("INSERT INTO models VALUES ('m1', 'l1', 'j1', 'identified', 'DSS-OLD', 'azimuth', "
                          "'{\"schema\": \"antid.model/1\"}', :t)"), {"t": now})
    engine.dispose()


def test_migrations_make_todays_tables_exactly(tmp_path, db_url):
    settings = _settings(tmp_path, db_url)
    settings.store.mkdir()
    db = Database(settings.db_url)
    try:
        assert db.revision() is None
        assert db.migrate() == "created" and db.revision() == HEAD
        assert db.migrate() == "current"
        with db.engine.connect() as conn:  # the ORM's metadata and the migrated schema agree
            ctx = MigrationContext.configure(conn, opts={"compare_type": True, "compare_server_default": True})
            assert compare_metadata(ctx, Base.metadata) == []
    finally:
        db.dispose()
    # ...and the tables of 0001 are the ones create_all made before migrations, in a second database
    with contextlib.ExitStack() as stack:
        if db_url is None:
            other = f"sqlite:///{tmp_path / 'legacy.sqlite3'}"
        else:
            other = stack.enter_context(database("postgres"))
        _make_legacy(other)
        assert _schema(other) == _schema(settings.db_url)


def test_a_database_made_before_migrations_is_adopted(tmp_path, db_url):
    settings = _settings(tmp_path, db_url)
    settings.store.mkdir()
    _make_legacy(settings.db_url)
    db = Database(settings.db_url)
    try:
        assert db.revision() is None
        assert db.migrate() == "adopted"
        assert db.revision() == HEAD
        with db.read() as s:
            assert [r for (r,) in s.execute(text("SELECT id FROM logs"))] == ["l1"]
    finally:
        db.dispose()
    # an app on it: the old rows are served, the job its server left running is re-queued
    with TestClient(create_app(settings), base_url="http://127.0.0.1", headers={"X-Antid-Request": "1"}) as c:
        assert [x["id"] for x in c.get("/v1/logs").json()] == ["l1"]
        assert [m["id"] for m in c.get("/v1/models", params={"antenna": "DSS-OLD"}).json()] == ["m1"]
        job = c.get("/v1/jobs/j1").json()
        assert job["attempt"] == 2 and job["state"] in (JobState.QUEUED, JobState.RUNNING, JobState.FAILED), job


def test_a_partial_database_is_refused(tmp_path, db_url):
    settings = _settings(tmp_path, db_url)
    settings.store.mkdir()
    engine = create_engine(settings.db_url)
    with engine.begin() as conn:
        conn.execute(text(legacy_ddl(engine.dialect.name)[0]))   # logs only
    engine.dispose()
    db = Database(settings.db_url)
    try:
        with pytest.raises(AntidError, match="not jobs, models"):
            db.migrate()
        assert db.revision() is None   # nothing stamped
    finally:
        db.dispose()


def test_migrations_ship_with_the_package():
    # the scripts are package data (no __init__.py there): pyproject must name them
    cfg = tomllib.loads((REPO / "pyproject.toml").read_text())
    patterns = cfg["tool"]["setuptools"]["package-data"]["service"]
    service_dir = REPO / "service"
    files = [p.relative_to(service_dir).as_posix() for p in MIGRATIONS.rglob("*")
             if p.is_file() and "__pycache__" not in p.parts]
    assert {"migrations/env.py", "migrations/script.py.mako"} <= set(files)
    assert any(fnmatch(f, "migrations/versions/*.py") for f in files)
    for f in files:
        assert any(fnmatch(f, pat) for pat in patterns), f
    assert INITIAL_REVISION in {s.revision for s in ScriptDirectory(str(MIGRATIONS)).walk_revisions()}
    assert Path(MIGRATIONS).is_dir()


def test_loop_read_has_its_own_connection_when_the_pool_is_exhausted(tmp_path, db_url):
    # the job poll reads on the event loop: it must never wait for the pool the threads hold
    import time

    from service.tables import JobRow

    (tmp_path / "store").mkdir()
    db = Database(_settings(tmp_path, db_url).db_url)
    db.migrate()
    try:
        held = [db.engine.connect() for _ in range(db.engine.pool.size() + db.engine.pool._max_overflow)]
        try:
            t = time.perf_counter()
            with db.loop_read() as s:
                assert s.get(JobRow, "no-such-job") is None
            assert time.perf_counter() - t < 5.0        # not the pool's 30 s wait
        finally:
            for conn in held:
                conn.close()
    finally:
        db.dispose()
