"""An axis's identified parameters over time: the fleet view and the trend of ``/v1/antennas``.

Each stored model is reduced once to a ``Digest`` (its test time, flexible modes, drive
parameters and verdict; documents never change, so digests are cached by model id). A
trend is built from the digests of one antenna axis in test-time order:

- **Test time**: the log's ``antid.test`` metadata ``test_time`` or ``date`` (ISO 8601), else
  the start of the model's data (``provenance.time_range_ns[0]``) when that is a wall-clock
  time (after 2000-01-01: a log whose clock starts at 0 has no date), else the time the model
  was stored.
- **Modes are matched across models by frequency**: a track per structural mode, seeded by the
  analytical reference's flexible modes when there is one; each test's flexible modes are
  assigned to tracks greedily, the nearest pair first, each track and mode at most once, a
  pair only when ``|f - F| <= MODE_TOLERANCE * F`` (F the track's latest frequency, so a
  mode that drifts slowly keeps its track); a mode left over starts a track of its own.
- **A change is flagged** when the 95 % intervals of a parameter in two consecutive tests do
  not overlap (for symmetric intervals: ``|Δ| > 1.96 (σ₁ + σ₂)``, stricter than the z-test's
  ``1.96 √(σ₁² + σ₂²)``, so that a fleet of hundreds of axes does not cry wolf); a parameter the
  fit could not determine (``identifiable`` false) or without an interval is never flagged.
- **Analytical value**: from the latest stored model of kind ``analytical`` of the axis, else
  from the design the drive was fitted against (the job's ``drive``: its analytical document,
  and each drive parameter's own ``analytical``).

Documents of ``antid.model/1`` (``input``/``output``) and ``antid.model/2`` (``inputs``/
``outputs``) are read alike: only modes, drive, validation and provenance are used here.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Any

__all__ = ["MODE_TOLERANCE", "Digest", "axis_trend", "digest", "intervals_disjoint", "match_modes",
           "signal_names", "when_tested"]

MODE_TOLERANCE = 0.10     # relative frequency distance within which two models' modes are one mode
WALL_CLOCK_NS = 946_684_800 * 10**9   # 2000-01-01T00:00:00Z: log clocks before it count from the log's start
TIME_KEYS = ("test_time", "date")     # antid.test metadata that may date a test

@dataclass
class Digest:
    """What the fleet and trend views need of one stored model.

    Parameters
    ----------
    id : str
        The model's id.
    kind : str
        ``identified`` or ``analytical``.
    antenna, axis : str or None
        From the document.
    time : datetime
        The test's time (module docstring), UTC.
    time_source : str
        ``log metadata``, ``log clock`` or ``stored``.
    created_at : datetime
        When the model was stored.
    modes : list of dict
        The flexible modes: ``frequency_hz``, ``damping``, ``ci95`` (or None).
    drive : dict
        Drive parameter name -> ``value``, ``ci95``, ``analytical``, ``identifiable``, ``unit``.
    verdict : str or None
        The held-out validation's verdict (``consistent``, ``not consistent``, ``inconclusive``).
    fit_percent : float or None
        The held-out simulation fit.
    design : str or None
        The built-in design the drive was fitted against (the job's ``drive``).
    inputs, outputs : list of str
        The signals' selectors.
    log : str or None
        The log's id.
    """

    id: str
    kind: str
    antenna: str | None
    axis: str | None
    time: datetime
    time_source: str
    created_at: datetime
    modes: list[dict[str, Any]] = field(default_factory=list)
    drive: dict[str, dict[str, Any]] = field(default_factory=dict)
    verdict: str | None = None
    fit_percent: float | None = None
    design: str | None = None
    inputs: list[str] = field(default_factory=list)
    outputs: list[str] = field(default_factory=list)
    log: str | None = None

    def summary(self) -> dict[str, Any]:
        """The digest as JSON: the fleet's "latest model" entry.

        Returns
        -------
        dict
            Every field; times as RFC 3339 text.
        """
        return {"model": self.id, "kind": self.kind, "time": _iso(self.time), "time_source": self.time_source,
                "created_at": _iso(self.created_at), "modes": self.modes, "drive": self.drive,
                "verdict": self.verdict, "fit_percent": self.fit_percent, "design": self.design,
                "inputs": self.inputs, "outputs": self.outputs, "log": self.log}

def _iso(t: datetime) -> str:
    return t.astimezone(timezone.utc).isoformat().replace("+00:00", "Z")

def _utc(t: datetime) -> datetime:
    return t.replace(tzinfo=timezone.utc) if t.tzinfo is None else t

def signal_names(doc: Mapping[str, Any]) -> tuple[list[str], list[str]]:
    """The input and output selectors of an ``antid.model/1`` or ``antid.model/2`` document.

    Parameters
    ----------
    doc : mapping
        The document.

    Returns
    -------
    (list of str, list of str)
        Inputs and outputs in the document's channel order (model/1: one each).

    Examples
    --------
    >>> signal_names({"input": {"selector": "/az/rate_cmd"}, "output": {"selector": "/az/encoder"}})
    (['/az/rate_cmd'], ['/az/encoder'])
    >>> signal_names({"inputs": [{"selector": "/az/rate_cmd"}, {"selector": "/el/rate_cmd"}],
    ...               "outputs": [{"selector": "/az/encoder"}]})
    (['/az/rate_cmd', '/el/rate_cmd'], ['/az/encoder'])
    """
    def names(plural: str, single: str) -> list[str]:
        chans = doc.get(plural)
        if chans is None:
            chans = [doc[single]] if doc.get(single) else []
        return [str(c.get("selector", "")) for c in chans if isinstance(c, Mapping)]

    return names("inputs", "input"), names("outputs", "output")

def _parse_time(text: str) -> datetime | None:
    try:
        t = datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    except ValueError:
        return None
    return _utc(t)

def when_tested(meta: Mapping[str, Any] | None, provenance: Mapping[str, Any] | None,
              created_at: datetime) -> tuple[datetime, str]:
    """When a model's test was made, and what says so (module docstring).

    Parameters
    ----------
    meta : mapping or None
        The log's ``antid.test`` metadata.
    provenance : mapping or None
        The document's provenance (``time_range_ns``).
    created_at : datetime
        When the model was stored.

    Returns
    -------
    (datetime, str)
        The time (UTC) and its source: ``log metadata``, ``log clock`` or ``stored``.

    Examples
    --------
    >>> from datetime import datetime, timezone
    >>> stored = datetime(2026, 1, 1, tzinfo=timezone.utc)
    >>> when_tested({"date": "2024-05-01T10:00:00Z"}, {}, stored)[1]
    'log metadata'
    >>> t, source = when_tested({}, {"time_range_ns": [1_700_000_000 * 10**9, 0]}, stored)
    >>> t.year, source
    (2023, 'log clock')
    >>> when_tested({}, {"time_range_ns": [0, 60 * 10**9]}, stored) == (stored, 'stored')
    True
    """
    for key in TIME_KEYS:
        value = (meta or {}).get(key)
        if isinstance(value, str) and (t := _parse_time(value)) is not None:
            return t, "log metadata"
    span = (provenance or {}).get("time_range_ns")
    if isinstance(span, Sequence) and span and isinstance(span[0], (int, float)) and span[0] >= WALL_CLOCK_NS:
        return datetime.fromtimestamp(span[0] / 1e9, timezone.utc), "log clock"
    return _utc(created_at), "stored"

def _interval(x: Any) -> list[float] | None:
    if isinstance(x, Sequence) and len(x) == 2 and all(isinstance(v, (int, float)) and math.isfinite(v) for v in x):
        return [float(x[0]), float(x[1])]
    return None

def digest(model_id: str, doc: Mapping[str, Any], created_at: datetime, *, meta: Mapping[str, Any] | None = None,
           design: str | None = None, log: str | None = None) -> Digest:
    """A stored model reduced to what the fleet and trend views show.

    Parameters
    ----------
    model_id : str
        The model's id.
    doc : mapping
        Its ``antid.model/1`` or ``antid.model/2`` document.
    created_at : datetime
        When it was stored.
    meta : mapping, optional
        Its log's ``antid.test`` metadata.
    design : str, optional
        The built-in design its drive was fitted against.
    log : str, optional
        Its log's id.

    Returns
    -------
    Digest
        The digest.

    Examples
    --------
    >>> from datetime import datetime, timezone
    >>> doc = {"kind": "identified", "antenna": "dss26", "axis": "azimuth",
    ...        "modes": [{"frequency_hz": 0.0, "damping": 0.0, "kind": "rigid"},
    ...                  {"frequency_hz": 2.1, "damping": 0.02, "kind": "flexible",
    ...                   "ci95": {"frequency_hz": [2.09, 2.11], "damping": [0.018, 0.022]}}],
    ...        "validation": {"verdict": "consistent", "fit_percent": 91.0}}
    >>> d = digest("m1", doc, datetime(2026, 1, 1, tzinfo=timezone.utc))
    >>> [m["frequency_hz"] for m in d.modes], d.verdict, d.time_source
    ([2.1], 'consistent', 'stored')
    """
    modes = []
    for m in doc.get("modes") or []:
        if m.get("kind", "flexible") == "rigid":
            continue
        ci = m.get("ci95") or {}
        modes.append({"frequency_hz": float(m["frequency_hz"]), "damping": float(m["damping"]),
                      "ci95": {"frequency_hz": _interval(ci.get("frequency_hz")),
                               "damping": _interval(ci.get("damping"))}})
    modes.sort(key=lambda m: m["frequency_hz"])
    drive = {}
    for name, p in (doc.get("drive") or {}).items():
        if isinstance(p, Mapping) and isinstance(p.get("value"), (int, float)):
            drive[name] = {"value": float(p["value"]), "ci95": _interval(p.get("ci95")),
                           "analytical": p.get("analytical"), "identifiable": bool(p.get("identifiable", True)),
                           "unit": p.get("unit")}
    validation = doc.get("validation") or {}
    when, source = when_tested(meta, doc.get("provenance"), created_at)
    inputs, outputs = signal_names(doc)
    fit = validation.get("fit_percent")
    return Digest(id=model_id, kind=str(doc.get("kind", "identified")), antenna=doc.get("antenna"),
                  axis=doc.get("axis"), time=when, time_source=source, created_at=_utc(created_at), modes=modes,
                  drive=drive, verdict=validation.get("verdict"),
                  fit_percent=float(fit) if isinstance(fit, (int, float)) else None, design=design,
                  inputs=inputs, outputs=outputs, log=log)

def intervals_disjoint(a: Sequence[float] | None, b: Sequence[float] | None) -> bool:
    """Whether two 95 % intervals do not overlap (the trend's change flag).

    Parameters
    ----------
    a, b : (float, float) or None
        The intervals; None (no interval) never counts as a change.

    Returns
    -------
    bool
        True when one lies wholly above the other.

    Examples
    --------
    >>> intervals_disjoint([1.0, 2.0], [2.5, 3.0]), intervals_disjoint([1.0, 2.0], [1.9, 3.0])
    (True, False)
    >>> intervals_disjoint(None, [2.5, 3.0])
    False
    """
    return a is not None and b is not None and (b[0] > a[1] or b[1] < a[0])

def match_modes(tracks_hz: Sequence[float], modes_hz: Sequence[float],
                tolerance: float = MODE_TOLERANCE) -> dict[int, int]:
    """Modes assigned to tracks by frequency: nearest pair first, each once, within the tolerance.

    Parameters
    ----------
    tracks_hz : sequence of float
        Each track's reference frequency F (its latest mode's, or the analytical one).
    modes_hz : sequence of float
        One model's flexible modes.
    tolerance : float
        A pair is allowed when ``|f - F| <= tolerance * F``.

    Returns
    -------
    dict
        Mode index -> track index, for the modes matched.

    Examples
    --------
    >>> match_modes([2.1, 2.9, 3.9], [2.95, 2.15, 6.0])
    {0: 1, 1: 0}
    >>> match_modes([2.9, 3.0], [2.96])           # one mode, two candidates: the nearer takes it
    {0: 1}
    """
    pairs = sorted((abs(f - F) / F, j, i) for i, F in enumerate(tracks_hz) for j, f in enumerate(modes_hz)
                   if F > 0 and abs(f - F) <= tolerance * F)
    out: dict[int, int] = {}
    taken: set[int] = set()
    for _, j, i in pairs:
        if j not in out and i not in taken:
            out[j] = i
            taken.add(i)
    return out

@dataclass
class _Track:
    analytical: dict[str, float] | None
    latest_hz: float
    points: list[tuple[Digest, dict[str, Any]]] = field(default_factory=list)

def _mode_tracks(tests: Sequence[Digest], reference: Sequence[Mapping[str, Any]]) -> list[_Track]:
    tracks = [_Track({"frequency_hz": m["frequency_hz"], "damping": m["damping"]}, m["frequency_hz"])
              for m in reference if m["frequency_hz"] > 0]
    for d in tests:
        assigned = match_modes([t.latest_hz for t in tracks], [m["frequency_hz"] for m in d.modes])
        for j, m in enumerate(d.modes):
            if j in assigned:
                track = tracks[assigned[j]]
            else:
                track = _Track(None, m["frequency_hz"])
                tracks.append(track)
            track.points.append((d, m))
            track.latest_hz = m["frequency_hz"]
    used = [t for t in tracks if t.points]
    used.sort(key=lambda t: t.points[0][1]["frequency_hz"])
    return used

def _series(name: str, label: str, unit: str | None, kind: str, analytical: float | None,
            points: Iterable[tuple[Digest, float, list[float] | None, bool]]) -> dict[str, Any]:
    out, flags, prev = [], [], None
    for d, value, ci, identifiable in points:
        ci = ci if identifiable else None
        flagged = prev is not None and intervals_disjoint(prev[2], ci)
        if flagged:
            delta = value - prev[1]
            flags.append({"from": prev[0].id, "to": d.id, "time": _iso(d.time), "delta": delta,
                          "delta_percent": 100.0 * delta / prev[1] if prev[1] else None})
        out.append({"model": d.id, "time": _iso(d.time), "value": value, "ci95": ci, "identifiable": identifiable,
                    "flagged": flagged})
        if identifiable and ci is not None:
            prev = (d, value, ci)
    return {"name": name, "label": label, "unit": unit, "kind": kind,
            "analytical": float(analytical) if isinstance(analytical, (int, float)) else None,
            "points": out, "flags": flags}

def _drive_series(tests: Sequence[Digest], reference: Mapping[str, Any]) -> list[dict[str, Any]]:
    names: list[str] = []
    for d in tests:
        names += [n for n in d.drive if n not in names]
    out = []
    for name in names:
        have = [d for d in tests if name in d.drive]
        analytical = (reference.get(name) or {}).get("value")
        if analytical is None:
            analytical = next((d.drive[name]["analytical"] for d in reversed(have)
                               if d.drive[name].get("analytical") is not None), None)
        unit = next((d.drive[name]["unit"] for d in have if d.drive[name].get("unit")), None)
        out.append(_series(name, name, unit, "drive", analytical,
                           ((d, d.drive[name]["value"], d.drive[name]["ci95"], d.drive[name]["identifiable"])
                            for d in have)))
    return out

def _mode_series(tests: Sequence[Digest], reference: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for k, track in enumerate(_mode_tracks(tests, reference), start=1):
        ref = track.analytical or {}
        for q, unit, what in (("frequency_hz", "Hz", "frequency"), ("damping", None, "damping")):
            out.append(_series(f"mode{k}.{q}", f"mode {k} {what}", unit, "mode", ref.get(q),
                               ((d, m[q], m["ci95"][q], True) for d, m in track.points)))
    return out

def axis_trend(antenna: str | None, axis: str | None, digests: Sequence[Digest],
               reference: Digest | None = None, reference_source: str | None = None) -> dict[str, Any]:
    """Every identified parameter of one axis over time, with its intervals, analytical value and flags.

    Parameters
    ----------
    antenna, axis : str or None
        The axis.
    digests : sequence of Digest
        Its stored models (analytical ones are not tests and are left out).
    reference : Digest, optional
        The analytical reference: its modes seed the mode tracks, its drive gives analytical values.
    reference_source : str, optional
        What the reference is (``model <id>``, ``design dsn34``).

    Returns
    -------
    dict
        ``antenna``, ``axis``, ``rule`` (how modes are matched and changes flagged), ``analytical``
        (the reference's source or None), ``tests`` (model, time, time source, verdict, in time
        order) and ``parameters`` (name, label, unit, kind ``drive``/``mode``, ``analytical``,
        ``points`` with value, ``ci95``, ``flagged``, and ``flags`` with the changes).

    Examples
    --------
    A gearbox that softens by 10 % between two tests whose intervals are ±1 %:

    >>> from datetime import datetime, timezone
    >>> def doc(k):
    ...     return {"kind": "identified", "modes": [],
    ...             "drive": {"k_g": {"value": k, "ci95": [0.99 * k, 1.01 * k], "analytical": 1.7e6}}}
    >>> ds = [digest(f"m{i}", doc(k), datetime(2020 + i, 1, 1, tzinfo=timezone.utc))
    ...       for i, k in enumerate([1.7e6, 1.53e6])]
    >>> t = axis_trend("dss26", "azimuth", ds)
    >>> [p["flagged"] for p in t["parameters"][0]["points"]], round(t["parameters"][0]["flags"][0]["delta_percent"])
    ([False, True], -10)
    """
    tests = sorted((d for d in digests if d.kind != "analytical"), key=lambda d: (d.time, d.created_at, d.id))
    ref_modes = reference.modes if reference is not None else []
    ref_drive = reference.drive if reference is not None else {}
    return {"antenna": antenna, "axis": axis,
            "rule": {"modes": f"matched by frequency: nearest first, within {100 * MODE_TOLERANCE:g} % of the "
                              "track's latest frequency (seeded by the analytical modes)",
                     "flag": "the 95 % intervals of two consecutive tests do not overlap",
                     "time": "the log's metadata test_time/date, else its clock (provenance time_range_ns) when "
                             "that is a date, else when the model was stored"},
            "analytical": reference_source,
            "tests": [{"model": d.id, "time": _iso(d.time), "time_source": d.time_source, "verdict": d.verdict,
                       "log": d.log} for d in tests],
            "parameters": _drive_series(tests, ref_drive) + _mode_series(tests, ref_modes)}
