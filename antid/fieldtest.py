"""What a simulated field test is made of by default: the test signals, the sensors' noise
and the calm-day settings of :mod:`antid.simulate` (its module docstring says why these values).

A module of constants and one small dataclass, importing nothing heavy: ``antid simulate
--help`` prints these defaults without loading python-control, scipy or mcap.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from antid.errors import AntidError

__all__ = ["DEFAULT_AMPLITUDE", "DEFAULT_BAND", "DEFAULT_ENCODER_BITS", "DEFAULT_T0_NS", "DEFAULT_WIND_CORNER_HZ",
           "DEFAULT_WIND_RMS", "EXCITE", "KINDS", "OUTPUTS", "SensorNoise"]

#: The excitation signals :class:`antid.excitation.Excitation` generates.
KINDS = ("white_noise", "chirp", "multisine", "prbs")
#: Which rate commands carry the excitation: every axis of the antenna, or one.
EXCITE = ("both", "azimuth", "elevation")
#: 2026-01-01T00:00:00Z: a fixed start time keeps the written log deterministic.
DEFAULT_T0_NS = 1_767_225_600 * 10**9
#: Excitation amplitude at the rate command (rad/s; RMS or peak, see antid.excitation).
DEFAULT_AMPLITUDE = 0.02
DEFAULT_BAND = (0.05, 20.0)
DEFAULT_ENCODER_BITS = 24
#: Wind-gust torque at the axis: RMS (N·m) and corner frequency (Hz) of the shaping filter.
DEFAULT_WIND_RMS = 1.0e3
DEFAULT_WIND_CORNER_HZ = 0.1
OUTPUTS = ("encoder", "tachometer", "current")


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the white measurement noise of each sensor (SI units)."""

    encoder_rad: float = 0.5e-6
    tachometer_rad_s: float = 2.0e-5
    current_a: float = 0.05

    def __post_init__(self) -> None:
        for name in ("encoder_rad", "tachometer_rad_s", "current_a"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise AntidError(f"noise {name} must be a finite number >= 0, got {value}")

    def std(self, output: str) -> float:
        """The noise standard deviation of ``output`` (one of :data:`OUTPUTS`)."""
        return {"encoder": self.encoder_rad, "tachometer": self.tachometer_rad_s,
                "current": self.current_a}[output]
