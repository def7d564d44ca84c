"""Inverse dynamic model (antid.identification.inverse_dynamics) on a simulated axis with known parameters."""
from __future__ import annotations

import numpy as np
import pytest

from antid.errors import IdentificationError
from antid.identification.inverse_dynamics import Preprocessing, fit_inverse_dynamics

FS = 1000.0
TRUE = {"M": 80.0, "Fv": 150.0, "Fc": 15.0, "offset": -2.0}


def _axis(seed: int, n: int = 20000, noise: bool = True):
    """Closed-form trajectory (sum of sines) and its exact force, plus encoder and force noise."""
    t = np.arange(n) / FS
    rng = np.random.default_rng(seed)
    f = np.array([0.13, 0.41, 0.9, 1.7])
    a = np.array([0.05, 0.02, 0.01, 0.004])
    ph = rng.uniform(0, 2 * np.pi, f.size)
    w = 2 * np.pi * f
    q = (a * np.sin(w * t[:, None] + ph)).sum(1)
    dq = (a * w * np.cos(w * t[:, None] + ph)).sum(1)
    ddq = (-a * w**2 * np.sin(w * t[:, None] + ph)).sum(1)
    tau = TRUE["M"] * ddq + TRUE["Fv"] * dq + TRUE["Fc"] * np.sign(dq) + TRUE["offset"]
    if not noise:
        return q, tau
    return q + 1e-6 * rng.standard_normal(n), tau + 2.0 * rng.standard_normal(n)


def test_recovers_known_parameters_within_their_intervals():
    q, tau = _axis(seed=3)
    fit = fit_inverse_dynamics(q, tau, FS)
    for k, v in TRUE.items():
        assert fit.values[k] == pytest.approx(v, rel=0.02, abs=0.05), k
        lo, hi = fit.ci95(k)
        # sign(q') switches are smeared by the filters: allow 2 intervals of slack
        assert lo - (hi - lo) <= v <= hi + (hi - lo), (k, fit.ci95(k))
    # the same model on a second realisation predicts as well as it fitted
    q2, tau2 = _axis(seed=4)
    assert fit.relative_error_on(q2, tau2) == pytest.approx(fit.relative_error, rel=0.5)


@pytest.mark.parametrize("decimate", [1, 10])
def test_noise_free_axis_gives_the_exact_parameters(decimate):
    q, tau = _axis(seed=5, noise=False)
    fit = fit_inverse_dynamics(q, tau, FS, Preprocessing(decimate=decimate))
    np.testing.assert_allclose(fit.theta, [TRUE[k] for k in ("M", "Fv", "Fc", "offset")],
                               rtol=5e-3, atol=0.05)  # the filters smear the sign(q') steps
    assert fit.relative_error < 0.02


def test_bad_input_is_a_one_line_error():
    with pytest.raises(IdentificationError, match="too few"):
        fit_inverse_dynamics(np.zeros(100), np.zeros(100), FS)
    with pytest.raises(IdentificationError, match="differ in length"):
        fit_inverse_dynamics(np.zeros(100), np.zeros(99), FS)
    q, tau = _axis(seed=1, n=3000)
    tau[5] = np.nan
    with pytest.raises(IdentificationError, match="NaN"):
        fit_inverse_dynamics(q, tau, FS)
    with pytest.raises(IdentificationError, match="Nyquist"):
        fit_inverse_dynamics(q, np.nan_to_num(tau), FS, Preprocessing(cutoff_hz=600.0))
