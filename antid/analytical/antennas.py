"""Antenna configurations: the built-in ``dsn34`` and any antenna described in a TOML file.

A configuration is one axis: its structure (rigid-body inertia plus flexible modes, or
a finite-element source), its drive (Table 2.1 names, :class:`antid.analytical.drive.DriveParams`)
and the field-test sample rate. Built-in configurations are ``antid/data/<name>.toml``.

TOML layout (all SI; see antid/data/dsn34.toml)::

    name = "dsn34"            axis = "azimuth" | "elevation"      sample_rate_hz = 200
    [structure]
    inertia = ...             # rigid-body inertia about the axis, N·m·s²
    [[structure.modes]]       # one table per flexible mode
    frequency_hz = ...  damping = ...  modal_mass = ...  pinion = ...  encoder = ...
    # or, instead of inertia/modes, a finite-element source:
    [structure.fe]
    example = "lumped"  n_dof = 200  n_modes = 8  damping = 0.01 (optional; else proportional)
    [drive]                   # any Table 2.1 parameter; missing ones take the table's value

``pinion`` / ``encoder`` are the mode-shape values phi at the pinion (where the gear
torque acts) and at the encoder; the rigid-body mode has phi = 1 at both. The wind
torque acts where the encoder is (the dish side of the structure), so its modal input
uses the encoder row.

Several axes of one antenna (:class:`MultiAxisConfig`, see antid/data/dsn34-2axis.toml) share
the structure: each axis has its rigid-body inertia and drive, each flexible mode its shape
values at every axis's pinion and encoder::

    name = "dsn34-2axis"      sample_rate_hz = 200
    [axes.azimuth]            # and/or [axes.elevation]
    inertia = ...             # rigid-body inertia about this axis, N·m·s²
    [axes.azimuth.drive]      # Table 2.1 names; missing ones take the table's value
    [[structure.modes]]
    frequency_hz = ...  damping = ...  modal_mass = ...
    pinion = {azimuth = ..., elevation = ...}   encoder = {azimuth = ..., elevation = ...}

Each axis's rigid-body mode has phi = 1 at its own pinion and encoder and 0 at the other
axis's (the axes turn independently as rigid bodies); a flexible mode with phi != 0 at
both axes couples them.
"""
from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from antid.analytical.drive import DriveParams
from antid.analytical.modal import ModalModel
from antid.errors import AntidError

DATA = Path(__file__).parent.parent / "data"
AXES = {"azimuth": "az", "elevation": "el"}


def signal_name(axis: str, name: str) -> str:
    """The name of signal ``name`` of ``axis`` in a model of several axes: ``az_encoder``, ``el_rate_cmd``."""
    return f"{AXES[axis]}_{name}"


@dataclass(frozen=True)
class StructureMode:
    """One flexible mode of the structure: frequency, damping, modal mass, phi at pinion/encoder."""

    frequency_hz: float
    damping: float
    modal_mass: float
    pinion: float
    encoder: float


@dataclass(frozen=True)
class FESource:
    """A finite-element structure: the lumped-mass example of :mod:`antid.analytical.fem`."""

    example: str = "lumped"
    n_dof: int = 200
    n_modes: int = 8
    damping: float | None = None


@dataclass(frozen=True)
class AntennaConfig:
    """One antenna axis: structure, drive and the field-test sample rate.

    The structure is the rigid-body inertia plus flexible modes (2.17-2.22), or a
    finite-element source instead (``fe``); the module docstring gives the TOML layout
    :func:`load_antenna` reads it from.

    Attributes
    ----------
    name : str
        The antenna (``"dsn34"``); names the loop and the model documents.
    axis : str
        ``"azimuth"`` or ``"elevation"``.
    inertia : float or None
        Rigid-body inertia about the axis seen at the pinion (N·m·s²); None only with ``fe``.
    modes : tuple of StructureMode
        Flexible modes: frequency (Hz), damping, modal mass, mode shape phi at the pinion and
        at the encoder.
    drive : DriveParams
        Drive parameters named as in Table 2.1 (its values by default).
    sample_rate_hz : float
        Rate of the field tests (Hz).
    fe : FESource or None
        A finite-element structure (:mod:`antid.analytical.fem`) in place of ``inertia`` and
        ``modes``.
    source : str
        Where the configuration came from: the start of every error message about it.

    Raises
    ------
    AntidError
        An unknown axis, a rate that is not positive, no positive inertia (without ``fe``),
        or a mode without frequency > 0, 0 <= damping < 1, modal mass > 0.

    Examples
    --------
    >>> from antid import AntennaConfig, load_antenna
    >>> cfg = load_antenna("dsn34")
    >>> cfg.axis, cfg.prefix, cfg.sample_rate_hz, [m.frequency_hz for m in cfg.modes]
    ('azimuth', 'az', 200.0, [2.1, 2.88, 2.99, 3.87])
    >>> cfg.replace(axis="elevation").prefix
    'el'
    >>> AntennaConfig("bench", inertia=-1.0, source="bench.toml")
    Traceback (most recent call last):
    ...
    antid.errors.AntidError: bench.toml: structure.inertia must be a positive number
    """

    name: str
    axis: str = "azimuth"
    inertia: float | None = None
    modes: tuple[StructureMode, ...] = ()
    drive: DriveParams = field(default_factory=DriveParams)
    sample_rate_hz: float = 200.0
    fe: FESource | None = None
    source: str = "built-in"

    def __post_init__(self) -> None:
        where = self.source
        if self.axis not in AXES:
            raise AntidError(f"{where}: axis must be one of {', '.join(AXES)}, got {self.axis!r}")
        if not self.sample_rate_hz > 0:
            raise AntidError(f"{where}: sample_rate_hz must be > 0, got {self.sample_rate_hz}")
        if self.fe is None and not (self.inertia is not None and self.inertia > 0):
            raise AntidError(f"{where}: structure.inertia must be a positive number")
        for i, m in enumerate(self.modes):
            if not (m.frequency_hz > 0 and 0 <= m.damping < 1 and m.modal_mass > 0):
                raise AntidError(f"{where}: structure.modes[{i}] needs frequency_hz > 0, "
                                 f"0 <= damping < 1, modal_mass > 0")

    @property
    def prefix(self) -> str:
        """Field-log channel prefix of the axis: ``az`` or ``el``."""
        return AXES[self.axis]

    def replace(self, **changes: Any) -> "AntennaConfig":
        return dataclasses.replace(self, **changes)

    def structure_model(self) -> ModalModel:
        """Modal model of the structure, rigid-body mode first (2.17-2.22, 2.32).

        Inputs ``["gear_torque", "wind_torque"]`` (N·m), outputs ``["pinion_rate", "encoder"]``
        (rad/s, rad).
        """
        if self.fe is not None:
            from antid.analytical.fem import structure_from_fe
            return structure_from_fe(self.fe)
        assert self.inertia is not None  # checked in __post_init__
        return _modal_structure([self.inertia], self.modes, [[m.pinion] for m in self.modes],
                                [[m.encoder] for m in self.modes], [""])


@dataclass(frozen=True)
class AxisParams:
    """One axis of a :class:`MultiAxisConfig`: rigid-body inertia and drive.

    Attributes
    ----------
    axis : str
        ``"azimuth"`` or ``"elevation"``.
    inertia : float
        Rigid-body inertia about the axis seen at its pinion (N·m·s²).
    drive : DriveParams
        The axis's drive, Table 2.1 names.
    """

    axis: str
    inertia: float
    drive: DriveParams = field(default_factory=DriveParams)


@dataclass(frozen=True)
class SharedMode:
    """A flexible mode of a structure several axes see: frequency (Hz), damping, modal mass and,
    per axis name, the mode-shape value phi at that axis's pinion and at its encoder."""

    frequency_hz: float
    damping: float
    modal_mass: float
    pinion: Mapping[str, float]
    encoder: Mapping[str, float]


@dataclass(frozen=True)
class MultiAxisConfig:
    """Axes of one antenna on a shared structure: per axis the rigid-body inertia and drive,
    shared flexible modes with their shapes at every axis's pinion and encoder.

    The structure (2.17-2.22, 2.32) has one rigid-body mode per axis (phi = 1 at that axis's
    pinion and encoder, 0 at the others') and the flexible modes of ``modes``; the module
    docstring gives the TOML layout :func:`load_antenna` reads it from.

    Attributes
    ----------
    name : str
        The antenna (``"dsn34-2axis"``).
    axes : tuple of AxisParams
        One or two axes, each named once.
    modes : tuple of SharedMode
        Flexible modes, each with a pinion and an encoder value for every axis.
    sample_rate_hz : float
        Rate of the field tests (Hz).
    source : str
        Where the configuration came from: the start of every error message about it.

    Raises
    ------
    AntidError
        No axis, an unknown or repeated axis, an inertia that is not positive, a rate that is
        not positive, or a mode without frequency > 0, 0 <= damping < 1, modal mass > 0 and a
        shape value for each axis.

    Examples
    --------
    >>> from antid import MultiAxisConfig, load_antenna
    >>> cfg = load_antenna("dsn34-2axis")
    >>> cfg.axis_names, len(cfg.modes), cfg.modes[1].encoder
    (('azimuth', 'elevation'), 8, {'azimuth': 0.6, 'elevation': 0.2})
    >>> cfg.structure_model().outputs
    ['az_pinion_rate', 'el_pinion_rate', 'az_encoder', 'el_encoder']
    >>> one = MultiAxisConfig.from_single(load_antenna("dsn34"))
    >>> one.axis_names, one.single().modes == load_antenna("dsn34").modes
    (('azimuth',), True)
    >>> cfg.single("antid model")
    Traceback (most recent call last):
    ...
    antid.errors.AntidError: built-in dsn34-2axis: describes the azimuth and elevation axes; antid model takes one
    """

    name: str
    axes: tuple[AxisParams, ...]
    modes: tuple[SharedMode, ...] = ()
    sample_rate_hz: float = 200.0
    source: str = "built-in"

    def __post_init__(self) -> None:
        where = self.source
        names = [a.axis for a in self.axes]
        if not names:
            raise AntidError(f"{where}: axes needs at least one of {', '.join(AXES)}")
        for a in self.axes:
            if a.axis not in AXES:
                raise AntidError(f"{where}: axes must be among {', '.join(AXES)}, got {a.axis!r}")
            if names.count(a.axis) > 1:
                raise AntidError(f"{where}: axis {a.axis} is given twice")
            if not a.inertia > 0:
                raise AntidError(f"{where}: axes.{a.axis}.inertia must be a positive number")
        if not self.sample_rate_hz > 0:
            raise AntidError(f"{where}: sample_rate_hz must be > 0, got {self.sample_rate_hz}")
        for i, m in enumerate(self.modes):
            if not (m.frequency_hz > 0 and 0 <= m.damping < 1 and m.modal_mass > 0):
                raise AntidError(f"{where}: structure.modes[{i}] needs frequency_hz > 0, "
                                 f"0 <= damping < 1, modal_mass > 0")
            for key in ("pinion", "encoder"):
                given = getattr(m, key)
                if set(given) != set(names):
                    raise AntidError(f"{where}: structure.modes[{i}].{key} needs a value for each of "
                                     f"{', '.join(names)}, got {', '.join(given) or 'none'}")

    @property
    def axis_names(self) -> tuple[str, ...]:
        """The axes, in the order of the model's signals."""
        return tuple(a.axis for a in self.axes)

    def structure_model(self) -> ModalModel:
        """Modal model of the shared structure, the axes' rigid-body modes first (2.17-2.22, 2.32).

        Inputs ``<ax>_gear_torque`` of every axis, then ``<ax>_wind_torque`` (N·m); outputs
        ``<ax>_pinion_rate`` (rad/s), then ``<ax>_encoder`` (rad), axes in :attr:`axis_names` order.
        """
        names = self.axis_names
        return _modal_structure([a.inertia for a in self.axes], self.modes,
                                [[m.pinion[a] for a in names] for m in self.modes],
                                [[m.encoder[a] for a in names] for m in self.modes],
                                [signal_name(a, "") for a in names])

    def single(self, what: str = "this") -> AntennaConfig:
        """The one axis as an :class:`AntennaConfig`; an :class:`AntidError` naming ``what`` for
        several axes."""
        if len(self.axes) != 1:
            raise AntidError(f"{self.source}: describes the {' and '.join(self.axis_names)} axes; {what} takes one")
        (a,) = self.axes
        modes = tuple(StructureMode(m.frequency_hz, m.damping, m.modal_mass, m.pinion[a.axis], m.encoder[a.axis])
                      for m in self.modes)
        return AntennaConfig(self.name, a.axis, a.inertia, modes, a.drive, self.sample_rate_hz, source=self.source)

    @classmethod
    def from_single(cls, cfg: AntennaConfig) -> "MultiAxisConfig":
        """The one-axis :class:`AntennaConfig` ``cfg`` (modal, not finite-element) as a one-axis config."""
        if cfg.fe is not None or cfg.inertia is None:
            raise AntidError(f"{cfg.source}: a finite-element structure has no per-axis mode shapes")
        modes = tuple(SharedMode(m.frequency_hz, m.damping, m.modal_mass, {cfg.axis: m.pinion}, {cfg.axis: m.encoder})
                      for m in cfg.modes)
        return cls(cfg.name, (AxisParams(cfg.axis, cfg.inertia, cfg.drive),), modes, cfg.sample_rate_hz, cfg.source)


def _modal_structure(inertias: list[float], modes, pinion: list[list[float]], encoder: list[list[float]],
                     prefixes: list[str]) -> ModalModel:
    """Rigid-body modes, one per axis, then the flexible ``modes`` (2.17-2.22, 2.32).

    With Phi_p, Phi_e (modes x axes) the shapes at the pinions and encoders (rigid mode k:
    1 at axis k, 0 elsewhere) and m the modal masses: B_m = [Phi_p, Phi_e] / m (gear torques
    at the pinions, wind torques where the encoders are), C_mv = [Phi_p^T; 0] (pinion rates),
    C_mq = [0; Phi_e^T] (encoder angles). ``prefixes`` start each axis's signal names.
    """
    k = len(inertias)
    w = np.concatenate([np.zeros(k), [2 * np.pi * m.frequency_hz for m in modes]])
    zeta = np.concatenate([np.zeros(k), [m.damping for m in modes]])
    mass = np.concatenate([np.asarray(inertias, float), [m.modal_mass for m in modes]])
    pin = np.vstack([np.eye(k), np.reshape(np.asarray(pinion, float), (-1, k))])
    enc = np.vstack([np.eye(k), np.reshape(np.asarray(encoder, float), (-1, k))])
    zero = np.zeros_like(pin.T)
    return ModalModel(w, zeta, mass, Bm=np.hstack([pin, enc]) / mass[:, None],
                      Cmq=np.vstack([zero, enc.T]), Cmv=np.vstack([pin.T, zero]),
                      inputs=[f"{p}gear_torque" for p in prefixes] + [f"{p}wind_torque" for p in prefixes],
                      outputs=[f"{p}pinion_rate" for p in prefixes] + [f"{p}encoder" for p in prefixes])


def builtin_names() -> list[str]:
    return sorted(p.stem for p in DATA.glob("*.toml"))


def load_antenna(name_or_path: str | Path) -> AntennaConfig | MultiAxisConfig:
    """The built-in configuration ``name_or_path`` (e.g. ``"dsn34"``) or a TOML file.

    Parameters
    ----------
    name_or_path : str or path-like
        A built-in name (``dsn34``, ``dsn34-2axis``, ``dsn70``, ``dss26``: ``antid/data/<name>.toml``)
        or a TOML file laid out as the module docstring shows; drive parameters it leaves out
        take Table 2.1's values.

    Returns
    -------
    AntennaConfig or MultiAxisConfig
        One axis (top-level ``axis``, ``[structure]`` with ``inertia``, ``[drive]``), or the axes
        of an ``[axes.<axis>]`` file.

    Raises
    ------
    AntidError
        Naming the file and key for a missing file, bad TOML, a missing or unknown key, or
        a bad value.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from antid import load_antenna
    >>> cfg = load_antenna("dsn34")
    >>> cfg.name, cfg.inertia, cfg.drive.N, cfg.source
    ('dsn34', 10000.0, 354.0, 'built-in dsn34')
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "bench.toml"
    >>> _ = path.write_text('''
    ... name = "bench"
    ... [structure]
    ... inertia = 50.0
    ... [[structure.modes]]
    ... frequency_hz = 12.0
    ... damping = 0.01
    ... modal_mass = 50.0
    ... pinion = 0.4
    ... encoder = 0.5
    ... [drive]
    ... N = 100.0
    ... ''')
    >>> bench = load_antenna(path)
    >>> bench.name, bench.axis, bench.modes[0].frequency_hz, bench.drive.N, bench.drive.k_g
    ('bench', 'azimuth', 12.0, 100.0, 1700000.0)
    >>> _ = path.write_text("name = 'bench'\\n[structure]\\ninertia = 50.0\\nmodes = 3\\n")
    >>> load_antenna(path)
    Traceback (most recent call last):
    ...
    antid.errors.AntidError: ...bench.toml: structure.modes must be an array of tables ([[structure.modes]])
    >>> _ = path.write_text('''
    ... [axes.azimuth]
    ... inertia = 50.0
    ... [axes.elevation]
    ... inertia = 20.0
    ... [[structure.modes]]
    ... frequency_hz = 12.0
    ... damping = 0.01
    ... modal_mass = 50.0
    ... pinion = {azimuth = 0.4, elevation = 0.1}
    ... encoder = {azimuth = 0.5}
    ... ''')
    >>> load_antenna(path)
    Traceback (most recent call last):
    ...
    antid.errors.AntidError: ...bench.toml: missing key structure.modes[0].encoder.elevation
    """
    text = str(name_or_path)
    path = DATA / f"{text}.toml" if text in builtin_names() else Path(text)
    where = "built-in " + text if path.parent == DATA else str(path)
    if not path.is_file():
        raise AntidError(f"{text}: no such antenna (built-in: {', '.join(builtin_names())}; "
                         f"or a .toml config file)")
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise AntidError(f"{where}: bad TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise AntidError(f"{where}: cannot read: {exc}") from None
    return config_from_dict(doc, where)


def load_axis(name_or_path: str | Path, what: str) -> AntennaConfig:
    """:func:`load_antenna` for ``what`` (a command, say) that takes one axis: a config of two
    axes is an :class:`AntidError` naming ``what``."""
    cfg = load_antenna(name_or_path)
    return cfg.single(what) if isinstance(cfg, MultiAxisConfig) else cfg


def config_from_dict(doc: Mapping[str, Any], where: str) -> AntennaConfig | MultiAxisConfig:
    """Build an :class:`AntennaConfig` (or, with ``axes``, a :class:`MultiAxisConfig`) from the
    TOML structure documented in the module."""
    if "axes" in doc:
        return _multi_axis_from_dict(doc, where)
    _known(doc, {"name", "axis", "sample_rate_hz", "structure", "drive"}, "", where)
    structure = _table(doc, "structure", where)
    _known(structure, {"inertia", "modes", "fe"}, "structure.", where)
    fe = None
    modes: tuple[StructureMode, ...] = ()
    inertia = None
    if "fe" in structure:
        t = _table(structure, "fe", where, "structure.")
        _known(t, {f.name for f in dataclasses.fields(FESource)}, "structure.fe.", where)
        fe = FESource(example=str(t.get("example", "lumped")),
                      n_dof=int(_number(t, "n_dof", where, "structure.fe.", 200)),
                      n_modes=int(_number(t, "n_modes", where, "structure.fe.", 8)),
                      damping=_number(t, "damping", where, "structure.fe.", None))
    else:
        inertia = _number(structure, "inertia", where, "structure.")
        raw = structure.get("modes", [])
        if not isinstance(raw, list):
            raise AntidError(f"{where}: structure.modes must be an array of tables ([[structure.modes]])")
        keys = [f.name for f in dataclasses.fields(StructureMode)]
        built = []
        for i, m in enumerate(raw):
            pre = f"structure.modes[{i}]."
            if not isinstance(m, dict):
                raise AntidError(f"{where}: {pre[:-1]} must be a table")
            _known(m, set(keys), pre, where)
            built.append(StructureMode(*(_number(m, k, where, pre) for k in keys)))
        modes = tuple(built)
    drive = doc.get("drive", {})
    if not isinstance(drive, dict):
        raise AntidError(f"{where}: drive must be a table")
    return AntennaConfig(
        name=str(doc.get("name", Path(where).stem)),
        axis=str(doc.get("axis", "azimuth")),
        inertia=inertia,
        modes=modes,
        drive=DriveParams.from_mapping(drive, f"{where}: drive"),
        sample_rate_hz=_number(doc, "sample_rate_hz", where, "", 200.0),
        fe=fe,
        source=where,
    )


def _multi_axis_from_dict(doc: Mapping[str, Any], where: str) -> MultiAxisConfig:
    _known(doc, {"name", "sample_rate_hz", "axes", "structure"}, "", where)
    axes_t = _table(doc, "axes", where)
    _known(axes_t, set(AXES), "axes.", where)
    axes = []
    for axis in AXES:  # azimuth before elevation, whatever the file's order
        if axis in axes_t:
            pre = f"axes.{axis}."
            t = _table(axes_t, axis, where, "axes.")
            _known(t, {"inertia", "drive"}, pre, where)
            drive = t.get("drive", {})
            if not isinstance(drive, dict):
                raise AntidError(f"{where}: {pre}drive must be a table")
            axes.append(AxisParams(axis, _number(t, "inertia", where, pre),
                                   DriveParams.from_mapping(drive, f"{where}: {pre}drive")))
    structure = doc.get("structure", {})
    if not isinstance(structure, dict):
        raise AntidError(f"{where}: structure must be a table")
    _known(structure, {"modes"}, "structure.", where)
    raw = structure.get("modes", [])
    if not isinstance(raw, list):
        raise AntidError(f"{where}: structure.modes must be an array of tables ([[structure.modes]])")
    return MultiAxisConfig(name=str(doc.get("name", Path(where).stem)), axes=tuple(axes),
                           modes=tuple(_shared_mode(m, i, [a.axis for a in axes], where) for i, m in enumerate(raw)),
                           sample_rate_hz=_number(doc, "sample_rate_hz", where, "", 200.0), source=where)


def _shared_mode(m: Any, i: int, axes: list[str], where: str) -> SharedMode:
    pre = f"structure.modes[{i}]."
    if not isinstance(m, dict):
        raise AntidError(f"{where}: {pre[:-1]} must be a table")
    _known(m, {"frequency_hz", "damping", "modal_mass", "pinion", "encoder"}, pre, where)
    shapes = []
    for key in ("pinion", "encoder"):
        if key in m and not isinstance(m[key], dict):
            raise AntidError(f"{where}: {pre}{key} must be a table of one value per axis "
                             f"({key} = {{{', '.join(f'{a} = ...' for a in axes)}}})")
        t = _table(m, key, where, pre)
        _known(t, set(axes), f"{pre}{key}.", where)
        shapes.append({axis: _number(t, axis, where, f"{pre}{key}.") for axis in axes})
    return SharedMode(*(_number(m, k, where, pre) for k in ("frequency_hz", "damping", "modal_mass")), *shapes)


_MISSING = object()


def _number(t: Mapping[str, Any], key: str, where: str, prefix: str, default: Any = _MISSING) -> Any:
    if key not in t:
        if default is _MISSING:
            raise AntidError(f"{where}: missing key {prefix}{key}")
        return default
    v = t[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise AntidError(f"{where}: {prefix}{key} must be a number, got {v!r}")
    return float(v)


def _table(t: Mapping[str, Any], key: str, where: str, prefix: str = "") -> Mapping[str, Any]:
    if key not in t:
        raise AntidError(f"{where}: missing table [{prefix}{key}]")
    if not isinstance(t[key], dict):
        raise AntidError(f"{where}: {prefix}{key} must be a table")
    return t[key]


def _known(t: Mapping[str, Any], allowed: set[str], prefix: str, where: str) -> None:
    unknown = sorted(set(t) - allowed)
    if unknown:
        raise AntidError(f"{where}: unknown key {prefix}{unknown[0]} (known: {', '.join(sorted(allowed))})")
