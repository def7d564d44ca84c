"""A known coupled 2 × 2 structure for the multichannel tests: two rate commands → two encoders.

Eight modes between 1.3 and 5.1 Hz (a close pair at 2.9/3.05 Hz), each seen by both axes
with its own shape ψ over the encoders and participation over the commands (rank-one
residues by construction), and one rigid-body integrator per axis (encoder = ∫ rate).
The truth the tests compare with is this system itself: its modes, its shapes
(``antid.lti.mode_shapes``) and its exact frequency response.
"""
from __future__ import annotations

import numpy as np

from antid.lti import StateSpaceMatrices, c2d, simulate_discrete
from fieldlogs import Recording

FREQ = np.array([1.3, 1.9, 2.4, 2.9, 3.05, 3.8, 4.4, 5.1])
ZETA = np.array([0.02, 0.015, 0.02, 0.01, 0.012, 0.025, 0.02, 0.03])
SHAPES = np.array([[1, 0.3], [0.2, 1], [1, -0.6], [0.5, 1], [1, 0.4], [-0.3, 1], [1, 0.8], [0.6, -1]], float)
INPUTS, OUTPUTS = ["/az/rate_cmd", "/el/rate_cmd"], ["/az/encoder", "/el/encoder"]


def continuous() -> StateSpaceMatrices:
    n = 2 + 2 * len(FREQ)
    A, B, C = np.zeros((n, n)), np.zeros((n, 2)), np.zeros((2, n))
    B[0, 0] = B[1, 1] = C[0, 0] = C[1, 1] = 1.0
    for j, (f, z) in enumerate(zip(FREQ, ZETA)):
        w, k = 2 * np.pi * f, 2 + 2 * j
        A[k:k + 2, k:k + 2] = [[0, 1], [-w * w, -2 * z * w]]
        B[k + 1] = 0.3 * SHAPES[j] * w
        C[:, k] = 0.2 * SHAPES[j] * w
    return StateSpaceMatrices(A, B, C, np.zeros((2, 2)))


def recording(duration_s: float = 300.0, fs: float = 200.0, seed: int = 1, excite=(0, 1),
              noise: float = 2e-6, name: str | None = None) -> Recording:
    """White noise (0.02 rad/s RMS) at the excited commands, the others held at 0; white encoder noise."""
    rng = np.random.default_rng(seed)
    N = int(duration_s * fs)
    u = np.zeros((N, 2))
    for i in excite:
        u[:, i] = 0.02 * rng.standard_normal(N)
    y = simulate_discrete(*c2d(*continuous().matrices, 1 / fs), u) + noise * rng.standard_normal((N, 2))
    sig = dict(zip(INPUTS + OUTPUTS, [u[:, 0], u[:, 1], y[:, 0], y[:, 1]]))
    return Recording(name or f"coupled-{seed}", fs, 0, sig, [(0, N)], {}, [])


def mac(a, b) -> float:
    a, b = np.asarray(a, complex), np.asarray(b, complex)
    return float(abs(np.vdot(a, b)) ** 2 / (np.vdot(a, a).real * np.vdot(b, b).real))
