"""What a model is compared with: the built-in designs, a model's analytical reference, its log's measured FRF.

- ``/v1/designs``: the built-in antennas' analytical models (``antid model NAME --json``) and
  their frequency responses, so a page can compare an identified model with its design.
- ``/v1/models/{id}/reference``: the model's analytical reference (``service.digests``: a
  stored analytical model of its axis, else the design its drive was fitted against).
- ``/v1/models/{id}/measured``: the H1 FRF of the model's log over its signals
  (``service.measured``), for the Bode overlay.
- ``/v1/compare?a=&b=``: two models (or a model and ``design:NAME``), modes matched by frequency.
"""
from __future__ import annotations

from datetime import datetime, timezone
from typing import Annotated, Any

import orjson
from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from antid.analytical.antennas import builtin_names
from antid.modeldoc import ModelDocument

from ...digests import design_document, load_digests, reference_for
from ...labels import one_line
from ...measured import measured_frf
from ...response import frequency_grid, frf_payload
from ...tables import JobRow, LogRow, ModelRow
from ...trend import MODE_TOLERANCE, digest, intervals_disjoint, match_modes, signal_names
from ..deps import ERRORS, Services, SvcDep, get_or_404
from .models import FreqQuery, PointsQuery

__all__ = ["router"]

router = APIRouter(tags=["references"])

_EPOCH = datetime(1970, 1, 1, tzinfo=timezone.utc)   # a design has no test time


def _design(name: str) -> ModelDocument:
    try:
        return design_document(name)
    except KeyError:
        raise HTTPException(404, f"no built-in design {name!r} (built-in: {', '.join(builtin_names())})") from None


@router.get("/designs")
def designs() -> dict[str, list[str]]:
    """The built-in designs (``antid model NAME``), e.g. for ``drive`` in an identification.
    """
    return {"designs": builtin_names()}


@router.get("/designs/{name}", responses={200: {"description": "the design's analytical antid.model document",
                                                "content": {"application/json": {"schema": {"type": "object"}}}},
                                          404: ERRORS[404]})
def design(name: str) -> dict[str, Any]:
    """The analytical model of a built-in design (as ``antid model NAME --json``).
    """
    return _design(name).to_dict()


@router.get("/designs/{name}/frf", responses={404: ERRORS[404], 422: ERRORS[422]})
def design_frf(name: str, fmin: FreqQuery = None, fmax: FreqQuery = None, n: PointsQuery = 500) -> dict[str, Any]:
    """The design's frequency response, as ``/v1/models/{id}/frf``.
    """
    doc = _design(name)
    return frf_payload(doc, f"design:{name}", frequency_grid(doc, fmin, fmax, n))


def _reference(svc: Services, model_id: str):
    with svc.db.read() as s:
        row = get_or_404(s, ModelRow, model_id, "model")
        antenna, axis, job_id = row.antenna, row.axis, row.job_id
        job = s.get(JobRow, job_id) if job_id else None
        design = (job.params or {}).get("drive") if job is not None else None
    ref = reference_for(load_digests(svc.db, svc.digests, antenna=antenna, axis=axis), design)
    if ref is None or ref.model == model_id:
        raise HTTPException(404, f"model {model_id} has no analytical reference: no analytical model of its axis is "
                                 "stored, and its drive was not fitted against a design")
    return ref


@router.get("/models/{model_id}/reference", responses={404: ERRORS[404]})
def model_reference(model_id: str, svc: SvcDep) -> dict[str, Any]:
    """The model's analytical reference: ``source`` (``model <id>`` or ``design <name>``), ``model``
    or ``design``, and its ``document``.
    """
    ref = _reference(svc, model_id)
    return {"source": ref.source, "model": ref.model, "design": ref.design, "document": ref.document(svc.db)}


@router.get("/models/{model_id}/reference/frf", responses={404: ERRORS[404], 422: ERRORS[422]})
def model_reference_frf(model_id: str, svc: SvcDep, fmin: FreqQuery = None, fmax: FreqQuery = None,
                        n: PointsQuery = 500) -> dict[str, Any]:
    """The analytical reference's frequency response (as ``/frf``), with its ``source``.
    """
    ref = _reference(svc, model_id)
    doc = ModelDocument.from_dict(ref.document(svc.db)) if ref.design is None else design_document(ref.design)
    return {**frf_payload(doc, ref.model or f"design:{ref.design}", frequency_grid(doc, fmin, fmax, n)),
            "source": ref.source}


@router.get("/models/{model_id}/measured", responses={404: ERRORS[404], 422: ERRORS[422]})
async def model_measured(model_id: str, svc: SvcDep,
                         n: Annotated[int, Query(ge=2, le=20000, description="lines kept at most")] = 1000
                         ) -> Response:
    """The measured FRF (H1, Welch) of the model's log, every output over every input:
    ``H`` indexed [output][input] of ``{"re", "im"}``, ``coherence``, ``band_hz``.
    """
    return Response(orjson.dumps(await run_in_threadpool(_measured, svc, model_id, n)),
                    media_type="application/json")


def _measured(svc: Services, model_id: str, n: int) -> dict[str, Any]:
    with svc.db.read() as s:
        row = get_or_404(s, ModelRow, model_id, "model")
        inputs, outputs = signal_names(row.document)
        log = get_or_404(s, LogRow, row.log_id, "log")
        sha, size, log_id = log.sha256, log.size, log.id
    found = svc.store.check(sha, size)
    if found.state != "ok":
        raise HTTPException(404, f"log {log_id}: {found.problem}")
    path = svc.store.path(sha)
    try:
        return {"model": model_id, "log": log_id, "inputs": inputs, "outputs": outputs,
                **measured_frf(path, sha, inputs, outputs, n)}
    except ValueError as exc:   # FieldLogError, AntidError: the log cannot give it
        raise HTTPException(422, one_line(exc, {str(path): f"log {log_id}"})) from None


def _compared(svc: Services, ref: str) -> tuple[dict[str, Any], Any]:
    """(what a side is, its digest) for a model id or ``design:NAME``."""
    if ref.startswith("design:"):
        name = ref.split(":", 1)[1]
        doc = _design(name).to_dict()
        return {"ref": ref, "model": None, "design": name}, digest(ref, doc, _EPOCH, design=name)
    with svc.db.read() as s:
        row = get_or_404(s, ModelRow, ref, "model")
        meta = (s.get(LogRow, row.log_id).meta or {}) if row.log_id else {}
        return ({"ref": ref, "model": ref, "design": None},
                digest(ref, row.document, row.created_at, meta=meta, log=row.log_id))


def _side(what: dict[str, Any], d) -> dict[str, Any]:
    return {**what, "kind": d.kind, "antenna": d.antenna, "axis": d.axis,
            "time": None if what["design"] else d.summary()["time"], "verdict": d.verdict,
            "inputs": d.inputs, "outputs": d.outputs}


def _pair(a: dict[str, Any] | None, b: dict[str, Any] | None) -> dict[str, Any]:
    both = a is not None and b is not None
    return {"a": a, "b": b,
            "delta_hz": b["frequency_hz"] - a["frequency_hz"] if both else None,
            "delta_percent": 100 * (b["frequency_hz"] / a["frequency_hz"] - 1) if both else None,
            "delta_damping": b["damping"] - a["damping"] if both else None,
            "changed": both and (intervals_disjoint(a["ci95"]["frequency_hz"], b["ci95"]["frequency_hz"])
                                 or intervals_disjoint(a["ci95"]["damping"], b["ci95"]["damping"]))}


@router.get("/compare", responses={404: ERRORS[404]})
def compare(svc: SvcDep, a: Annotated[str, Query(max_length=100, description="a model id, or design:NAME")],
            b: Annotated[str, Query(max_length=100, description="a model id, or design:NAME")]) -> dict[str, Any]:
    """Two models side by side: their modes matched by frequency as the trend matches them
    (``service.trend.match_modes``) with the differences b − a (``changed``: 95 % intervals apart),
    and their drive parameters with the differences.
    """
    (wa, da), (wb, db) = _compared(svc, a), _compared(svc, b)
    matched = match_modes([m["frequency_hz"] for m in da.modes], [m["frequency_hz"] for m in db.modes])
    by_a = {i: j for j, i in matched.items()}
    rows = [_pair(m, db.modes[by_a[i]] if i in by_a else None) for i, m in enumerate(da.modes)]
    rows += [_pair(None, m) for j, m in enumerate(db.modes) if j not in matched]
    rows.sort(key=lambda r: (r["a"] or r["b"])["frequency_hz"])
    drive = []
    for name in dict.fromkeys([*da.drive, *db.drive]):
        pa, pb = da.drive.get(name), db.drive.get(name)
        delta = pb["value"] - pa["value"] if pa and pb else None
        drive.append({"name": name, "a": pa, "b": pb, "delta": delta,
                      "delta_percent": 100 * delta / pa["value"] if delta is not None and pa["value"] else None,
                      "changed": bool(pa and pb and intervals_disjoint(pa["ci95"], pb["ci95"]))})
    return {"a": _side(wa, da), "b": _side(wb, db), "modes": rows, "drive": drive,
            "rule": f"modes matched by frequency, nearest first, within {100 * MODE_TOLERANCE:g} %"}
