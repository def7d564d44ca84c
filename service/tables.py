"""The database tables ``logs``, ``jobs``, ``models``, ``server_lease`` (SQLAlchemy 2 ORM) and the job states.

These classes are the ORM's view; the schema itself is made by the Alembic migrations in
``service/migrations`` (``service.db.Database.migrate``), which a test keeps equal to
``Base.metadata``. The request and response bodies are ``service.schemas``.
"""
from __future__ import annotations

import uuid
from datetime import datetime, timezone
from enum import StrEnum
from typing import Any

from sqlalchemy import JSON, BigInteger, DateTime, Float, ForeignKey, Integer, String, Text, TypeDecorator
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

__all__ = ["Base", "JobRow", "JobState", "LeaseRow", "LogRow", "ModelRow", "new_id", "utcnow"]


class JobState(StrEnum):
    """The states of an identification job: ``queued`` → ``running`` → ``done`` | ``failed``."""

    QUEUED = "queued"
    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"

    @property
    def final(self) -> bool:
        """Whether the job is over (``done`` or ``failed``)."""
        return self in (JobState.DONE, JobState.FAILED)


def new_id() -> str:
    """A fresh row id: 32 hex digits (a random UUID).

    Returns
    -------
    str
        The id.
    """
    return uuid.uuid4().hex


def utcnow() -> datetime:
    """The current time, timezone-aware UTC.

    Returns
    -------
    datetime
        Now.
    """
    return datetime.now(timezone.utc)


class UTCDateTime(TypeDecorator):
    """Timezone-aware UTC datetimes on every backend: SQLite drops the offset and returns
    naive values, which are not RFC 3339 date-times in the API."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_result_value(self, value: datetime | None, dialect) -> datetime | None:
        return value.replace(tzinfo=timezone.utc) if value is not None and value.tzinfo is None else value


class JobStateType(TypeDecorator):
    """A ``JobState`` stored as its name (``VARCHAR(16)``), read back as the enum."""

    impl = String(16)
    cache_ok = True

    def process_bind_param(self, value: JobState | str | None, dialect) -> str | None:
        return None if value is None else JobState(value).value

    def process_result_value(self, value: str | None, dialect) -> JobState | None:
        return None if value is None else JobState(value)


class Base(DeclarativeBase):
    """The declarative base of the service's tables."""

    type_annotation_map = {dict[str, Any]: JSON, list[Any]: JSON}


class LogRow(Base):
    """A stored field log: its bytes are ``BlobStore.path(sha256)``, its report ``info``."""

    __tablename__ = "logs"
    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    sha256: Mapped[str] = mapped_column(String(64), unique=True)
    size: Mapped[int] = mapped_column(BigInteger)
    channels: Mapped[list[Any]] = mapped_column(JSON)
    duration_s: Mapped[float | None] = mapped_column(Float)
    meta: Mapped[dict[str, Any]] = mapped_column("metadata", JSON)
    info: Mapped[dict[str, Any]] = mapped_column(JSON)  # the reader's full inspect report
    filename: Mapped[str | None] = mapped_column(String(255))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)


class JobRow(Base):
    """An identification job of one log, its state, progress and outcome."""

    __tablename__ = "jobs"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    log_id: Mapped[str] = mapped_column(ForeignKey("logs.id"), index=True)
    params: Mapped[dict[str, Any]] = mapped_column(JSON)
    state: Mapped[JobState] = mapped_column(JobStateType(), index=True, default=JobState.QUEUED)
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    message: Mapped[str | None] = mapped_column(String(200))
    error: Mapped[str | None] = mapped_column(Text)
    model_id: Mapped[str | None] = mapped_column(String(32))
    # Fencing token: a worker may only write while the job's attempt is the one it was
    # given, so a stale worker (from before a restart) cannot overwrite a newer run.
    attempt: Mapped[int] = mapped_column(Integer, default=1)
    worker_pid: Mapped[int | None] = mapped_column(Integer)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime())
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime())


class ModelRow(Base):
    """An identified model: its ``antid.model/2`` document and the fields it is listed by."""

    __tablename__ = "models"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    log_id: Mapped[str] = mapped_column(ForeignKey("logs.id"), index=True)
    job_id: Mapped[str | None] = mapped_column(String(32))
    kind: Mapped[str] = mapped_column(String(16))
    antenna: Mapped[str | None] = mapped_column(String(100), index=True)
    axis: Mapped[str | None] = mapped_column(String(100), index=True)
    document: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)


class LeaseRow(Base):
    """The lease of the server that serves this database (one row, ``id`` 1; ``service.lease``)."""

    __tablename__ = "server_lease"
    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=False)
    holder: Mapped[str] = mapped_column(String(32))      # a random id per server run
    machine: Mapped[str] = mapped_column(String(255))    # host, boot and pid namespace: where ``pid`` means something
    hostname: Mapped[str] = mapped_column(String(255))
    pid: Mapped[int] = mapped_column(Integer)
    store: Mapped[str] = mapped_column(Text)
    started_at: Mapped[datetime] = mapped_column(UTCDateTime())
    expires_at: Mapped[datetime] = mapped_column(UTCDateTime())
