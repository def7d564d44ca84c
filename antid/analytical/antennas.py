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
        w = np.array([0.0] + [2 * np.pi * m.frequency_hz for m in self.modes])
        zeta = np.array([0.0] + [m.damping for m in self.modes])
        mass = np.array([self.inertia] + [m.modal_mass for m in self.modes])
        pin = np.array([1.0] + [m.pinion for m in self.modes])
        enc = np.array([1.0] + [m.encoder for m in self.modes])
        zero = np.zeros_like(w)
        return ModalModel(w, zeta, mass, Bm=np.column_stack([pin, enc]) / mass[:, None],
                          Cmq=np.vstack([zero, enc]), Cmv=np.vstack([pin, zero]),
                          inputs=["gear_torque", "wind_torque"], outputs=["pinion_rate", "encoder"])


def builtin_names() -> list[str]:
    return sorted(p.stem for p in DATA.glob("*.toml"))


def load_antenna(name_or_path: str | Path) -> AntennaConfig:
    """The built-in configuration ``name_or_path`` (e.g. ``"dsn34"``) or a TOML file.

    Parameters
    ----------
    name_or_path : str or path-like
        A built-in name (``dsn34``, ``dsn70``, ``dss26``: ``antid/data/<name>.toml``) or a TOML
        file laid out as the module docstring shows; drive parameters it leaves out take
        Table 2.1's values.

    Returns
    -------
    AntennaConfig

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


def config_from_dict(doc: Mapping[str, Any], where: str) -> AntennaConfig:
    """Build an :class:`AntennaConfig` from the TOML structure documented in the module."""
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
