"""``/v1/identify``: several stored logs identified as one experiment; the queueing both
identification routes share (``POST /v1/logs/{id}/identify`` is the one-log case).

What can be judged before a log is read is judged here, at the request (422): the body's
schema, a signal named twice or as both an input and an output (``IdentifyIn``), those
checks again on the selectors a log's ``antid.test`` record supplies, a selector whose topic
no log has, an input held constant in every log (the upload's inspect report says so), logs
of different rates, an unknown drive; an unknown log is 404, as it is in a path. What only
the identification finds (too little data, no coherent band) fails the job, with the
library's one-line message.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from fastapi import APIRouter, HTTPException
from starlette.concurrency import run_in_threadpool

import fieldlogs

from ...schemas import IdentifyLogsIn, JobCreated
from ...tables import JobRow, JobState, LogRow
from ..deps import ERRORS, Services, SvcDep, get_or_404

__all__ = ["queue_identification", "router"]

router = APIRouter(tags=["identify"])


def _check_drive(params: dict[str, Any]) -> None:
    """A drive fit needs a built-in design of one axis (its drive parameters are one axis's)."""
    if "drive" in params:
        from antid.analytical.antennas import MultiAxisConfig, builtin_names, load_antenna

        if params["drive"] not in builtin_names():
            raise HTTPException(422, f"drive {params['drive']!r}: no such built-in antenna "
                                     f"(built-in: {', '.join(builtin_names())})")
        cfg = load_antenna(params["drive"])
        if isinstance(cfg, MultiAxisConfig):
            raise HTTPException(422, f"drive {params['drive']!r}: a design of the {' and '.join(cfg.axis_names)} "
                                     f"axes; a drive fit takes one axis's design")


def _selectors(row: LogRow, params: dict[str, Any]) -> tuple[list[str], list[str]]:
    """The log's canonical (inputs, outputs): the request's, else its ``antid.test`` record's."""
    given = {}
    for key in ("input", "output"):
        given[key] = params.get(key) or (row.meta or {}).get(key)
        if not given[key]:
            raise HTTPException(422, f"{key}: not given, and log {row.id} has no antid.test metadata naming it")
    try:
        return fieldlogs.parse_selectors(given["input"], given["output"], where=f"log {row.id}: ")
    except fieldlogs.FieldLogError as exc:
        raise HTTPException(422, str(exc)) from None


def _check_topics(rows: Sequence[LogRow], params: dict[str, Any]) -> None:
    """Refuse at once a selector whose topic the logs lack (the job would only fail later): an
    output must be in every log, an input in one at least (a log of one axis's test need not
    record the other axis's command); and a drive fit of several signals."""
    for row in rows:
        ins, outs = _selectors(row, params)
        if "drive" in params and (len(ins), len(outs)) != (1, 1):
            raise HTTPException(422, f"drive: the drive fit takes one input and one output, log {row.id} gives "
                                     f"{len(ins)} × {len(outs)} ({', '.join(ins)} -> {', '.join(outs)})")
        for key, sels, logs in (("input", ins, rows), ("output", outs, [row])):
            for sel in sels:
                topic = fieldlogs.parse_selector(sel).topic
                if not any(topic in {c["topic"] for c in r.channels} for r in logs):
                    topics = sorted(c["topic"] for c in row.channels)
                    where = f"log {row.id} has" if len(logs) == 1 else "none of the logs has"
                    raise HTTPException(422, f"{key} {sel!r}: {where} no topic {topic!r} "
                                             f"(topics of log {row.id}: {', '.join(topics) or 'none'})")


def _signal(row: LogRow, sel: str) -> dict | None:
    """The upload's inspect report of one signal of the log (``fieldlogs.SignalInfo``), if any."""
    return next((s for s in (row.info or {}).get("signals", []) if s.get("selector") == sel), None)


def _rate(row: LogRow, sels: Sequence[str]) -> float | None:
    """The log's sample rate as ``read_signals`` takes it: its ``sample_rate_hz`` metadata, else
    the first selected signal's recorded rate."""
    meta = (row.meta or {}).get("sample_rate_hz")
    try:
        if meta is not None:
            return float(meta)
    except ValueError:
        return None
    for sel in sels:
        info = _signal(row, sel)
        if info and info.get("rate_hz"):
            return float(info["rate_hz"])
    return None


def _check_data(rows: Sequence[LogRow], params: dict[str, Any]) -> None:
    """Refuse at once what the logs' inspect reports already tell: an input constant (or absent)
    in every log excites no column of the model, and logs of different rates are no one grid."""
    sels = [_selectors(row, params) for row in rows]
    for sel in sels[0][0]:
        known = [i for i in (_signal(row, sel) for row in rows) if i is not None]
        if known and all(i.get("constant") for i in known):      # reports of older uploads say nothing
            raise HTTPException(422, f"input {sel!r} is constant in every log: nothing excites it")
    rates = [(row.id, _rate(row, ins + outs)) for row, (ins, outs) in zip(rows, sels)]
    known = [(i, r) for i, r in rates if r]
    if known and any(abs(r - known[0][1]) > 1e-6 * known[0][1] for _, r in known):
        raise HTTPException(422, "the logs have different sample rates: "
                                 + ", ".join(f"log {i} {r:g} Hz" for i, r in known))


def queue_identification(svc: Services, log_ids: Sequence[str], params: dict[str, Any]) -> JobCreated:
    """Check an identification of the stored logs ``log_ids`` and queue it.

    Parameters
    ----------
    svc : Services
        The service.
    log_ids : sequence of str
        The logs, one experiment each; the job's ``log`` is the first.
    params : dict
        The request's options (``IdentifyIn.model_dump(exclude_none=True)``); several logs
        are kept in it as ``logs``.

    Returns
    -------
    JobCreated
        The queued job's id.

    Raises
    ------
    HTTPException
        404 for an unknown log, 422 for options that cannot apply to the logs.
    """
    _check_drive(params)
    if len(log_ids) > 1:
        params = {**params, "logs": list(log_ids)}
    with svc.db.write() as s:
        rows = [get_or_404(s, LogRow, log_id, "log") for log_id in log_ids]
        for row in rows:   # its messages are damaged (service.descriptions): no job could read it
            if (row.info or {}).get("error"):
                raise HTTPException(422, f"log {row.id} cannot be read: {row.info['error']}")
        _check_topics(rows, params)
        _check_data(rows, params)
        job = JobRow(log_id=log_ids[0], params=params, state=JobState.QUEUED, progress=0.0, attempt=1)
        s.add(job)
        s.flush()
        job_id = job.id
    svc.runner.submit(job_id)
    return JobCreated(job=job_id)


@router.post("/identify", status_code=202, response_model=JobCreated,
             responses={404: ERRORS[404], 422: ERRORS[422], 507: ERRORS[507]})
async def identify_logs(body: IdentifyLogsIn, svc: SvcDep) -> JobCreated:
    """Start identification of one model from several stored logs, each one experiment of it
    (an input a log does not excite is allowed); poll ``GET /v1/jobs/{job}``.
    """
    params = body.model_dump(exclude_none=True)
    log_ids = params.pop("logs")
    await svc.descriptions.ready(log_ids)   # their signals tell what is refused at once
    return await run_in_threadpool(queue_identification, svc, log_ids, params)
