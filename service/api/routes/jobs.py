"""``/v1/jobs``: the state of an identification job."""
from __future__ import annotations

from fastapi import APIRouter
from starlette.concurrency import run_in_threadpool

from ...schemas import JobOut
from ...tables import JobRow
from ..deps import ERRORS, Services, SvcDep, get_or_404

__all__ = ["router"]

router = APIRouter(prefix="/jobs")


@router.get("/{job_id}", response_model=JobOut, responses={404: ERRORS[404]})
async def get_job(job_id: str, svc: SvcDep) -> JobOut:
    """A job's state, progress and outcome (its model's id once ``done``).
    """
    # the read alone in the thread pool: a sync route would go there twice (the handler, then the
    # response's validation), each time waiting for the event loop's turn, which is long under load
    return await run_in_threadpool(_job, svc, job_id)


def _job(svc: Services, job_id: str) -> JobOut:
    with svc.db.read() as s:
        return JobOut.from_row(get_or_404(s, JobRow, job_id, "job"))
