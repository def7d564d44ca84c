"""Alembic environment of the service's schema: run on the connection ``service.db`` passes.

``Database.migrate`` builds the configuration in code (``service.db.alembic_config``) and
hands its open connection over in ``config.attributes["connection"]``, inside its own
transaction; there is no ``alembic.ini`` and no offline (``--sql``) mode.
"""
from __future__ import annotations

from alembic import context

from service.tables import Base

connection = context.config.attributes.get("connection")
if connection is None or context.is_offline_mode():
    raise RuntimeError("the service's migrations run through service.db.Database.migrate, on a live connection")

# transactional_ddl: SQLite (explicit BEGIN, see service.db.make_engine) and PostgreSQL both
# roll DDL back, so a failed upgrade leaves the schema as it was.
context.configure(connection=connection, target_metadata=Base.metadata, transactional_ddl=True,
                  render_as_batch=connection.dialect.name == "sqlite")
with context.begin_transaction():
    context.run_migrations()
