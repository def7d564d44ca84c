r"""STAND-IN, to be replaced: a coupled two-axis antenna test for ``bench_mimo.py``.

The project's own coupled two-axis simulator is being built (branch sim2:
``antid.analytical.coupled_velocity_loops``, built-in config ``dsn34-2axis``,
``simulate_test(..., excite="both"|"azimuth"|"elevation")``). Until it is on main,
:func:`make_two_axis_case` simulates this stand-in with the same signature; replace its body
by the simulator then (truth: the loop's modes with ζ < 0.3 in the band, their shapes over
the two encoders, and its discrete FRF).

The stand-in is a continuous modal system, rate commands (az, el) → encoder angles (az, el):

.. math::

    \dot x_r = u, \qquad
    \ddot q_k + 2\zeta_k\omega_k \dot q_k + \omega_k^2 q_k = \gamma_k^T u, \qquad
    y = x_r + \sum_k r_k \varphi_k \dot q_k + v ,

one rigid-body integrator per axis (an encoder integrates its rate command) and 8 flexible
modes between 1.3 and 5.1 Hz, each seen by both encoders (shape φ_k) and driven by both
commands (participation γ_k); r_k = 2ζ_k g_k makes mode k's resonant peak g_k times the
integrator's response at ω_k. White-noise commands, white noise v on the encoders, 200 Hz, ZOH.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from _metrics import Modes, frf_matrix

from antid.lti import c2d, simulate_discrete

FS = 200.0
BAND = (1.0, 6.0)                 # Hz: the modes' band, where the FRF error is taken
F_HZ = np.array([1.3, 1.75, 2.2, 2.6, 3.05, 3.6, 4.3, 5.1])
ZETA = np.array([0.02, 0.015, 0.03, 0.012, 0.025, 0.02, 0.035, 0.03])
# shape and participation angles (rad): 0 is azimuth only, π/2 elevation only
SHAPE_ANGLE = np.array([0.15, 1.35, 0.6, 1.0, -0.5, 0.9, 0.3, -1.1])
PART_ANGLE = np.array([0.1, 1.4, 0.8, 0.7, -0.3, 1.2, 0.5, -0.8])
PEAK = np.array([1.5, 1.0, 0.8, 2.0, 0.6, 1.2, 0.5, 0.8])      # g_k
NOISE_RAD = 2e-4                  # encoder noise, rms (the commands are 1 rms)


@dataclass(frozen=True)
class TwoAxisTruth:
    """What the two-axis test is judged against.

    Attributes
    ----------
    modes : Modes
        The flexible modes (f, ζ, real shapes over the outputs).
    discrete : tuple of numpy.ndarray
        (A, B, C, D) at 1/fs (the response the data follow).
    fs : float
        Sample rate, Hz.
    band : (float, float)
        The modes' band, Hz.
    integrators : int
        Rigid-body integrators (one per axis).
    """

    modes: Modes
    discrete: tuple
    fs: float
    band: tuple[float, float]
    integrators: int = 2

    def frf(self, f_hz: np.ndarray) -> np.ndarray:
        """The true p × m response at ``f_hz`` (Hz), (F, p, m)."""
        return frf_matrix(*self.discrete, f_hz, 1 / self.fs)


def _continuous() -> tuple[np.ndarray, ...]:
    k = len(F_HZ)
    w = 2 * np.pi * F_HZ
    n = 2 + 2 * k
    A, B, C = np.zeros((n, n)), np.zeros((n, 2)), np.zeros((2, n))
    B[:2] = C[:, :2] = np.eye(2)
    for i in range(k):
        q, dq = 2 + 2 * i, 3 + 2 * i
        A[q, dq] = 1.0
        A[dq, q], A[dq, dq] = -w[i] ** 2, -2 * ZETA[i] * w[i]
        B[dq] = np.cos(PART_ANGLE[i]), np.sin(PART_ANGLE[i])
        C[:, dq] = 2 * ZETA[i] * PEAK[i] * np.array([np.cos(SHAPE_ANGLE[i]), np.sin(SHAPE_ANGLE[i])])
    return A, B, C, np.zeros((2, 2))


def make_two_axis_case(seed: int, excite: str = "both", duration_s: float = 300.0
                       ) -> tuple[np.ndarray, np.ndarray, float, TwoAxisTruth]:
    """STAND-IN (module docstring): one simulated two-axis test, (u N × 2, y N × 2, fs, truth).

    Parameters
    ----------
    seed : int
        Of the commands and the noise.
    excite : str
        ``"both"`` (independent white noise on both commands), ``"azimuth"`` or
        ``"elevation"`` (the other command held at zero).
    duration_s : float
        Length of the test, s.

    Returns
    -------
    u, y : numpy.ndarray
        Commands (rad/s) and encoder angles (rad), N × 2.
    fs : float
        Sample rate, Hz.
    truth : TwoAxisTruth
    """
    if excite not in ("both", "azimuth", "elevation"):
        raise ValueError(f"excite must be both, azimuth or elevation, not {excite!r}")
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * FS))
    u = rng.standard_normal((n, 2))
    if excite != "both":
        u[:, 1 if excite == "azimuth" else 0] = 0.0
    A, B, C, D = _continuous()
    disc = c2d(A, B, C, D, 1 / FS)
    y = simulate_discrete(*disc, u) + NOISE_RAD * rng.standard_normal((n, 2))
    shapes = np.stack([np.cos(SHAPE_ANGLE), np.sin(SHAPE_ANGLE)], axis=1).astype(complex)
    return u, y, FS, TwoAxisTruth(Modes(F_HZ.copy(), ZETA.copy(), shapes), disc, FS, BAND)
