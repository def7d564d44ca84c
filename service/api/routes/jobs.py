"""``/v1/jobs``: the state of an identification job."""
from __future__ import annotations

from fastapi import APIRouter, Request

from ...schemas import JobOut
from ...tables import JobRow
from ..deps import ERRORS, get_or_404

__all__ = ["router"]

router = APIRouter(prefix="/jobs")


@router.get("/{job_id}", response_model=JobOut, responses={404: ERRORS[404]})
async def get_job(job_id: str, request: Request) -> JobOut:
    """A job's state, progress and outcome (its model's id once ``done``).
    """
    # the route clients poll: read on the loop (Database.loop_read), as a sync route or a trip to
    # the thread pool would wait for the loop's turn, which is long under load; the services
    # from the request, not SvcDep (a dependency less to solve, as GET /v1/models/{id})
    with request.app.state.services.db.loop_read() as s:
        return JobOut.from_row(get_or_404(s, JobRow, job_id, "job"))
