"""The ``antid.model/1`` document: one shape for analytical and identified models.

The schema is ``shared/antid-model.schema.json`` (copied to ``antid/data``). ``discrete``
maps the input signal to the output signal in their units, with the rigid-body
integrator included (rate command -> encoder angle has a pole at z = 1).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from antid.errors import AntidError

SCHEMA = "antid.model/1"
EIG_MAX_COND = 1e6   # frequency_response: eigenvector condition up to which the partial fractions are used
# most oscillatory modes an identification may be asked for (``identify(order=…)``, the service's
# ``order``): the subspace diagrams end at 30 states, and each forced mode past them costs a fit
# (40 modes took 47 s on a 2-minute log)
MAX_MODES = 30
MAX_ZOH_MISMATCH = 1e-4   # _check: relative response error between the ZOH of ``continuous`` and ``discrete``


@dataclass
class StateSpaceMatrices:
    """A, B, C, D of a (discrete or continuous) linear model."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __post_init__(self) -> None:
        self.A = np.atleast_2d(np.asarray(self.A, dtype=float))
        n = self.A.shape[0]
        self.B = np.asarray(self.B, dtype=float).reshape(n, -1) if n else np.zeros((0, 1))
        self.C = np.asarray(self.C, dtype=float).reshape(-1, n) if n else np.zeros((1, 0))
        self.D = np.atleast_2d(np.asarray(self.D, dtype=float))
        if self.A.shape != (n, n) or self.D.shape != (self.C.shape[0], self.B.shape[1]):
            raise AntidError(f"state-space matrices do not fit: A {self.A.shape}, B {self.B.shape}, "
                             f"C {self.C.shape}, D {self.D.shape}")

    def to_dict(self) -> dict[str, list]:
        return {k: getattr(self, k).tolist() for k in "ABCD"}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "StateSpaceMatrices":
        try:
            return cls(*(np.array(d[k], dtype=float) for k in "ABCD"))
        except (KeyError, TypeError, ValueError) as exc:
            raise AntidError(f"bad state-space matrices: {exc}") from None

    def frequency_response(self, f_hz: np.ndarray, dt: float | None) -> np.ndarray:
        """Complex response of the first input to the first output at ``f_hz``.

        ``dt`` None means continuous time (s = j 2 pi f), else z = exp(j 2 pi f dt).
        C (λI − A)⁻¹ B + D through the eigenvectors of A, Σ_i (C v_i)(w_i B)/(λ − λ_i), when
        they are well conditioned (κ(V) ≤ EIG_MAX_COND: relative error ~ κ eps); else (a
        Jordan block such as a double integrator's) solved per frequency with
        ``numpy.linalg.solve`` on the stacked (λI − A).
        """
        f = np.atleast_1d(np.asarray(f_hz, dtype=float))
        w = 2j * np.pi * f
        lam = w if dt is None else np.exp(w * dt)
        n = self.A.shape[0]
        b = self.B[:, :1]
        c = self.C[:1, :]
        if n == 0:
            return np.full(f.shape, self.D[0, 0], dtype=complex)
        ev, V = np.linalg.eig(self.A)
        if np.linalg.cond(V) <= EIG_MAX_COND:
            r = (c @ V)[0] * np.linalg.solve(V, b)[:, 0]
            return (1.0 / (lam[:, None] - ev[None, :])) @ r + self.D[0, 0]
        M = lam[:, None, None] * np.eye(n) - self.A[None, :, :]
        x = np.linalg.solve(M, np.broadcast_to(b, (len(f), n, 1)).astype(complex))
        return (c[None, :, :] @ x)[:, 0, 0] + self.D[0, 0]


@dataclass
class Mode:
    frequency_hz: float
    damping: float
    kind: str = "flexible"  # or "rigid"
    hankel_singular_value: float | None = None
    ci95: dict[str, list[float]] | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"frequency_hz": float(self.frequency_hz), "damping": float(self.damping),
                             "kind": self.kind}
        if self.hankel_singular_value is not None:
            d["hankel_singular_value"] = float(self.hankel_singular_value)
        if self.ci95:
            d["ci95"] = {k: [float(v[0]), float(v[1])] for k, v in self.ci95.items()}
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Mode":
        return cls(float(d["frequency_hz"]), float(d["damping"]), d.get("kind", "flexible"),
                   d.get("hankel_singular_value"), d.get("ci95"))


@dataclass
class Param:
    """A named physical parameter: fitted value, CI, analytical value, identifiability."""

    value: float
    ci95: list[float] | None = None
    analytical: float | None = None
    identifiable: bool | None = None
    unit: str | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"value": float(self.value)}
        if self.ci95 is not None:
            d["ci95"] = [float(self.ci95[0]), float(self.ci95[1])]
        if self.analytical is not None:
            d["analytical"] = float(self.analytical)
        if self.identifiable is not None:
            d["identifiable"] = bool(self.identifiable)
        if self.unit is not None:
            d["unit"] = self.unit
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Param":
        return cls(float(d["value"]), d.get("ci95"), d.get("analytical"), d.get("identifiable"), d.get("unit"))


@dataclass
class ModelDocument:
    """An analytical or identified model of one antenna axis (``antid.model/1``)."""

    kind: str
    input_selector: str | None
    output_selector: str | None
    sample_time_s: float
    discrete: StateSpaceMatrices
    modes: list[Mode]
    continuous: StateSpaceMatrices | None = None
    antenna: str | None = None
    axis: str | None = None
    input_unit: str | None = None
    output_unit: str | None = None
    drive: dict[str, Param] = field(default_factory=dict)
    validation: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)
    id: str | None = None

    def to_dict(self) -> dict[str, Any]:
        def sig(sel: str | None, unit: str | None) -> dict[str, Any]:
            d: dict[str, Any] = {"selector": sel}
            if unit:
                d["unit"] = unit
            return d

        d: dict[str, Any] = {"schema": SCHEMA, "kind": self.kind}
        if self.id is not None:
            d["id"] = self.id
        if self.antenna is not None:
            d["antenna"] = self.antenna
        if self.axis is not None:
            d["axis"] = self.axis
        d["input"] = sig(self.input_selector, self.input_unit)
        d["output"] = sig(self.output_selector, self.output_unit)
        d["sample_time_s"] = float(self.sample_time_s)
        d["discrete"] = self.discrete.to_dict()
        if self.continuous is not None:
            d["continuous"] = self.continuous.to_dict()
        d["modes"] = [m.to_dict() for m in self.modes]
        if self.drive:
            d["drive"] = {k: p.to_dict() for k, p in self.drive.items()}
        if self.validation:
            d["validation"] = _jsonable(self.validation)
        if self.provenance:
            d["provenance"] = _jsonable(self.provenance)
        return d

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    def save(self, path: str | Path) -> None:
        """Write atomically: a crash never leaves half a document (``fieldlogs.atomic_output``)."""
        from fieldlogs import atomic_output
        with atomic_output(path) as tmp:
            tmp.write_text(self.to_json() + "\n")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ModelDocument":
        if not isinstance(d, dict) or d.get("schema") != SCHEMA:
            raise AntidError(f"not an {SCHEMA} document (schema field is {d.get('schema')!r})"
                             if isinstance(d, dict) else f"not an {SCHEMA} document")
        try:
            doc = cls(
                kind=d["kind"],
                input_selector=d["input"].get("selector"),
                output_selector=d["output"].get("selector"),
                sample_time_s=float(d["sample_time_s"]),
                discrete=StateSpaceMatrices.from_dict(d["discrete"]),
                modes=[Mode.from_dict(m) for m in d["modes"]],
                continuous=StateSpaceMatrices.from_dict(d["continuous"]) if d.get("continuous") else None,
                antenna=d.get("antenna"),
                axis=d.get("axis"),
                input_unit=d["input"].get("unit"),
                output_unit=d["output"].get("unit"),
                drive={k: Param.from_dict(v) for k, v in (d.get("drive") or {}).items()},
                validation=d.get("validation") or {},
                provenance=d.get("provenance") or {},
                id=d.get("id"),
            )
        except (KeyError, TypeError, AttributeError, ValueError) as exc:
            raise AntidError(f"bad {SCHEMA} document: missing or malformed {exc}") from None
        doc._check()
        return doc

    def _check(self) -> None:
        """What the schema cannot say: finite numbers, a positive sample time, and a continuous
        model whose ZOH discretisation (2.33–2.34) at ``sample_time_s`` is the discrete one."""
        dt = self.sample_time_s
        if not (np.isfinite(dt) and dt > 0):
            raise AntidError(f"bad {SCHEMA} document: sample_time_s must be positive, got {dt:g}")
        for name, ss in (("discrete", self.discrete), ("continuous", self.continuous)):
            if ss is not None and not all(np.all(np.isfinite(getattr(ss, k))) for k in "ABCD"):
                raise AntidError(f"bad {SCHEMA} document: {name} matrices hold NaN or infinity")
        if self.continuous is None or self.continuous.A.shape[0] == 0:
            return
        from antid.identification.modalform import c2d
        # the response, not the matrices: the two may be in different state bases
        f = np.geomspace(1e-3, 0.4, 16) / dt
        Hd = self.discrete.frequency_response(f, dt)
        Hc = StateSpaceMatrices(*c2d(*(getattr(self.continuous, k) for k in "ABCD"), dt)).frequency_response(f, dt)
        err = np.max(np.abs(Hd - Hc) / np.maximum(np.abs(Hd), np.abs(Hd).max() * 1e-3))
        if not err <= MAX_ZOH_MISMATCH:
            raise AntidError(f"bad {SCHEMA} document: the continuous model discretised at sample_time_s "
                             f"{dt:g} s is not the discrete one (relative response error {err:.2g}): "
                             f"wrong sample time?")

    @classmethod
    def load(cls, path: str | Path) -> "ModelDocument":
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise AntidError(f"{path}: cannot read model: {exc.strerror}") from None
        except UnicodeDecodeError:
            raise AntidError(f"{path}: not a JSON text file (not UTF-8)") from None
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise AntidError(f"{path}: not JSON (line {exc.lineno}: {exc.msg})") from None
        try:
            return cls.from_dict(d)
        except AntidError as exc:
            raise AntidError(f"{path}: {exc}") from None

    def frequency_response(self, f_hz: np.ndarray) -> np.ndarray:
        """Response of the discrete model (input -> output, units of the document)."""
        return self.discrete.frequency_response(f_hz, self.sample_time_s)


def _jsonable(x: Any) -> Any:
    """Turn numpy scalars/arrays (and NaN, which JSON lacks) into plain JSON values."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return v if np.isfinite(v) else None
    return x
