"""Rigid antenna and its velocity loop (antenna-model.md 2.1-2.3).

``J w' = tau`` gives the plant ``G(s) = w / tau = 1 / (J s)``; a proportional velocity
controller k_o closes the loop ``w / w_r = 1 / (1 + T s)`` with ``T = J / k_o`` and
bandwidth ``B = k_o / J`` rad/s.
"""
from __future__ import annotations

import control

from antid.errors import AntidError


def _positive(**values: float) -> None:
    for k, v in values.items():
        if not v > 0:
            raise AntidError(f"{k} must be > 0, got {v}")


def rigid_plant(J: float) -> control.TransferFunction:
    """G(s) = 1 / (J s), torque to rate (2.1)."""
    _positive(J=J)
    return control.tf([1.0], [J, 0.0])


def rigid_velocity_loop(J: float, k_o: float) -> control.TransferFunction:
    """Closed loop k_o G / (1 + k_o G) = 1 / (1 + T s), rate command to rate (2.2)."""
    _positive(J=J, k_o=k_o)
    return control.feedback(k_o * rigid_plant(J), 1)


def time_constant(J: float, k_o: float) -> float:
    """T = J / k_o, s (2.2)."""
    _positive(J=J, k_o=k_o)
    return J / k_o


def bandwidth(J: float, k_o: float) -> float:
    """B = k_o / J, rad/s (2.3)."""
    return 1.0 / time_constant(J, k_o)


def gain_for_bandwidth(J: float, B: float) -> float:
    """The controller gain k_o = B J that gives bandwidth B rad/s (2.3)."""
    _positive(J=J, B=B)
    return B * J
