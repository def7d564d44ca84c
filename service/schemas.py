"""Request and response bodies of the HTTP API (design.md, "HTTP API")."""
from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from antid.modeldoc import MAX_MODES


class ErrorOut(BaseModel):
    detail: str


class ChannelOut(BaseModel):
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


class IdentifyIn(BaseModel):
    """Options of ``antid identify``; selectors default to the log's ``antid.test`` record."""

    model_config = ConfigDict(extra="forbid")
    input: str | None = Field(None, min_length=1, max_length=500, examples=["/az/rate_cmd"])
    output: str | None = Field(None, min_length=1, max_length=500, examples=["/az/encoder"])
    order: int | None = Field(None, ge=1, le=MAX_MODES,
                              description="number of oscillatory modes; chosen by BIC when absent")
    holdout: Annotated[float, Field(gt=0, lt=1)] | Literal["none"] = Field(
        0.3, description="fraction of the data held out to choose and validate the model (`antid identify "
                         "--holdout`); \"none\": estimated on all of it, no held-out validation")
    drive: str | None = Field(None, pattern=r"^[a-z0-9_]{1,40}$", examples=["dsn34"],
                              description="built-in antenna whose drive parameters to fit (`antid identify --drive`); "
                                          "config files are not read from the server's disk")


class JobCreated(BaseModel):
    job: str


class JobOut(BaseModel):
    id: str
    log: str
    state: Literal["queued", "running", "done", "failed"]
    progress: float = Field(ge=0.0, le=1.0)
    model: str | None = None
    error: str | None = None
    message: str | None = None
    attempt: int = Field(description="1, +1 each time the job was re-queued after an interruption")
    params: dict[str, Any]
    created_at: datetime
    started_at: datetime | None = None
    finished_at: datetime | None = None


class ModelSummary(BaseModel):
    id: str
    kind: str
    antenna: str | None
    axis: str | None
    input: str | None
    output: str | None
    log: str
    job: str | None
    created_at: datetime


class FrfOut(BaseModel):
    """Frequency response of the model's discrete ``input -> output`` map."""

    model: str
    frequency_hz: list[float]
    real: list[float | None]
    imag: list[float | None]
    magnitude_db: list[float | None]
    phase_deg: list[float | None] = Field(description="unwrapped phase")
