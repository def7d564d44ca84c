"""Service settings: where data live, how many workers, limits, the token."""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from antid.errors import AntidError

DEFAULT_MAX_UPLOAD = 2 * 1024**3  # 2 GiB
DEFAULT_SHUTDOWN_GRACE_S = 10.0   # then running jobs are put back in the queue (service.jobs)


def database_url(text: str | None, store: Path) -> str:
    """SQLAlchemy URL for ``--db``: a SQLite file by default, PostgreSQL through psycopg 3.

    ``postgresql://`` and ``postgres://`` name the psycopg 3 driver, which is the one
    installed (SQLAlchemy's default for the bare scheme is psycopg2). A plain path
    means a SQLite file.
    """
    if not text:
        return f"sqlite:///{(store / 'antid.sqlite3').resolve()}"
    for scheme in ("postgresql://", "postgres://"):
        if text.startswith(scheme):
            return "postgresql+psycopg://" + text[len(scheme):]
    if text.startswith(("postgresql+", "sqlite:")):
        return text
    if "://" in text:
        raise AntidError(f"--db {text.split('://')[0]}://...: only sqlite and postgresql databases are supported")
    return f"sqlite:///{Path(text).resolve()}"


@dataclass
class Settings:
    """Everything ``create_app`` needs; ``antid serve`` fills it from its options."""

    store: Path = field(default_factory=lambda: Path("antid-data"))
    db: str | None = None  # as given to --db; see database_url
    workers: int = 2
    max_upload: int = DEFAULT_MAX_UPLOAD
    token: str | None = None
    shutdown_grace_s: float = DEFAULT_SHUTDOWN_GRACE_S   # a stop waits this long for running jobs

    def __post_init__(self) -> None:
        self.store = Path(self.store)
        if self.workers < 1:
            raise AntidError(f"--workers {self.workers}: need at least one worker")
        if self.max_upload < 1:
            raise AntidError(f"--max-upload {self.max_upload}: must be positive")
        if not self.shutdown_grace_s >= 0:
            raise AntidError(f"--shutdown-grace {self.shutdown_grace_s}: must be 0 or more seconds")
        if self.token is not None and not self.token:
            raise AntidError("the token is empty")

    @property
    def db_url(self) -> str:
        return database_url(self.db, self.store)

    @classmethod
    def token_from(cls, token_file: str | None) -> str | None:
        """The bearer token: ``--token-file`` wins over ``ANTID_TOKEN``; None means no auth."""
        if token_file:
            try:
                token = Path(token_file).read_text().strip()
            except OSError as exc:
                raise AntidError(f"--token-file {token_file}: {exc.strerror}") from None
            if not token:
                raise AntidError(f"--token-file {token_file}: the file is empty")
            return token
        return os.environ.get("ANTID_TOKEN") or None
