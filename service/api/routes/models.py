"""``/v1/models``: list the identified models, fetch or delete one, its frequency response and Bode plot."""
from __future__ import annotations

import json
from typing import Annotated

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response
from sqlalchemy import select
from starlette.concurrency import run_in_threadpool

from antid.modeldoc import ModelDocument

from ...plots import BODE_POINTS
from ...response import frequency_grid, frf_payload
from ...schemas import FrfMatrixOut, FrfOut, ModelSummary
from ...tables import ModelRow
from ..deps import ERRORS, Limit, Offset, Services, SvcDep, get_or_404

__all__ = ["MODEL_CACHE_SIZE", "router"]

router = APIRouter(prefix="/models")

MODEL_CACHE_SIZE = 1024  # serialised documents kept in memory; a model never changes once written

FreqQuery = Annotated[float | None, Query(gt=0, le=1e6, description="Hz")]
PointsQuery = Annotated[int, Query(ge=2, le=20000)]


def _model_document(svc: Services, model_id: str) -> dict:
    with svc.db.read() as s:
        return get_or_404(s, ModelRow, model_id, "model").document


def _model_doc(svc: Services, model_id: str) -> ModelDocument:
    return ModelDocument.from_dict(_model_document(svc, model_id))


@router.get("", response_model=list[ModelSummary])
def list_models(svc: SvcDep, antenna: str | None = None, axis: str | None = None, log_id: Annotated[
        str | None, Query(alias="log")] = None, limit: Limit = 100, offset: Offset = 0) -> list[ModelSummary]:
    """The stored models, oldest first, filtered by antenna, axis and log.
    """
    q = select(ModelRow).order_by(ModelRow.created_at, ModelRow.id)
    for column, value in ((ModelRow.antenna, antenna), (ModelRow.axis, axis), (ModelRow.log_id, log_id)):
        if value is not None:
            q = q.where(column == value)
    with svc.db.read() as s:
        return [ModelSummary.from_row(r) for r in s.scalars(q.limit(limit).offset(offset))]


@router.get("/{model_id}", responses={200: {"description": "the antid.model/2 document",
                                            "content": {"application/json": {"schema": {"type": "object"}}}},
                                      404: ERRORS[404]})
async def get_model(model_id: str, request: Request) -> Response:
    """One model's ``antid.model/2`` document.
    """
    # the services from the request, not SvcDep: a dependency less to solve is an eighth of the
    # app's time on the route asked for most (bench_service.py's model fetch)
    return Response(await _model_json(request.app.state.services, model_id), media_type="application/json")


@router.delete("/{model_id}", status_code=204, response_class=Response,
               responses={404: ERRORS[404], 507: ERRORS[507]})
def delete_model(model_id: str, svc: SvcDep) -> Response:
    """Delete a model (nothing depends on one; its job keeps the id, which then gives 404).
    """
    with svc.db.write() as s:
        s.delete(get_or_404(s, ModelRow, model_id, "model"))
    svc.forget_model(model_id)
    return Response(status_code=204)


async def _model_json(svc: Services, model_id: str) -> bytes:
    """The model's document as JSON, kept by id (a model never changes): the pool only on a miss."""
    body = svc.model_json.get(model_id)
    return body if body is not None else await run_in_threadpool(_load_model_json, svc, model_id)


def _load_model_json(svc: Services, model_id: str) -> bytes:
    with svc.db.read() as s:
        body = json.dumps(get_or_404(s, ModelRow, model_id, "model").document, separators=(",", ":")).encode()
    if len(svc.model_json) >= MODEL_CACHE_SIZE:
        svc.model_json.pop(next(iter(svc.model_json)), None)  # oldest first: good enough for immutable rows
    svc.model_json[model_id] = body
    return body


@router.get("/{model_id}/frf", response_model=FrfOut | FrfMatrixOut, responses={404: ERRORS[404], 422: ERRORS[422]})
def get_frf(model_id: str, svc: SvcDep, fmin: FreqQuery = None, fmax: FreqQuery = None,
            n: PointsQuery = 500) -> FrfOut | FrfMatrixOut:
    """Frequency response on ``n`` log-spaced points in [fmin, fmax] (default: 3 decades below Nyquist):
    a 1 × 1 model's ``real``/``imag``/``magnitude_db``/``phase_deg``; for several inputs or outputs
    every element, ``H[output][input]`` of ``{"re", "im"}``, with the ``inputs`` and ``outputs``.
    """
    doc = _model_doc(svc, model_id)
    payload = frf_payload(doc, model_id, frequency_grid(doc, fmin, fmax, n))
    return (FrfOut if doc.shape == (1, 1) else FrfMatrixOut).model_validate(payload)


@router.get("/{model_id}/bode.png", response_class=Response,
            responses={200: {"content": {"image/png": {"schema": {"type": "string", "format": "binary"}}}},
                       404: ERRORS[404], 422: ERRORS[422], 503: ERRORS[503]})
async def get_bode(model_id: str, request: Request, fmin: FreqQuery = None, fmax: FreqQuery = None,
                   n: Annotated[int, Query(ge=2, le=5000)] = BODE_POINTS) -> Response:
    """A Bode plot of the model (PNG), its modes marked; for several inputs or outputs a grid of
    elements, outputs down and inputs across (magnitude above phase).
    """
    # rendered in a helper process and kept (service.plots): matplotlib here would hold the GIL
    # that every other request needs; the document goes there as the JSON kept for GET. The
    # services from the request, not SvcDep, as GET /v1/models/{id}: the web page asks for it often
    svc = request.app.state.services
    return Response(await svc.plots.bode(model_id, fmin, fmax, n, lambda: _model_json(svc, model_id)),
                    media_type="image/png")
