"""The ``antid.model/1`` document: one shape for analytical and identified models.

The schema is ``shared/antid-model.schema.json`` (copied to ``antid/data``). ``discrete``
maps the input signal to the output signal in their units, with the rigid-body
integrator included (rate command -> encoder angle has a pole at z = 1).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from antid.errors import AntidError
from antid.lti import StateSpaceMatrices, c2d

if TYPE_CHECKING:
    import control

SCHEMA = "antid.model/1"
# most oscillatory modes an identification may be asked for (``identify(order=…)``, the service's
# ``order``): the subspace diagrams end at 30 states, and each forced mode past them costs a
# refinement fit of its own, tens of seconds on a long log
MAX_MODES = 30
MAX_ZOH_MISMATCH = 1e-4   # _check: relative response error between the ZOH of ``continuous`` and ``discrete``
MAX_ZERO_DAMPING = 0.3    # anti_resonances: a zero pair this damped makes no dip a drive engineer reads


@dataclass
class Mode:
    """One mode of a model: a pole pair's frequency and damping (2.32), or the rigid body.

    A pole pair s = -ζω ± jω√(1 - ζ²) is the mode of frequency f = ω / 2π and damping ζ;
    the rigid-body mode is the integrator at s = 0 (z = 1), kind ``rigid``, 0 Hz.

    Attributes
    ----------
    frequency_hz : float
        Undamped natural frequency f (Hz).
    damping : float
        Damping ratio ζ.
    kind : str
        ``"flexible"`` or ``"rigid"``.
    hankel_singular_value : float, optional
        The mode's Hankel singular value in the identified model (its share of the response).
    ci95 : dict, optional
        95 % confidence intervals of an identified mode: ``"frequency_hz"`` and ``"damping"``,
        each ``[low, high]``.

    Examples
    --------
    >>> from antid import Mode
    >>> m = Mode(2.93, 0.018, ci95={"frequency_hz": [2.92, 2.94], "damping": [0.016, 0.02]})
    >>> m.to_dict()
    {'frequency_hz': 2.93, 'damping': 0.018, 'kind': 'flexible',
     'ci95': {'frequency_hz': [2.92, 2.94], 'damping': [0.016, 0.02]}}
    >>> Mode.from_dict(m.to_dict()) == m
    True
    """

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
class Zero:
    """An oscillatory transmission zero (anti-resonance) of one input → output element.

    Attributes
    ----------
    frequency_hz, damping : float
        Of the zero pair, as a mode's (2.32) with the zero in place of the pole.
    input, output : int
        The element (0, 0 for a single-input single-output model).

    Examples
    --------
    >>> from antid.modeldoc import Zero
    >>> Zero(53.9, 0.02).to_dict()
    {'input': 0, 'output': 0, 'frequency_hz': 53.9, 'damping': 0.02}
    """

    frequency_hz: float
    damping: float
    input: int = 0
    output: int = 0

    def to_dict(self) -> dict[str, Any]:
        """The document's form (the ``zeros`` items of ``antid-model-2.schema.json``)."""
        return {"input": int(self.input), "output": int(self.output), "frequency_hz": float(self.frequency_hz),
                "damping": float(self.damping)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Zero:
        """The inverse of :meth:`to_dict`."""
        return cls(float(d["frequency_hz"]), float(d["damping"]), int(d.get("input", 0)), int(d.get("output", 0)))


def anti_resonances(ss: StateSpaceMatrices, dt: float, f_max: float) -> list[Zero]:
    """The oscillatory transmission zeros of a discrete model below ``f_max``, by frequency.

    Zeros z of the first input → output (:func:`antid.lti.transmission_zeros`) as continuous
    s = log(z)/Δt, one per conjugate pair, frequency and damping as a pole's (2.32). Real
    zeros (a rigid body's, a sampling zero on the negative real axis) and heavily damped ones
    (ζ ≥ ``MAX_ZERO_DAMPING``: a compensator's, no dip in the response) are not anti-resonances.

    Parameters
    ----------
    ss : StateSpaceMatrices
        The discrete model.
    dt : float
        Its sample time (s).
    f_max : float
        Highest frequency reported (Hz): the band the model describes.

    Returns
    -------
    list of Zero
    """
    from antid.lti import continuous_poles, pole_frequency_damping, transmission_zeros

    z = transmission_zeros(*ss.matrices)
    z = z[(z.imag > 1e-9 * np.maximum(1.0, np.abs(z))) & (np.abs(z) > 1e-12)]
    f, zeta = pole_frequency_damping(continuous_poles(z, dt))
    keep = np.argsort(f)
    return [Zero(float(f[k]), float(zeta[k])) for k in keep if 0 < f[k] <= f_max and zeta[k] < MAX_ZERO_DAMPING]


@dataclass
class Param:
    """A named physical parameter: fitted value, CI, analytical value, identifiability.

    The entries of a document's ``drive`` section, keyed by Table 2.1's names.

    Attributes
    ----------
    value : float
        The value (fitted, or the analytical one in an analytical document).
    ci95 : list of float, optional
        95 % confidence interval ``[low, high]`` of a fitted value.
    analytical : float, optional
        The configuration's value, for comparison.
    identifiable : bool, optional
        Whether the data determine the parameter (False: held at its analytical value).
    unit : str, optional
        SI unit.

    Examples
    --------
    >>> from antid import Param
    >>> k_g = Param(1.65e6, ci95=[1.6e6, 1.7e6], analytical=1.7e6, identifiable=True, unit="N·m/rad")
    >>> k_g.to_dict()
    {'value': 1650000.0, 'ci95': [1600000.0, 1700000.0], 'analytical': 1700000.0, 'identifiable': True,
     'unit': 'N·m/rad'}
    >>> Param.from_dict({"value": 354.0}) == Param(354.0)
    True
    """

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
    r"""An analytical or identified model of one antenna axis (``antid.model/1``).

    .. math::

        x[k+1] = A x[k] + B u[k], \quad y[k] = C x[k] + D u[k],

    u the input signal and y the output signal in their units, at ``sample_time_s``, the
    rigid-body integrator included (rate command -> encoder angle has a pole at z = 1). The
    continuous model, when given, is the one whose exact ZOH (2.33-2.34) is the discrete one:
    :meth:`from_dict` and :meth:`load` check that, and finite numbers, beyond the schema.

    Attributes
    ----------
    kind : str
        ``"analytical"`` or ``"identified"``.
    input_selector, output_selector : str or None
        The field-log signals u and y.
    sample_time_s : float
        Sample time of ``discrete`` (s).
    discrete : StateSpaceMatrices
        The discrete model.
    modes : list of Mode
        Its modes: the rigid body and the oscillatory pole pairs, by frequency.
    continuous : StateSpaceMatrices, optional
        The continuous model.
    antenna, axis : str, optional
        The antenna and axis modelled.
    input_unit, output_unit : str, optional
        Units of u and y.
    drive : dict of str to Param
        Drive parameters (Table 2.1 names), analytical or fitted.
    zeros : list of Zero
        Anti-resonances (oscillatory transmission zeros) in the model's band.
    validation : dict
        The validation section (:meth:`ValidationReport.to_dict`), empty when not validated.
    provenance : dict
        How the model was made: method, configuration or logs, software.
    id : str, optional
        The service's identifier.

    Raises
    ------
    AntidError
        From :meth:`from_dict` and :meth:`load`: not an ``antid.model/1`` document, missing or
        malformed fields, non-finite numbers, or a continuous model that is not the
        discrete one's.

    Examples
    --------
    >>> import json
    >>> from antid import ModelDocument, analytical_document, load_antenna
    >>> doc = analytical_document(load_antenna("dsn34"))
    >>> copy = ModelDocument.from_dict(json.loads(doc.to_json()))
    >>> copy.kind, copy.antenna, copy.discrete.A.shape, len(copy.modes)
    ('analytical', 'dsn34', (17, 17), 7)
    >>> bool(abs(copy.frequency_response([1.0])[0] - doc.frequency_response([1.0])[0]) < 1e-12)
    True
    >>> bad = doc.to_dict()
    >>> bad["sample_time_s"] = 0.01                      # not the dt the continuous model was sampled at
    >>> ModelDocument.from_dict(bad)
    Traceback (most recent call last):
    ...
    antid.errors.AntidError: bad antid.model/1 document: the continuous model discretised at sample_time_s 0.01 s ...
    """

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
    zeros: list[Zero] = field(default_factory=list)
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
        if self.zeros:
            d["zeros"] = [z.to_dict() for z in self.zeros]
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
                zeros=[Zero.from_dict(z) for z in d.get("zeros") or []],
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


def to_statespace(doc: ModelDocument, *, continuous: bool = False) -> control.StateSpace:
    """The model of a document as a python-control ``StateSpace``.

    Parameters
    ----------
    doc : ModelDocument
        An analytical or identified model.
    continuous : bool
        Return the continuous model (``doc.continuous``) instead of the discrete one.

    Returns
    -------
    control.StateSpace
        Discrete with ``dt = doc.sample_time_s``, or continuous; the input and output are
        named by the document's selectors.

    Raises
    ------
    AntidError
        ``continuous`` asked of a document without a continuous model.

    Examples
    --------
    >>> from antid import analytical_document, load_antenna, to_statespace
    >>> sys = to_statespace(analytical_document(load_antenna("dsn34")))
    >>> sys.dt, sys.input_labels, sys.output_labels
    (0.005, ['/az/rate_cmd'], ['/az/encoder'])
    """
    import control  # python-control (and its matplotlib) only for those who convert

    ss = doc.continuous if continuous else doc.discrete
    if ss is None:
        raise AntidError("the model document has no continuous model")
    names = {"inputs": [doc.input_selector or "u"], "outputs": [doc.output_selector or "y"]}
    return control.ss(*ss.matrices, 0 if continuous else doc.sample_time_s, **names)


def from_statespace(sys: control.StateSpace, *, kind: str = "identified", input_selector: str | None = None,
                    output_selector: str | None = None, **fields: Any) -> ModelDocument:
    """A model document of a discrete python-control ``StateSpace`` (e.g. a reduced or designed model).

    The continuous model is its exact ZOH inverse (:func:`antid.lti.d2c`) and the modes
    its oscillatory pole pairs (:func:`antid.lti.pole_frequency_damping`); a pole at z = 1
    is the rigid-body mode.

    Parameters
    ----------
    sys : control.StateSpace
        A discrete, single-input single-output system (``sys.dt`` > 0).
    kind : str
        "identified" or "analytical".
    input_selector, output_selector : str, optional
        Signals; default to the system's input and output names.
    **fields
        Other :class:`ModelDocument` fields (``antenna``, ``axis``, ``provenance``, …).

    Returns
    -------
    ModelDocument
        The discrete matrices as given, the continuous ones by :func:`antid.lti.d2c`, and the
        modes from the continuous poles (a rigid mode for a pole at s = 0).

    Raises
    ------
    AntidError
        For a continuous or multi-channel system.

    Examples
    --------
    >>> import control
    >>> from antid import from_statespace, to_statespace
    >>> sys = control.c2d(control.tf([4.0], [1.0, 0.08, 4.0]), 0.01)      # 0.318 Hz, ζ = 0.02
    >>> doc = from_statespace(control.ss(sys), input_selector="/u", output_selector="/y")
    >>> [(round(m.frequency_hz, 4), round(m.damping, 4)) for m in doc.modes]
    [(0.3183, 0.02)]
    >>> bool(abs(to_statespace(doc)(1j) - sys(1j)) < 1e-12)
    True
    """
    from antid.lti import continuous_poles, d2c, pole_frequency_damping

    if not sys.isdtime(strict=True):
        raise AntidError("from_statespace takes a discrete system (dt > 0)")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise AntidError(f"from_statespace takes one input and one output, not {sys.ninputs} x {sys.noutputs}")
    dt = float(sys.dt)
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    s = continuous_poles(np.linalg.eigvals(A), dt)
    modes = [Mode(0.0, 0.0, kind="rigid")] if np.any(np.abs(s) < 1e-6 / dt) else []
    upper = s[s.imag > 1e-9 * np.maximum(1.0, np.abs(s))]
    f, zeta = pole_frequency_damping(upper[np.argsort(np.abs(upper))])
    modes += [Mode(float(fk), float(zk)) for fk, zk in zip(f, zeta)]
    return ModelDocument(kind=kind, input_selector=input_selector or sys.input_labels[0],
                         output_selector=output_selector or sys.output_labels[0], sample_time_s=dt,
                         discrete=StateSpaceMatrices(A, B, C, D), continuous=StateSpaceMatrices(*d2c(A, B, C, D, dt)),
                         modes=modes, **fields)


def load_model(path: str | Path) -> ModelDocument:
    """Read a model document (``antid.model/1``) from a JSON file, checked (:meth:`ModelDocument.load`).

    Parameters
    ----------
    path : str or path-like
        The JSON file.

    Returns
    -------
    ModelDocument

    Raises
    ------
    AntidError
        One line naming the file: unreadable, not JSON, not a valid document.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from antid import analytical_document, load_antenna, load_model
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "dsn34.json"
    >>> analytical_document(load_antenna("dsn34")).save(path)
    >>> load_model(path).antenna
    'dsn34'
    """
    return ModelDocument.load(path)
