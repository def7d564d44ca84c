"""The model document (``antid.model/2``, m inputs and p outputs): one shape for analytical and identified models.

The schemas are ``shared/antid-model-2.schema.json`` and, for the single-channel documents
of earlier versions that are still read (and written where asked), ``antid-model.schema.json``
(both copied to ``antid/data``). ``discrete`` maps the input signals to the output signals in
their units, with the rigid-body integrators included (rate command -> encoder angle has a
pole at z = 1); B's columns follow ``inputs`` and C's rows ``outputs``.
"""
from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from antid.errors import AntidError
from antid.lti import StateSpaceMatrices, c2d

if TYPE_CHECKING:
    import control

SCHEMA = "antid.model/2"
SCHEMA_V1 = "antid.model/1"     # one input, one output: read everywhere, written where a reader asks
# most oscillatory modes an identification may be asked for (``identify(order=…)``, the service's
# ``order``): the subspace diagrams end at 30 states, and each forced mode past them costs a
# refinement fit of its own, tens of seconds on a long log
MAX_MODES = 30
MAX_ZOH_MISMATCH = 1e-4   # _check: relative response error between the ZOH of ``continuous`` and ``discrete``
MAX_ZERO_DAMPING = 0.3    # anti_resonances: a zero pair this damped makes no dip a drive engineer reads
DECOUPLING_TOL = 1e-6     # anti_resonances: a zero this close to a pole (relative, in z) is a state the element misses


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
    shape : tuple of complex, optional
        The mode's complex shape over the outputs, largest entry 1 + 0j.
    participation : tuple of complex, optional
        Over the inputs: the mode's residue matrix (of its pole s = −ζω + jω√(1 − ζ²), continuous)
        is shape × participationᵀ.
    resolved : bool, optional
        False when the data cannot pin the mode (its frequency interval wider than its own
        half-power bandwidth 2ζf, or its damping interval beyond a factor of 2 of ζ:
        ``antid.identification.refine.mode_resolved``).
    shape_ci95 : tuple of (float, float), optional
        Over the outputs: 95 % interval of each |shape| entry of an identified mode (the
        reference entry, 1 by the normalisation, [1, 1]).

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
    shape: tuple[complex, ...] | None = None
    participation: tuple[complex, ...] | None = None
    resolved: bool | None = None
    shape_ci95: tuple[tuple[float, float], ...] | None = None

    def to_dict(self, schema: str = SCHEMA) -> dict[str, Any]:
        d: dict[str, Any] = {"frequency_hz": float(self.frequency_hz), "damping": float(self.damping),
                             "kind": self.kind}
        if self.hankel_singular_value is not None:
            d["hankel_singular_value"] = float(self.hankel_singular_value)
        if self.ci95:
            d["ci95"] = {k: [float(v[0]), float(v[1])] for k, v in self.ci95.items()}
        if schema == SCHEMA:
            if self.resolved is not None:
                d["resolved"] = bool(self.resolved)
            for name in ("shape", "participation"):
                v = getattr(self, name)
                if v is not None:
                    d[name] = {"re": [float(x.real) for x in v], "im": [float(x.imag) for x in v]}
            if self.shape_ci95 is not None:
                d["shape_ci95"] = [[float(lo), float(hi)] for lo, hi in self.shape_ci95]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Mode":
        def vec(name: str) -> tuple[complex, ...] | None:
            v = d.get(name)
            if v is None:
                return None
            if len(v["re"]) != len(v["im"]):
                raise ValueError(f"mode {name}: re and im of different lengths")
            return tuple(complex(float(a), float(b)) for a, b in zip(v["re"], v["im"]))

        ci = d.get("shape_ci95")
        return cls(float(d["frequency_hz"]), float(d["damping"]), d.get("kind", "flexible"),
                   d.get("hankel_singular_value"), d.get("ci95"), vec("shape"), vec("participation"),
                   d.get("resolved"), None if ci is None else tuple((float(a), float(b)) for a, b in ci))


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
    """The oscillatory transmission zeros of each input → output element of a discrete model
    below ``f_max``: by element (output, then input), then by frequency.

    Zeros z of an element (:func:`antid.lti.transmission_zeros`) as continuous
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

    poles = np.linalg.eigvals(ss.A) if ss.A.size else np.zeros(0, complex)
    out = []
    for o in range(ss.C.shape[0]):
        for i in range(ss.B.shape[1]):
            z = transmission_zeros(ss.A, ss.B[:, i:i + 1], ss.C[o:o + 1], ss.D[o:o + 1, i:i + 1])
            z = _without_decoupling_zeros(z, poles)
            z = z[(z.imag > 1e-9 * np.maximum(1.0, np.abs(z))) & (np.abs(z) > 1e-12)]
            f, zeta = pole_frequency_damping(continuous_poles(z, dt))
            out += [Zero(float(f[k]), float(zeta[k]), i, o) for k in np.argsort(f)
                    if 0 < f[k] <= f_max and zeta[k] < MAX_ZERO_DAMPING]
    return out


def _without_decoupling_zeros(z: np.ndarray, poles: np.ndarray, tol: float = DECOUPLING_TOL) -> np.ndarray:
    """The zeros of one element less those that are poles of the model (to ``tol``, relative),
    each pole cancelling one zero: a realisation of several inputs and outputs holds states
    one element neither reaches nor sees (a mode's second residue part, the other axis's
    drive), and those states' poles are invariant zeros of the element's non-minimal
    realisation, not dips in its response."""
    left = list(poles)
    keep = []
    for zk in z:
        d = np.abs(np.asarray(left) - zk) if left else np.zeros(0)
        k = int(np.argmin(d)) if len(d) else -1
        if k >= 0 and d[k] <= tol * max(1.0, abs(zk)):
            left.pop(k)
        else:
            keep.append(zk)
    return np.asarray(keep, complex)


def shaped_modes(A: np.ndarray, B: np.ndarray, C: np.ndarray, f_max: float = np.inf) -> list[Mode]:
    """The oscillatory pole pairs of a continuous model below ``f_max`` as modes with their shape
    over the outputs and participation over the inputs (:func:`antid.lti.mode_shapes`), by frequency.

    Parameters
    ----------
    A, B, C : numpy.ndarray
        The continuous model.
    f_max : float
        Hz.

    Returns
    -------
    list of Mode
    """
    from antid.lti import mode_shapes

    return [Mode(ms.frequency_hz, ms.damping, shape=tuple(complex(x) for x in ms.shape),
                 participation=tuple(complex(x) for x in ms.participation))
            for ms in mode_shapes(A, B, C) if ms.frequency_hz < f_max]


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
class Channel:
    """One input or output signal of a model.

    Attributes
    ----------
    selector : str or None
        The field-log signal (canonical selector text).
    unit : str, optional
        Its unit.
    integrators : int, optional
        Of an output: the rigid-body integrators between the inputs and it (encoder angle for
        rate commands: 1; a tachometer, a current, an accelerometer: 0).

    Examples
    --------
    >>> from antid.modeldoc import Channel
    >>> Channel("/az/encoder", "rad", 1).to_dict()
    {'selector': '/az/encoder', 'unit': 'rad', 'integrators': 1}
    """

    selector: str | None
    unit: str | None = None
    integrators: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """The document's form (``signal``/``output`` of ``antid-model-2.schema.json``)."""
        d: dict[str, Any] = {"selector": self.selector}
        if self.unit:
            d["unit"] = self.unit
        if self.integrators is not None:
            d["integrators"] = int(self.integrators)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Channel:
        """The inverse of :meth:`to_dict`."""
        k = d.get("integrators")
        return cls(d.get("selector"), d.get("unit"), None if k is None else int(k))


def channels(selectors: str | Sequence[str | None] | None, units: Sequence[str | None] | None = None
             ) -> list[Channel]:
    """Channels of selectors (one, or a list) and their units.

    Parameters
    ----------
    selectors : str or sequence of str
        One selector, or the channels' in order.
    units : sequence of str, optional
        Their units.

    Returns
    -------
    list of Channel

    Examples
    --------
    >>> from antid.modeldoc import channels
    >>> [c.selector for c in channels("/az/rate_cmd")], len(channels(["/az/encoder", "/el/encoder"]))
    (['/az/rate_cmd'], 2)
    """
    sels = [selectors] if selectors is None or isinstance(selectors, str) else list(selectors)
    units = list(units) if units is not None else [None] * len(sels)
    return [Channel(s, u) for s, u in zip(sels, units)]


@dataclass
class ModelDocument:
    r"""An analytical or identified model with m inputs and p outputs (``antid.model/2``).

    .. math::

        x[k+1] = A x[k] + B u[k], \quad y[k] = C x[k] + D u[k],

    u the input signals and y the output signals in their units (B's columns and C's rows
    in the order of ``inputs`` and ``outputs``), at ``sample_time_s``, the rigid-body
    integrators included (rate command -> encoder angle has a pole at z = 1). The
    continuous model, when given, is the one whose exact ZOH (2.33-2.34) is the discrete one:
    :meth:`from_dict` and :meth:`load` check that, and finite numbers, beyond the schema.
    ``antid.model/1`` documents (one input, one output) are read too, and written by
    ``to_dict(schema="antid.model/1")``.

    Attributes
    ----------
    kind : str
        ``"analytical"`` or ``"identified"``.
    inputs, outputs : list of Channel
        The field-log signals u and y, in the matrices' order.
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
    drive : dict of str to Param
        Drive parameters (Table 2.1 names), analytical or fitted.
    zeros : list of Zero
        Anti-resonances (oscillatory transmission zeros) of each element in the model's band.
    validation : dict
        The validation section (:meth:`ValidationReport.to_dict`), empty when not validated.
    provenance : dict
        How the model was made: method, configuration or logs, software.
    id : str, optional
        The service's identifier.

    Raises
    ------
    AntidError
        From :meth:`from_dict` and :meth:`load`: not a model document, missing or malformed
        fields, non-finite numbers, channels that do not fit the matrices, or a continuous
        model that is not the discrete one's.

    Examples
    --------
    >>> import json
    >>> from antid import ModelDocument, analytical_document, load_antenna
    >>> doc = analytical_document(load_antenna("dsn34"))
    >>> copy = ModelDocument.from_dict(json.loads(doc.to_json()))
    >>> copy.kind, copy.antenna, copy.discrete.A.shape, len(copy.modes), copy.to_dict()["schema"]
    ('analytical', 'dsn34', (17, 17), 7, 'antid.model/2')
    >>> bool(abs(copy.frequency_response([1.0])[0] - doc.frequency_response([1.0])[0]) < 1e-12)
    True
    >>> ModelDocument.from_dict(doc.to_dict(schema="antid.model/1")).input_selector
    '/az/rate_cmd'
    >>> bad = doc.to_dict()
    >>> bad["sample_time_s"] = 0.01                      # not the dt the continuous model was sampled at
    >>> ModelDocument.from_dict(bad)
    Traceback (most recent call last):
    ...
    antid.errors.AntidError: bad antid.model/2 document: the continuous model discretised at sample_time_s 0.01 s ...
    """

    kind: str
    inputs: list[Channel]
    outputs: list[Channel]
    sample_time_s: float
    discrete: StateSpaceMatrices
    modes: list[Mode]
    continuous: StateSpaceMatrices | None = None
    antenna: str | None = None
    axis: str | None = None
    drive: dict[str, Param] = field(default_factory=dict)
    zeros: list[Zero] = field(default_factory=list)
    validation: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)
    id: str | None = None

    def _only(self, which: str) -> Channel:
        chans = getattr(self, which)
        if len(chans) != 1:
            names = ", ".join(map(str, self.selectors(which)))
            raise AntidError(f"the model has {len(chans)} {which}: name one ({names})")
        return chans[0]

    def selectors(self, which: str) -> list[str | None]:
        """The selectors of ``"inputs"`` or ``"outputs"``, in order."""
        return [c.selector for c in getattr(self, which)]

    @property
    def input_selector(self) -> str | None:
        """The selector of a single-input model (AntidError for several inputs)."""
        return self._only("inputs").selector

    @property
    def output_selector(self) -> str | None:
        """The selector of a single-output model (AntidError for several outputs)."""
        return self._only("outputs").selector

    @property
    def input_unit(self) -> str | None:
        """The unit of a single-input model's input."""
        return self._only("inputs").unit

    @property
    def output_unit(self) -> str | None:
        """The unit of a single-output model's output."""
        return self._only("outputs").unit

    @property
    def shape(self) -> tuple[int, int]:
        """(p, m): outputs and inputs."""
        return len(self.outputs), len(self.inputs)

    def to_dict(self, schema: str = SCHEMA) -> dict[str, Any]:
        """The JSON document: ``antid.model/2``, or ``antid.model/1`` for a 1 × 1 model when asked."""
        if schema not in (SCHEMA, SCHEMA_V1):
            raise AntidError(f"unknown model schema {schema!r}: {SCHEMA} or {SCHEMA_V1}")
        d: dict[str, Any] = {"schema": schema, "kind": self.kind}
        if self.id is not None:
            d["id"] = self.id
        if self.antenna is not None:
            d["antenna"] = self.antenna
        if self.axis is not None:
            d["axis"] = self.axis
        if schema == SCHEMA_V1:
            d["input"] = Channel(self.input_selector, self.input_unit).to_dict()
            d["output"] = Channel(self.output_selector, self.output_unit).to_dict()
        else:
            d["inputs"] = [c.to_dict() for c in self.inputs]
            d["outputs"] = [c.to_dict() for c in self.outputs]
        d["sample_time_s"] = float(self.sample_time_s)
        d["discrete"] = self.discrete.to_dict()
        if self.continuous is not None:
            d["continuous"] = self.continuous.to_dict()
        d["modes"] = [m.to_dict(schema) for m in self.modes]
        if self.drive:
            d["drive"] = {k: p.to_dict() for k, p in self.drive.items()}
        if self.zeros:
            d["zeros"] = [z.to_dict() for z in self.zeros]
        if self.validation:
            d["validation"] = _jsonable(self.validation)
        if self.provenance:
            d["provenance"] = _jsonable(self.provenance)
        return d

    def to_json(self, indent: int | None = 2, schema: str = SCHEMA) -> str:
        return json.dumps(self.to_dict(schema), indent=indent, allow_nan=False)

    def save(self, path: str | Path, schema: str = SCHEMA) -> None:
        """Write atomically: a crash never leaves half a document (``fieldlogs.atomic_output``)."""
        from fieldlogs import atomic_output
        with atomic_output(path) as tmp:
            tmp.write_text(self.to_json(schema=schema) + "\n")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ModelDocument":
        schema = d.get("schema") if isinstance(d, dict) else None
        if schema not in (SCHEMA, SCHEMA_V1):
            raise AntidError(f"not an {SCHEMA} (or {SCHEMA_V1}) document (schema field is {schema!r})"
                             if isinstance(d, dict) else f"not an {SCHEMA} document")
        try:
            if schema == SCHEMA_V1:
                ins, outs = [Channel.from_dict(d["input"])], [Channel.from_dict(d["output"])]
            else:
                ins = [Channel.from_dict(c) for c in d["inputs"]]
                outs = [Channel.from_dict(c) for c in d["outputs"]]
            doc = cls(
                kind=d["kind"], inputs=ins, outputs=outs,
                sample_time_s=float(d["sample_time_s"]),
                discrete=StateSpaceMatrices.from_dict(d["discrete"]),
                modes=[Mode.from_dict(m) for m in d["modes"]],
                continuous=StateSpaceMatrices.from_dict(d["continuous"]) if d.get("continuous") else None,
                antenna=d.get("antenna"),
                axis=d.get("axis"),
                drive={k: Param.from_dict(v) for k, v in (d.get("drive") or {}).items()},
                zeros=[Zero.from_dict(z) for z in d.get("zeros") or []],
                validation=d.get("validation") or {},
                provenance=d.get("provenance") or {},
                id=d.get("id"),
            )
        except (KeyError, TypeError, AttributeError, ValueError) as exc:
            raise AntidError(f"bad {schema} document: missing or malformed {exc}") from None
        doc._check(schema)
        return doc

    def _check(self, schema: str = SCHEMA) -> None:
        """What the schema cannot say: finite numbers, a positive sample time, channels that fit
        the matrices, and a continuous model whose ZOH discretisation (2.33–2.34) at
        ``sample_time_s`` is the discrete one."""
        dt = self.sample_time_s
        if not (np.isfinite(dt) and dt > 0):
            raise AntidError(f"bad {schema} document: sample_time_s must be positive, got {dt:g}")
        for name, ss in (("discrete", self.discrete), ("continuous", self.continuous)):
            if ss is not None and not all(np.all(np.isfinite(getattr(ss, k))) for k in "ABCD"):
                raise AntidError(f"bad {schema} document: {name} matrices hold NaN or infinity")
            if ss is not None and ss.D.shape != self.shape:
                raise AntidError(f"bad {schema} document: {name} D is {ss.D.shape[0]} x {ss.D.shape[1]} but the "
                                 f"document has {len(self.outputs)} outputs and {len(self.inputs)} inputs")
        for k, m in enumerate(self.modes):
            for name, n in (("shape", len(self.outputs)), ("participation", len(self.inputs)),
                            ("shape_ci95", len(self.outputs))):
                v = getattr(m, name)
                if v is not None and len(v) != n:
                    raise AntidError(f"bad {schema} document: modes[{k}].{name} has {len(v)} entries, not {n}")
        if self.continuous is None or self.continuous.A.shape[0] == 0:
            return
        # the response, not the matrices: the two may be in different state bases
        f = np.geomspace(1e-3, 0.4, 16) / dt
        Hd = self.discrete.response_matrix(f, dt)
        Hc = StateSpaceMatrices(*c2d(*(getattr(self.continuous, k) for k in "ABCD"), dt)).response_matrix(f, dt)
        scale = np.maximum(np.abs(Hd), np.abs(Hd).max(axis=0, keepdims=True) * 1e-3)
        scale = np.where(scale > 0, scale, 1.0)
        err = np.max(np.abs(Hd - Hc) / scale)
        if not err <= MAX_ZOH_MISMATCH:
            raise AntidError(f"bad {schema} document: the continuous model discretised at sample_time_s "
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

    def frequency_response(self, f_hz: np.ndarray, output: int = 0, input: int = 0) -> np.ndarray:
        """Response of the discrete model of one element (default the first input -> the first output)."""
        return self.discrete.frequency_response(f_hz, self.sample_time_s, output, input)

    def response_matrix(self, f_hz: np.ndarray) -> np.ndarray:
        """Response matrix of the discrete model, [frequency, output, input]."""
        return self.discrete.response_matrix(f_hz, self.sample_time_s)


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
        Discrete with ``dt = doc.sample_time_s``, or continuous; the inputs and outputs are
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
    def names(chans: list[Channel], default: str) -> list[str]:
        if len(chans) == 1:
            return [chans[0].selector or default]
        return [c.selector or f"{default}[{k}]" for k, c in enumerate(chans)]

    return control.ss(*ss.matrices, 0 if continuous else doc.sample_time_s,
                      inputs=names(doc.inputs, "u"), outputs=names(doc.outputs, "y"))


def from_statespace(sys: control.StateSpace, *, kind: str = "identified",
                    input_selector: str | Sequence[str] | None = None,
                    output_selector: str | Sequence[str] | None = None, **fields: Any) -> ModelDocument:
    """A model document of a discrete python-control ``StateSpace`` (e.g. a reduced or designed model).

    The continuous model is its exact ZOH inverse (:func:`antid.lti.d2c`) and the modes
    its oscillatory pole pairs (:func:`antid.lti.pole_frequency_damping`); a pole at z = 1
    is the rigid-body mode.

    Parameters
    ----------
    sys : control.StateSpace
        A discrete system (``sys.dt`` > 0), any number of inputs and outputs.
    kind : str
        "identified" or "analytical".
    input_selector, output_selector : str or sequence of str, optional
        Signals (one per input/output); default to the system's input and output names.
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
        For a continuous system, or selectors that do not fit its inputs and outputs.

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
    ins = channels(input_selector if input_selector is not None else sys.input_labels)
    outs = channels(output_selector if output_selector is not None else sys.output_labels)
    if (len(ins), len(outs)) != (sys.ninputs, sys.noutputs):
        raise AntidError(f"from_statespace: {len(ins)} input and {len(outs)} output selectors for a system with "
                         f"{sys.ninputs} inputs and {sys.noutputs} outputs")
    dt = float(sys.dt)
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    s = continuous_poles(np.linalg.eigvals(A), dt)
    modes = [Mode(0.0, 0.0, kind="rigid")] if np.any(np.abs(s) < 1e-6 / dt) else []
    upper = s[s.imag > 1e-9 * np.maximum(1.0, np.abs(s))]
    f, zeta = pole_frequency_damping(upper[np.argsort(np.abs(upper))])
    modes += [Mode(float(fk), float(zk)) for fk, zk in zip(f, zeta)]
    return ModelDocument(kind=kind, inputs=ins, outputs=outs, sample_time_s=dt,
                         discrete=StateSpaceMatrices(A, B, C, D), continuous=StateSpaceMatrices(*d2c(A, B, C, D, dt)),
                         modes=modes, **fields)


def load_model(path: str | Path) -> ModelDocument:
    """Read a model document (``antid.model/2`` or ``/1``) from a JSON file, checked (:meth:`ModelDocument.load`).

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
