"""Drive parameter study (antenna-model.md 2.5): gearbox stiffness k_g or motor inertia J_m
scaled by factors, and what that does to the velocity loop.

For each factor: the bandwidth (-3 dB of rate_cmd -> encoder *rate*, i.e. s times the
encoder response, whose DC gain is 1), the drive resonance (frequency and the rate
response's peak there) and the structure's fundamental in the loop.

Which closed-loop pole pair is "the drive" and which "the structure" is decided by
where the mode's energy sits (written here; no library classifies modes this way): for
the eigenvector v of a pole pair, the gearbox holds ``k_g |delta|^2``, the motor
``J_m |w_m|^2``, flexible mode i ``m_i (|w_i q_i|^2 + |q_i'|^2)``, the rigid body ``J |q'|^2``
(twice the peak energies). The drive resonance is the pair with the largest gearbox
share; the structural fundamental is the lowest pair whose flexible modes hold most of
the energy.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import control
import numpy as np
from scipy.optimize import brentq

from antid.analytical.antennas import AntennaConfig
from antid.analytical.loop import rate_to_encoder, velocity_loop
from antid.errors import AntidError
from antid.lti import pole_frequency_damping
from fieldlogs.progress import Progress

PARAMETERS = ("k_g", "J_m")


@dataclass(frozen=True)
class StudyRow:
    factor: float
    value: float
    bandwidth_hz: float
    drive_resonance_hz: float
    drive_damping: float
    drive_peak_db: float
    structural_fundamental_hz: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def rate_response(encoder: control.StateSpace, f_hz: np.ndarray | float) -> np.ndarray:
    """rate_cmd -> encoder rate, ``j 2 pi f H(j 2 pi f)`` for the SISO rate_cmd -> encoder
    system (dimensionless, 1 at DC)."""
    s = 2j * np.pi * np.asarray(f_hz, dtype=float)
    return s * encoder(s)


def bandwidth_hz(encoder: control.StateSpace, f_max_hz: float = 100.0) -> float:
    """First frequency where |rate response| falls to 1/sqrt(2) (-3 dB of its DC value 1)."""
    f = np.logspace(-3, np.log10(f_max_hz), 2000)
    below = np.flatnonzero(np.abs(rate_response(encoder, f)) < 1 / np.sqrt(2))
    if below.size == 0 or below[0] == 0:
        raise AntidError(f"rate response has no -3 dB point in 1 mHz..{f_max_hz:g} Hz")
    k = below[0]
    return float(brentq(lambda x: abs(rate_response(encoder, x)) - 1 / np.sqrt(2), f[k - 1], f[k]))


def mode_energies(cfg: AntennaConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed-loop pole pairs (upper half-plane) with their gearbox and flexible-structure
    energy shares (see the module docstring)."""
    loop = velocity_loop(cfg)
    lam, V = np.linalg.eig(loop.A)
    keep = lam.imag > 0
    lam, V = lam[keep], V[:, keep]
    idx = {name: i for i, name in enumerate(loop.state_labels)}
    st = cfg.structure_model()
    gear = cfg.drive.k_g * np.abs(V[idx["drive_gear_delta"]]) ** 2
    motor = cfg.drive.J_m * np.abs(V[idx["drive_motor_w_m"]]) ** 2
    flex = np.zeros(lam.size)
    rigid = np.zeros(lam.size)
    for i, (w, m) in enumerate(zip(st.omega, st.modal_mass)):
        q, v = np.abs(V[idx[f"structure_mode{i}_q"]]) ** 2, np.abs(V[idx[f"structure_mode{i}_v"]]) ** 2
        if w == 0.0:
            rigid += m * v
        else:
            flex += m * (q + v)
    total = gear + motor + flex + rigid
    order = np.argsort(np.abs(lam))
    return lam[order], (gear / total)[order], (flex / total)[order]


def loop_characteristics(cfg: AntennaConfig, factor: float = 1.0, value: float | None = None) -> StudyRow:
    lam, gear_share, flex_share = mode_energies(cfg)
    encoder = rate_to_encoder(cfg)
    d = int(np.argmax(gear_share))
    structural = lam[flex_share > 0.5]
    f_d, zeta_d = pole_frequency_damping(lam[d])
    # the peak of the rate response near the drive resonance
    f = f_d * np.linspace(0.8, 1.25, 200)
    return StudyRow(
        factor=float(factor),
        value=float(value) if value is not None else float("nan"),
        bandwidth_hz=bandwidth_hz(encoder),
        drive_resonance_hz=float(f_d),
        drive_damping=float(zeta_d),
        drive_peak_db=float(20 * np.log10(np.abs(rate_response(encoder, f)).max())),
        structural_fundamental_hz=pole_frequency_damping(structural[0])[0] if structural.size else float("nan"),
    )


def varied(cfg: AntennaConfig, parameter: str, factor: float) -> AntennaConfig:
    """``cfg`` with drive ``parameter`` (``k_g`` or ``J_m``) multiplied by ``factor``."""
    if parameter not in PARAMETERS:
        raise AntidError(f"study parameter must be one of {', '.join(PARAMETERS)}, got {parameter!r}")
    if not (np.isfinite(factor) and factor > 0):
        raise AntidError(f"study factors must be positive numbers, got {factor}")
    return cfg.replace(drive=dataclasses.replace(cfg.drive, **{parameter: getattr(cfg.drive, parameter) * factor}))


def drive_study(cfg: AntennaConfig, parameter: str, factors: Sequence[float],
                progress: Progress | None = None) -> list[StudyRow]:
    """Scale drive ``parameter`` (``k_g`` or ``J_m``) by each factor and characterise the loop."""
    if not factors:
        raise AntidError("study needs at least one factor")
    rows = []
    for i, x in enumerate(factors):
        if progress:
            progress(i / len(factors), f"{parameter} x {x:g}")
        v = varied(cfg, parameter, x)
        rows.append(loop_characteristics(v, x, getattr(v.drive, parameter)))
    if progress:
        progress(1.0, "done")
    return rows


def study_curves(cfg: AntennaConfig, parameter: str, factors: Sequence[float],
                 f_hz: np.ndarray | None = None) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """``(label, f_hz, |rate response|)`` per factor, for :func:`antid.plots.plot_study`."""
    f = np.logspace(-2, 2, 600) if f_hz is None else np.asarray(f_hz, float)
    return [(f"{parameter} x {x:g}", f, np.abs(rate_response(rate_to_encoder(varied(cfg, parameter, x)), f)))
            for x in factors]
