"""Request and response bodies of the HTTP API (design.md, "HTTP API"), apart from the tables.

Response bodies are built from rows by ``from_row``; the tables are ``service.tables``.
"""
from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from antid.modeldoc import MAX_MODES

from .tables import JobState

if TYPE_CHECKING:
    from .tables import JobRow, LogRow, ModelRow

__all__ = ["ChannelOut", "ConflictOut", "ErrorOut", "FrfOut", "IdentifyIn", "JobCreated", "JobOut", "LogOut",
           "ModelSummary"]


class ErrorOut(BaseModel):
    """An error: one line of text."""

    detail: str


class ConflictOut(BaseModel):
    """A log that others depend on: what they are (delete them first, or ``?cascade=true``)."""

    detail: str
    models: list[str] = Field(description="ids of the models identified from the log")
    jobs: list[str] = Field(description="ids of the identification jobs of the log")


StoredState = Literal["ok", "missing", "truncated", "corrupt", "unreadable"]


class ChannelOut(BaseModel):
    """A channel of a log, as the reader found it."""

    topic: str
    message_encoding: str
    schema_name: str
    message_count: int
    decoded: bool


class LogOut(BaseModel):
    """A stored log, described as ``antid inspect --json`` does."""

    id: str
    sha256: str
    size: int
    channels: list[ChannelOut]
    duration_s: float | None
    metadata: dict[str, str] = Field(description="the log's `antid.test` record ({} when absent)")
    signals: list[dict[str, Any]] = Field(description="per signal: samples, rate, gaps, non-finite samples")
    issues: list[str] = Field(description="gaps, NaN runs and undecodable channels, one line each")
    filename: str | None = None
    created_at: datetime
    stored: StoredState | None = Field(None, description="whether the store holds the log's bytes (their SHA-256 "
                                                         "checked); given by GET /v1/logs/{id} and uploads, not "
                                                         "in lists")
    store_error: str | None = Field(None, description="what is wrong with the stored bytes, and how to repair it")

    @classmethod
    def from_row(cls, row: LogRow, stored: StoredState | None = None, store_error: str | None = None) -> LogOut:
        """The description of a stored log, from its database row (and what the store holds)."""
        return cls.model_validate({"id": row.id, "sha256": row.sha256, "size": row.size, "channels": row.channels,
                                   "duration_s": row.duration_s, "metadata": row.meta,
                                   "signals": row.info.get("signals", []), "issues": row.info.get("issues", []),
                                   "filename": row.filename, "created_at": row.created_at, "stored": stored,
                                   "store_error": store_error})


class IdentifyIn(BaseModel):
    """Options of ``antid identify``; selectors default to the log's ``antid.test`` record."""

    model_config = ConfigDict(extra="forbid")
    input: str | None = Field(None, min_length=1, max_length=500, examples=["/az/rate_cmd"])
    output: str | None = Field(None, min_length=1, max_length=500, examples=["/az/encoder"])
    order: int | None = Field(None, ge=1, le=MAX_MODES, strict=True,   # strict: `true` is not 1, nor 2.0 2
                              description="number of oscillatory modes; chosen by BIC when absent")
    holdout: Annotated[float, Field(gt=0, lt=1)] | Literal["none"] = Field(
        0.3, description="fraction of the data held out to choose and validate the model (`antid identify "
                         "--holdout`); \"none\": estimated on all of it, no held-out validation")
    drive: str | None = Field(None, pattern=r"^[a-z0-9_]{1,40}$", examples=["dsn34"],
                              description="built-in antenna whose drive parameters to fit (`antid identify --drive`); "
                                          "config files are not read from the server's disk")


class JobCreated(BaseModel):
    """The id of the job just queued."""

    job: str


class JobOut(BaseModel):
    """An identification job: its state, progress and outcome."""

    id: str
    log: str
    state: JobState
    progress: float = Field(ge=0.0, le=1.0)
    model: str | None = None
    error: str | None = None
    message: str | None = None
    attempt: int = Field(description="1, +1 each time the job was re-queued after an interruption")
    params: dict[str, Any]
    created_at: datetime
    started_at: datetime | None = None
    finished_at: datetime | None = None

    @classmethod
    def from_row(cls, row: JobRow) -> JobOut:
        """The state of a job, from its database row."""
        return cls.model_validate({"id": row.id, "log": row.log_id, "state": row.state,
                                   "progress": min(max(row.progress, 0.0), 1.0), "model": row.model_id,
                                   "error": row.error, "message": row.message, "attempt": row.attempt,
                                   "params": row.params, "created_at": row.created_at,
                                   "started_at": row.started_at, "finished_at": row.finished_at})


class ModelSummary(BaseModel):
    """A stored model in a list: the fields it can be filtered by."""

    id: str
    kind: str
    antenna: str | None
    axis: str | None
    input: str | None
    output: str | None
    log: str
    job: str | None
    created_at: datetime

    @classmethod
    def from_row(cls, row: ModelRow) -> ModelSummary:
        """The list entry of a stored model, from its database row."""
        return cls.model_validate({"id": row.id, "kind": row.kind, "antenna": row.antenna, "axis": row.axis,
                                   "input": (row.document.get("input") or {}).get("selector"),
                                   "output": (row.document.get("output") or {}).get("selector"),
                                   "log": row.log_id, "job": row.job_id, "created_at": row.created_at})


class FrfOut(BaseModel):
    """Frequency response of the model's discrete ``input -> output`` map."""

    model: str
    frequency_hz: list[float]
    real: list[float | None]
    imag: list[float | None]
    magnitude_db: list[float | None]
    phase_deg: list[float | None] = Field(description="unwrapped phase")
