"""Stored models as ``service.trend.Digest``: loaded once per model, and the analytical reference of an axis.

A model's document, its log's metadata and its job's ``drive`` never change once stored, so
a digest is made once and kept (``Services.digests``, bounded); only the rows' ids, axes and
kinds are read per request. The analytical reference of a model or axis is the latest stored
model of kind ``analytical`` of that antenna and axis, else the built-in design its drive
was fitted against (``antid.analytical.loop.analytical_document``, made once per design).
"""
from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Any

from sqlalchemy import select

from antid.analytical.antennas import MultiAxisConfig, builtin_names, load_antenna
from antid.analytical.loop import analytical_document
from antid.modeldoc import ModelDocument

from .db import Database
from .tables import JobRow, LogRow, ModelRow
from .trend import Digest, digest

__all__ = ["MAX_DIGESTS", "Reference", "design_document", "load_digests", "reference_for"]

MAX_DIGESTS = 50_000        # a digest is ~1 KB: the cache stays far below the documents' size
_CHUNK = 500                # ids per IN (...) query


def _fetch(db: Database, ids: Sequence[str]) -> list[Digest]:
    out = []
    with db.read() as s:
        for k in range(0, len(ids), _CHUNK):
            q = (select(ModelRow.id, ModelRow.document, ModelRow.created_at, ModelRow.log_id, LogRow.meta,
                        JobRow.params)
                 .outerjoin(LogRow, LogRow.id == ModelRow.log_id).outerjoin(JobRow, JobRow.id == ModelRow.job_id)
                 .where(ModelRow.id.in_(ids[k:k + _CHUNK])))
            for mid, doc, created, log_id, meta, params in s.execute(q):
                out.append(digest(mid, doc, created, meta=meta, design=(params or {}).get("drive"), log=log_id))
    return out


def load_digests(db: Database, cache: dict[str, Digest], antenna: Any = ..., axis: Any = ...) -> list[Digest]:
    """The digests of the stored models (of one antenna and axis if given), oldest stored first.

    Parameters
    ----------
    db : Database
        The database.
    cache : dict
        Model id -> digest, filled here (``Services.digests``).
    antenna, axis : str or None, optional
        Only that antenna and axis (None: models without one); not given: all.

    Returns
    -------
    list of Digest
        One per model row.
    """
    q = select(ModelRow.id).order_by(ModelRow.created_at, ModelRow.id)
    for column, value in ((ModelRow.antenna, antenna), (ModelRow.axis, axis)):
        if value is not ...:
            q = q.where(column.is_(None) if value is None else column == value)
    with db.read() as s:
        ids = list(s.scalars(q))
    missing = [i for i in ids if i not in cache]
    for d in _fetch(db, missing):
        if len(cache) >= MAX_DIGESTS:
            cache.pop(next(iter(cache)), None)
        cache[d.id] = d
    return [cache[i] for i in ids if i in cache]


@dataclass
class Reference:
    """An analytical reference: a stored model, or a built-in design.

    Parameters
    ----------
    source : str
        ``model <id>`` or ``design <name>``.
    digest : Digest
        Its digest.
    model : str or None
        The stored model's id.
    design : str or None
        The design's name.
    """

    source: str
    digest: Digest
    model: str | None = None
    design: str | None = None

    def document(self, db: Database) -> dict[str, Any]:
        """The reference's model document.

        Parameters
        ----------
        db : Database
            Where a stored reference is read from.

        Returns
        -------
        dict
            The document.
        """
        if self.design is not None:
            return design_document(self.design).to_dict()
        with db.read() as s:
            return s.get(ModelRow, self.model).document


@functools.lru_cache(maxsize=16)
def design_document(name: str) -> ModelDocument:
    """The analytical model of built-in design ``name`` (made once; designs do not change).

    Parameters
    ----------
    name : str
        A built-in antenna (``builtin_names()``).

    Returns
    -------
    ModelDocument
        ``analytical_document(load_antenna(name))``.

    Raises
    ------
    KeyError
        ``name`` is not a built-in design.
    """
    if name not in builtin_names():
        raise KeyError(name)
    cfg = load_antenna(name)
    if isinstance(cfg, MultiAxisConfig):   # the analytical model is one axis's (``antid model`` refuses it too)
        cfg = cfg.single("a design's analytical model")
    return analytical_document(cfg)


@functools.lru_cache(maxsize=16)
def _design_digest(name: str) -> Digest:
    return digest(f"design:{name}", design_document(name).to_dict(), datetime.now(timezone.utc), design=name)


def reference_for(digests: Sequence[Digest], design: str | None) -> Reference | None:
    """The analytical reference of an axis (module docstring).

    Parameters
    ----------
    digests : sequence of Digest
        The axis's models.
    design : str or None
        The design the latest identified model's drive was fitted against.

    Returns
    -------
    Reference or None
        None when the axis has no stored analytical model and no known design.
    """
    stored = [d for d in digests if d.kind == "analytical"]
    if stored:
        d = max(stored, key=lambda d: (d.created_at, d.id))
        return Reference(f"model {d.id}", d, model=d.id)
    if design and design in builtin_names():
        return Reference(f"design {design}", _design_digest(design), design=design)
    return None
