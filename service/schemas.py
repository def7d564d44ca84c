"""Request and response bodies of the HTTP API (design.md, "HTTP API"), apart from the tables.

Response bodies are built from rows by ``from_row``; the tables are ``service.tables``.
"""
from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from antid.modeldoc import MAX_MODES
from fieldlogs import FieldLogError, parse_selectors

from .tables import JobState
from .trend import signal_names

if TYPE_CHECKING:
    from .tables import JobRow, LogRow, ModelRow

__all__ = ["MAX_CHANNELS", "MAX_LOGS", "MAX_SELECTORS_CHARS", "ChannelOut", "ComplexOut", "ConflictOut", "ErrorOut",
           "FrfMatrixOut", "FrfOut", "IdentifyIn", "IdentifyLogsIn", "JobCreated", "JobOut", "LogOut", "ModelSummary",
           "Selectors"]

MAX_CHANNELS = 16   # inputs, and outputs, of one identification: far above a two-axis test's sensors
MAX_LOGS = 16       # logs merged into one experiment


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


MAX_SELECTORS_CHARS = 500
Selectors = str | list[str]
"""One selector, a comma list of them, or a list (design.md, "Several inputs and outputs"); its
bounds are checked by ``IdentifyIn`` with one message each (a union's constraints would report
every member's failure)."""


def _selectors_error(exc: FieldLogError) -> PydanticCustomError:
    # the reader's own sentence, without pydantic's "Value error, " in front of it
    return PydanticCustomError("selectors", "{message}", {"message": str(exc)})


class IdentifyIn(BaseModel):
    """Options of ``antid identify``; selectors default to the log's ``antid.test`` record.

    ``input`` and ``output`` are each a selector, a comma list, or a list of selectors (m
    inputs × p outputs); a signal named twice, or named as both an input and an output, is
    refused here (422), before any log is read.
    """

    model_config = ConfigDict(extra="forbid")
    input: Selectors | None = Field(None, examples=["/az/rate_cmd", ["/az/rate_cmd", "/el/rate_cmd"]],
                                    description=f"selector(s): one, a comma list or a list; at most "
                                                f"{MAX_CHANNELS}, each at most {MAX_SELECTORS_CHARS} characters")
    output: Selectors | None = Field(None, examples=["/az/encoder", "/az/encoder,/el/encoder"],
                                     description="as input")
    order: int | None = Field(None, ge=1, le=MAX_MODES, strict=True,   # strict: `true` is not 1, nor 2.0 2
                              description="number of oscillatory modes; chosen by BIC when absent")
    holdout: Annotated[float, Field(gt=0, lt=1)] | Literal["none"] = Field(
        0.3, description="fraction of the data held out to choose and validate the model (`antid identify "
                         "--holdout`); \"none\": estimated on all of it, no held-out validation")
    drive: str | None = Field(None, pattern=r"^[a-z0-9_-]{1,40}$", examples=["dsn34"],
                              description="built-in antenna whose drive parameters to fit (`antid identify --drive`); "
                                          "config files are not read from the server's disk")

    @field_validator("input", "output")
    @classmethod
    def _one_list(cls, value: str | list[str] | None, info) -> str | list[str] | None:
        if value is None:
            return value
        items = [value] if isinstance(value, str) else value
        if not items:
            raise PydanticCustomError("selectors", "give at least one selector")
        if len(items) > MAX_CHANNELS or sum(map(len, items)) > MAX_SELECTORS_CHARS * MAX_CHANNELS:
            raise PydanticCustomError("selectors", "at most {n} selectors", {"n": MAX_CHANNELS})
        try:
            found, _ = parse_selectors(value, None, names=(info.field_name, ""))
        except FieldLogError as exc:
            raise _selectors_error(exc) from None
        if len(found) > MAX_CHANNELS or max(map(len, found)) > MAX_SELECTORS_CHARS:
            raise PydanticCustomError("selectors", "at most {n} selectors of at most {c} characters each",
                                      {"n": MAX_CHANNELS, "c": MAX_SELECTORS_CHARS})
        return value

    @model_validator(mode="after")
    def _apart(self):
        try:
            parse_selectors(self.input, self.output)
        except FieldLogError as exc:
            raise _selectors_error(exc) from None
        return self


class IdentifyLogsIn(IdentifyIn):
    """``POST /v1/identify``: several stored logs identified as one experiment (each log one
    experiment of it; an input a log does not excite is allowed), with ``IdentifyIn``'s options."""

    logs: list[Annotated[str, Field(min_length=1, max_length=64)]] = Field(
        min_length=1, max_length=MAX_LOGS, description="ids of stored logs, each once", examples=[["<id>", "<id>"]])

    @field_validator("logs")
    @classmethod
    def _each_once(cls, logs: list[str]) -> list[str]:
        twice = next((x for k, x in enumerate(logs) if x in logs[:k]), None)
        if twice is not None:
            raise PydanticCustomError("logs", "log {log} named twice: merging it would count its data twice",
                                      {"log": twice})
        return logs


class JobCreated(BaseModel):
    """The id of the job just queued."""

    job: str


class JobOut(BaseModel):
    """An identification job: its state, progress and outcome."""

    id: str
    log: str = Field(description="the (first) log identified")
    logs: list[str] = Field(description="every log of the experiment, in order (POST /v1/identify), else [log]")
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
        return cls.model_validate({"id": row.id, "log": row.log_id,
                                   "logs": (row.params or {}).get("logs") or [row.log_id], "state": row.state,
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
    input: str | None = Field(description="the input selector; a comma list for several")
    output: str | None = Field(description="the output selector; a comma list for several")
    inputs: list[str] = Field(description="the input selectors, in the model's channel order")
    outputs: list[str] = Field(description="the output selectors, in the model's channel order")
    log: str
    job: str | None
    created_at: datetime

    @classmethod
    def from_row(cls, row: ModelRow) -> ModelSummary:
        """The list entry of a stored model, from its database row."""
        inputs, outputs = signal_names(row.document)
        return cls.model_validate({"id": row.id, "kind": row.kind, "antenna": row.antenna, "axis": row.axis,
                                   "input": ",".join(inputs) or None, "output": ",".join(outputs) or None,
                                   "inputs": inputs, "outputs": outputs,
                                   "log": row.log_id, "job": row.job_id, "created_at": row.created_at})


class FrfOut(BaseModel):
    """Frequency response of a 1 × 1 model's discrete ``input -> output`` map."""

    model: str
    frequency_hz: list[float]
    real: list[float | None]
    imag: list[float | None]
    magnitude_db: list[float | None]
    phase_deg: list[float | None] = Field(description="unwrapped phase")


class ComplexOut(BaseModel):
    """One element's response: real and imaginary parts on the frequency grid."""

    re: list[float | None]
    im: list[float | None]


class FrfMatrixOut(BaseModel):
    """Frequency response of a model of several inputs or outputs: every element."""

    model: str
    f: list[float] = Field(description="Hz")
    frequency_hz: list[float] = Field(description="Hz, the same grid (the name /measured and 1 × 1 models use)")
    inputs: list[str | None] = Field(description="the input selectors: H's second index")
    outputs: list[str | None] = Field(description="the output selectors: H's first index")
    H: list[list[ComplexOut]] = Field(description="H[output][input] on f")
