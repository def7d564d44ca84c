"""``/v1/antennas``: the fleet (every antenna axis and its latest model) and an axis's trend.

The rules (test time, modes matched by frequency, changes flagged when consecutive 95 %
intervals do not overlap) are ``service.trend``'s; each answer states them in ``rule``.
An antenna or axis that models lack is ``-`` in a path.
"""
from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException

from ...digests import load_digests, reference_for
from ...trend import Digest, axis_trend
from ..deps import ERRORS, Services, SvcDep

__all__ = ["NONE", "router"]

router = APIRouter(prefix="/antennas", tags=["fleet"])

NONE = "-"   # an antenna or axis the models do not name, in a path


def _trend(antenna: str | None, axis: str | None, digests: list[Digest]) -> dict[str, Any]:
    tests = [d for d in digests if d.kind != "analytical"]
    design = next((d.design for d in reversed(sorted(tests, key=lambda d: d.time)) if d.design), None)
    ref = reference_for(digests, design)
    return axis_trend(antenna, axis, digests, ref.digest if ref else None, ref.source if ref else None)


def _fleet(svc: Services) -> list[dict[str, Any]]:
    groups: dict[tuple[str | None, str | None], list[Digest]] = {}
    for d in load_digests(svc.db, svc.digests):
        groups.setdefault((d.antenna, d.axis), []).append(d)
    out = []
    for (antenna, axis), ds in groups.items():
        trend = _trend(antenna, axis, ds)
        tests = [d for d in ds if d.kind != "analytical"]
        latest = max(tests, key=lambda d: (d.time, d.created_at, d.id)) if tests else None
        flags = [{"parameter": p["name"], "label": p["label"], **f} for p in trend["parameters"] for f in p["flags"]]
        history = [{"model": d.id, "kind": d.kind, "time": t["time"], "log": d.log, "verdict": d.verdict}
                   for d, t in zip(ds, (d.summary() for d in ds))]
        history.sort(key=lambda h: h["time"])
        out.append({"antenna": antenna, "axis": axis, "tests": len(tests), "models": len(ds),
                    "analytical": trend["analytical"], "latest": latest.summary() if latest else None,
                    "flags": flags, "history": history})
    out.sort(key=lambda a: (a["antenna"] or "", a["axis"] or ""))
    return out


@router.get("")
def fleet(svc: SvcDep) -> dict[str, Any]:
    """Every antenna axis with its latest identified model (test time, modes, drive against
    analytical, verdict), the changes its trend flags, and its models (``history``: id, kind,
    test time, log, verdict, in time order).
    """
    return {"axes": _fleet(svc)}


@router.get("/{antenna}/axes/{axis}/trend", responses={404: ERRORS[404]})
def trend(antenna: str, axis: str, svc: SvcDep) -> dict[str, Any]:
    """Every identified parameter of the axis over test time (drive parameters, each mode's
    frequency and damping) with its 95 % interval and analytical value; ``flags`` name the
    changes larger than the intervals allow (``rule`` says how modes are matched and flagged).
    """
    a, x = (None if v == NONE else v for v in (antenna, axis))
    digests = load_digests(svc.db, svc.digests, antenna=a, axis=x)
    if not digests:
        raise HTTPException(404, f"no model of antenna {antenna!r} axis {axis!r}")
    return _trend(a, x, digests)
