"""A stored log's full description, made by a helper after its upload was answered.

An upload is checked without decoding every message (``fieldlogs.check_log`` in a helper,
``service.api.routes.logs``): its structure, its bytes by the data section's CRC, every
chunk's size against the limits on compression bombs, and its time span; the log is
recorded with that report, marked ``"described": false``. Its signals (samples, rate, gaps,
non-finite samples, constant) and their issues take decoding every message
(``fieldlogs.inspect_log``: ~30 MB/s), which a helper does right after the upload
(``start``); what needs them waits for it (``ready``:
``GET /v1/logs/{id}``, and identifications, which refuse an unexcited input or mixed rates
from them), and a log whose description a stop interrupted is described when it is next
needed. A log whose messages turn out damaged (or a chunk the check left compressed, whose
content belies its header) keeps the reader's line as ``error`` (and among its issues):
identifications of it are refused with it.
"""
from __future__ import annotations

import asyncio
import logging
from collections.abc import Sequence
from typing import Any

from fastapi import HTTPException
from sqlalchemy import select
from starlette.concurrency import run_in_threadpool

import fieldlogs

from .db import Database
from .labels import one_line, relabel
from .offload import Offload, Shared, log_seconds
from .store import BlobStore
from .tables import LogRow

__all__ = ["PENDING", "Descriptions", "undescribed"]

log = logging.getLogger("antid.service")

PENDING = "described"   # in a log's info: False while it holds the upload's check alone


def undescribed(info: dict[str, Any] | None) -> bool:
    """Whether a log's info is the upload's check, its signals not described yet."""
    return (info or {}).get(PENDING) is False


class Descriptions:
    """The descriptions being made.

    Parameters
    ----------
    db : Database
        Where the logs' rows are.
    store : BlobStore
        Where their bytes are.
    offload : Offload
        Where they are described.
    """

    def __init__(self, db: Database, store: BlobStore, offload: Offload) -> None:
        self.db, self.store, self.offload = db, store, offload
        self._running: Shared[None] = Shared()

    def start(self, log_id: str) -> None:
        """Describe a log just recorded, in the background."""
        self._running.start(log_id, lambda: self._describe(log_id))

    async def ready(self, log_ids: Sequence[str]) -> None:
        """Wait until the logs are described (unknown ids are left to the caller's 404).

        Parameters
        ----------
        log_ids : sequence of str
            The logs.
        """
        pending = await run_in_threadpool(self._pending, list(log_ids))
        await asyncio.gather(*(self._running.run(i, lambda i=i: self._describe(i)) for i in pending))

    def cancel(self) -> None:
        """Stop describing (at a stop: the logs are described when next needed)."""
        self._running.cancel()

    def _pending(self, log_ids: list[str]) -> list[str]:
        with self.db.read() as s:
            rows = s.execute(select(LogRow.id, LogRow.info).where(LogRow.id.in_(log_ids))).all()
        return [i for i, info in rows if undescribed(info)]

    def _row(self, log_id: str) -> tuple[str, int, str] | None:
        with self.db.read() as s:
            row = s.get(LogRow, log_id)
            if row is None or not undescribed(row.info):
                return None
            return row.sha256, row.size, row.info.get("path") or "upload"

    async def _describe(self, log_id: str) -> None:
        """Never raises: a description that fails for the server's sake (a helper's time, a stop)
        is left for the next time the log is needed."""
        found = await run_in_threadpool(self._row, log_id)
        if found is None:
            return
        sha, size, label = found
        path = self.store.path(sha)
        try:
            info = (await self.offload.run("the log's description", fieldlogs.inspect_log, str(path),
                                           timeout=log_seconds(size))).to_dict()
            error = None
        except fieldlogs.FieldLogError as exc:
            if not path.exists():   # deleted meanwhile, or lost: nothing to say of its messages
                return
            info, error = None, one_line(exc, {str(path): label})
        except HTTPException as exc:
            log.warning("log %s: not described: %s", log_id, exc.detail)
            return
        await run_in_threadpool(self._save, log_id, info and relabel(info, {str(path): label}), error)

    def _save(self, log_id: str, info: dict[str, Any] | None, error: str | None) -> None:
        with self.db.write() as s:
            row = s.get(LogRow, log_id)
            if row is None or not undescribed(row.info):
                return
            if info is None:   # the check's report stays, with the reader's line on the messages
                info = {k: v for k, v in row.info.items() if k != PENDING}
                info.update(error=error, issues=[*info.get("issues", []), error])
            row.info, row.channels, row.duration_s = info, info.get("channels") or [], info.get("duration_s")
