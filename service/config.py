"""Service settings: where data live, how many workers, limits, the token.

``Settings`` is a pydantic-settings ``BaseSettings``: every field can come from the
environment (prefix ``ANTID_``: ``ANTID_TOKEN``, ``ANTID_STORE``, ``ANTID_WORKERS``,
``ANTID_MAX_UPLOAD=512M``, ...); values given to the constructor (``antid serve``'s options)
win over the environment. ``load_settings`` turns pydantic's validation report into the
one-line ``AntidError`` of the command-line contract.
"""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from pydantic import Field, ValidationError, ValidationInfo, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from antid.errors import AntidError

__all__ = ["DEFAULT_MAX_UPLOAD", "DEFAULT_SHUTDOWN_GRACE_S", "Settings", "database_url", "load_settings",
           "parse_size"]

DEFAULT_MAX_UPLOAD = 2 * 1024**3  # 2 GiB
DEFAULT_SHUTDOWN_GRACE_S = 10.0   # then running jobs are put back in the queue (service.jobs)

# How a field is named to the user: the ``antid serve`` option that sets it.
OPTION_NAMES = {"store": "--store", "db": "--db", "workers": "--workers", "max_upload": "--max-upload",
                "token": "ANTID_TOKEN", "token_file": "--token-file", "shutdown_grace_s": "--shutdown-grace",
                "no_auth": "--no-auth"}
NO_AUTH_HINT = "give a token, or serve without one explicitly with --no-auth"

TOKEN_CHARS = re.compile(r"[!-~]+")   # what a bearer token can be in a header: visible ASCII, no spaces
_SIZE = re.compile(r"\s*(\d+(?:\.\d+)?)\s*([kmgt]?)(i?)b?\s*", re.IGNORECASE)


def parse_size(text: str | int) -> int:
    """Bytes from a size such as ``1048576``, ``512M`` or ``2GiB``.

    Parameters
    ----------
    text : str or int
        A number of bytes with an optional unit: k, M, G, T are powers of 1000,
        KiB, MiB, GiB, TiB powers of 1024 (case-insensitive, a trailing ``b`` optional).
        An int is taken as bytes.

    Returns
    -------
    int
        The size in bytes.

    Raises
    ------
    ValueError
        ``text`` is not a size.
    """
    if isinstance(text, int) and not isinstance(text, bool):
        return text
    m = _SIZE.fullmatch(str(text))
    if not m or (m.group(3) and not m.group(2)):
        raise ValueError(f"not a size: {text!r} (e.g. 2GiB, 500M, 1048576)")
    power = "kmgt".find(m.group(2).lower()) + 1 if m.group(2) else 0
    return int(float(m.group(1)) * (1024 if m.group(3) else 1000) ** power)


def database_url(text: str | None, store: Path) -> str:
    """The SQLAlchemy URL for ``--db``: a SQLite file by default, PostgreSQL through psycopg 3.

    Parameters
    ----------
    text : str or None
        As given to ``--db``: ``postgresql://`` and ``postgres://`` name the psycopg 3 driver,
        which is the one installed (SQLAlchemy's default for the bare scheme is psycopg2);
        ``postgresql+DRIVER://`` and ``sqlite:`` URLs are taken as they are; a plain path
        means a SQLite file. None: ``STORE/antid.sqlite3``.
    store : Path
        The store directory (for the default SQLite file).

    Returns
    -------
    str
        The URL.

    Raises
    ------
    AntidError
        Another database scheme (only SQLite and PostgreSQL are supported).
    """
    if not text:
        return f"sqlite:///{(Path(store) / 'antid.sqlite3').resolve()}"
    for scheme in ("postgresql://", "postgres://"):
        if text.startswith(scheme):
            return "postgresql+psycopg://" + text[len(scheme):]
    if text.startswith(("postgresql+", "sqlite:")):
        return text
    if "://" in text:
        raise AntidError(f"--db {text.split('://')[0]}://...: only sqlite and postgresql databases are supported")
    return f"sqlite:///{Path(text).resolve()}"


# the least value of each bounded setting and what the one-line error says below it
_LEAST = {"workers": (1, "need at least one worker"), "max_upload": (1, "must be positive"),
          "shutdown_grace_s": (0, "must be 0 or more seconds")}


class Settings(BaseSettings):
    """Everything ``create_app`` needs; ``antid serve`` fills it from its options and the environment.

    Parameters
    ----------
    store : Path
        Directory of the log store (``--store``; default ``./antid-data``).
    db : str or None
        The database as given to ``--db`` (see ``database_url``); None: SQLite in the store.
    workers : int
        Identification worker processes (``--workers``, at least 1).
    max_upload : int
        Largest accepted log in bytes (``--max-upload``; also ``"512M"``, ``"2GiB"``).
    token : str or None
        The bearer token every ``/v1`` route then needs (``ANTID_TOKEN``); None: no auth.
    token_file : Path or None
        A file holding the token (``--token-file``); it wins over ``token``.
    no_auth : bool
        Serve without a token, explicitly (``--no-auth``): an empty ``ANTID_TOKEN`` or token
        file is refused otherwise (it would disable auth silently), and a token with it is
        refused too (which was meant?).
    shutdown_grace_s : float
        On a stop, seconds running jobs get to finish before they go back to the queue.
    """

    model_config = SettingsConfigDict(env_prefix="ANTID_", env_ignore_empty=True, extra="forbid")

    store: Path = Path("antid-data")
    db: str | None = None
    workers: int = Field(2, description="identification worker processes")
    max_upload: int = DEFAULT_MAX_UPLOAD
    token: str | None = None
    token_file: Path | None = None
    shutdown_grace_s: float = DEFAULT_SHUTDOWN_GRACE_S
    no_auth: bool = False

    @field_validator("max_upload", mode="before")
    @classmethod
    def _size(cls, value: Any) -> Any:
        return parse_size(value) if isinstance(value, str) else value

    @field_validator("workers", "max_upload", "shutdown_grace_s")
    @classmethod
    def _bounds(cls, value: float, info: ValidationInfo) -> float:
        least, words = _LEAST[info.field_name]
        if not value >= least:
            raise ValueError(words)
        return value

    @field_validator("db")
    @classmethod
    def _db(cls, value: str | None) -> str | None:
        if value:
            database_url(value, Path("."))  # refuses other schemes now rather than at the first query
        return value or None

    @model_validator(mode="after")
    def _read_token(self) -> Settings:
        if self.token_file is not None:
            try:
                token = self.token_file.read_text().strip()
            except OSError as exc:
                raise ValueError(f"--token-file {self.token_file}: {exc.strerror}") from None
            if not token and not self.no_auth:
                raise ValueError(f"--token-file {self.token_file}: the file is empty; {NO_AUTH_HINT}")
            self.token = token or None
        elif self.token is not None and not self.token.strip() or self.token is None and _empty_env_token():
            if not self.no_auth:   # ANTID_TOKEN= is dropped by env_ignore_empty: looked for here
                raise ValueError(f"the token (ANTID_TOKEN) is empty; {NO_AUTH_HINT}")
            self.token = None
        if self.token is not None and not TOKEN_CHARS.fullmatch(self.token):
            raise ValueError("the token (ANTID_TOKEN or --token-file) must be printable ASCII without spaces "
                             "(it is sent as 'Authorization: Bearer <token>')")
        if self.no_auth and self.token is not None:
            raise ValueError("--no-auth: but a token is given too (ANTID_TOKEN or --token-file); give one or the other")
        return self

    @property
    def db_url(self) -> str:
        """The SQLAlchemy URL of the database (``database_url(db, store)``)."""
        return database_url(self.db, self.store)


def _empty_env_token() -> bool:
    """Whether the environment sets ``ANTID_TOKEN`` to nothing (or blanks): not the same as unset."""
    return any(k.upper() == "ANTID_TOKEN" and not v.strip() for k, v in os.environ.items())


def _one_line(exc: ValidationError) -> str:
    """The first problem pydantic found, as ``--option VALUE: reason``."""
    err = exc.errors(include_url=False)[0]
    msg = str(err.get("msg", "invalid")).removeprefix("Value error, ")
    loc = [str(x) for x in err.get("loc", ())]
    if not loc:  # the model validator: its message names what it is about
        return msg
    name = OPTION_NAMES.get(loc[0], loc[0])
    if msg.startswith(name):  # the validator's message names it already (database_url's)
        return msg
    value = err.get("input")
    shown = f" {value}" if isinstance(value, (str, int, float, Path)) and name != "ANTID_TOKEN" else ""
    return f"{name}{shown}: {msg}"


def load_settings(**values: Any) -> Settings:
    """``Settings`` from ``values`` (None values left out) and the environment.

    Parameters
    ----------
    **values
        Field values, e.g. from command-line options; a None value means "not given", so
        the environment or the default applies.

    Returns
    -------
    Settings
        The validated settings.

    Raises
    ------
    AntidError
        A value is invalid; the one-line message names the option (``--workers 0: ...``).
    """
    try:
        return Settings(**{k: v for k, v in values.items() if v is not None})
    except ValidationError as exc:
        raise AntidError(_one_line(exc)) from None
