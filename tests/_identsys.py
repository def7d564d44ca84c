"""Test systems for the identification tests, built with scipy/control only.

A velocity loop stand-in: rate command -> encoder angle
    G(s) = (1/s) · 1/(1 + s/ω_lag) · (1 + Σ_i g_i ω_i² / (s² + 2ζ_i ω_i s + ω_i²)),
modes at the dsn34 frequencies 2.10, 2.88, 2.99, 3.87 Hz, discretised exactly (ZOH, scipy),
wind torque through the same modes with other participations, white sensor noise.
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from scipy import signal

MODES_HZ = (2.10, 2.88, 2.99, 3.87)
DAMPING = (0.02, 0.015, 0.02, 0.012)
GAINS = (0.5, -0.25, 0.35, 0.2)
WIND_GAINS = (1.0, 0.6, -0.5, 0.3)
LAG_HZ = 6.0


@dataclass
class TestSystem:
    fs: float
    num: np.ndarray      # continuous G(s), rate command -> angle
    den: np.ndarray
    numw: np.ndarray     # wind -> angle
    denw: np.ndarray
    modes_hz: tuple
    damping: tuple

    def response(self, f: np.ndarray) -> np.ndarray:
        """Exact discrete (ZOH) response at f Hz."""
        return _discrete(self.num, self.den, self.fs)(np.exp(2j * np.pi * np.asarray(f) / self.fs))


def _tf(gains, modes_hz, damping, lag_hz):
    wl = 2 * np.pi * lag_hz
    num, den = np.array([1.0]), np.array([1.0])
    # 1 + Σ g_i ω_i²/(s²+2ζωs+ω²) over a common denominator
    dens = [np.array([1.0, 2 * z * 2 * np.pi * f, (2 * np.pi * f) ** 2]) for f, z in zip(modes_hz, damping)]
    den = np.array([1.0])
    for d in dens:
        den = np.polymul(den, d)
    num = den.copy()
    for g, f, d in zip(gains, modes_hz, dens):
        rest = np.array([1.0])
        for d2 in dens:
            if d2 is not d:
                rest = np.polymul(rest, d2)
        num = np.polyadd(num, g * (2 * np.pi * f) ** 2 * rest)
    den = np.polymul(den, [1.0 / wl, 1.0, 0.0])     # lag × integrator
    return num, den


def make_system(fs: float = 200.0, modes_hz=MODES_HZ, damping=DAMPING, gains=GAINS) -> TestSystem:
    num, den = _tf(gains, modes_hz, damping, LAG_HZ)
    numw, denw = _tf(WIND_GAINS[: len(modes_hz)], modes_hz, damping, LAG_HZ)
    return TestSystem(fs, num, den, 1e-3 * numw, denw, tuple(modes_hz), tuple(damping))


def _discrete(num, den, fs) -> control.StateSpace:
    return control.sample_system(control.ss(control.tf(num, den)), 1 / fs, "zoh")


def zoh_filter(num, den, fs, x):
    """x filtered by the ZOH discretisation of num(s)/den(s) at fs (scipy's dlsim)."""
    d = _discrete(num, den, fs)
    return signal.dlsim((d.A, d.B, d.C, d.D, 1 / fs), x)[1][:, 0]


def simulate(sys: TestSystem, duration_s: float, *, excitation: str = "white_noise", seed: int = 0,
             noise_rad: float = 2e-6, wind: float = 0.3, f_hi: float = 20.0):
    """(u, y): rate command (rad/s) and encoder angle (rad) sampled at ``sys.fs``."""
    rng = np.random.default_rng(seed)
    n = int(duration_s * sys.fs)
    t = np.arange(n) / sys.fs
    if excitation == "white_noise":
        sos = signal.butter(6, f_hi, fs=sys.fs, output="sos")
        u = signal.sosfilt(sos, rng.standard_normal(n)) * 1e-3
    elif excitation == "chirp":
        u = 1e-3 * signal.chirp(t, 0.05, t[-1], f_hi, method="logarithmic")
    elif excitation == "multisine":
        period = int(sys.fs * 20)
        k = np.arange(1, int(f_hi * 20))
        ph = rng.uniform(0, 2 * np.pi, len(k))
        tp = np.arange(period) / sys.fs
        one = np.sum(np.cos(2 * np.pi * np.outer(k / 20, tp) + ph[:, None]), axis=0)
        u = 1e-3 * np.tile(one / one.std(), n // period + 1)[:n]
    else:
        raise ValueError(excitation)
    y = zoh_filter(sys.num, sys.den, sys.fs, u)
    if wind:
        w = signal.sosfilt(signal.butter(2, 0.5, fs=sys.fs, output="sos"), rng.standard_normal(n)) * wind
        y = y + zoh_filter(sys.numw, sys.denw, sys.fs, w)
    return u, y + noise_rad * rng.standard_normal(n)


MANY_MODES_HZ = (2.1, 3.4, 4.6, 5.2, 5.25, 6.9, 8.3, 10.1, 12.4, 12.52)   # two pairs 1 % apart
MANY_DAMPING = (0.02, 0.015, 0.03, 0.01, 0.012, 0.025, 0.02, 0.03, 0.015, 0.018)


def many_mode_structure(seed: int, fs: float = 200.0, duration_s: float = 300.0, noise: float = 0.02):
    """(u, y): a ground-vibration-test stand-in, force -> acceleration of a structure with the
    modes MANY_MODES_HZ / MANY_DAMPING (no integrator: x'' is the output, a feedthrough D),
    modal gains of random size and sign, white force, white sensor noise of ``noise`` × std(y);
    discretised exactly (ZOH, control.sample_system)."""
    rng = np.random.default_rng(seed)
    gains = rng.uniform(0.3, 1.0, len(MANY_MODES_HZ)) * rng.choice([-1, 1], len(MANY_MODES_HZ))
    n = 2 * len(MANY_MODES_HZ)
    A, B, C, D = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n)), np.zeros((1, 1))
    for i, (f, z, g) in enumerate(zip(MANY_MODES_HZ, MANY_DAMPING, gains)):
        w = 2 * np.pi * f
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[0, 1], [-w * w, -2 * z * w]]
        B[2 * i + 1, 0] = 1.0
        C[0, 2 * i:2 * i + 2] = g * np.array([-w * w, -2 * z * w])
        D[0, 0] += g
    d = control.sample_system(control.ss(A, B, C, D), 1 / fs, "zoh")
    N = int(duration_s * fs)
    u = rng.standard_normal(N)
    y = signal.dlsim((d.A, d.B, d.C, d.D, 1 / fs), u)[1][:, 0]
    return u, y + noise * np.std(y) * rng.standard_normal(N)


def match_modes(truth_hz, found_hz) -> list[tuple[int, int]]:
    """One-to-one pairs (truth index, found index), nearest relative frequency first."""
    dist = sorted((abs(g / f - 1), i, j) for i, f in enumerate(truth_hz) for j, g in enumerate(found_hz))
    used_i, used_j, pairs = set(), set(), []
    for _, i, j in dist:
        if i not in used_i and j not in used_j:
            used_i.add(i)
            used_j.add(j)
            pairs.append((i, j))
    return sorted(pairs)
