"""Two-mass drive fit on simulated FRFs with known parameters (antid.identification.twomass)."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from antid.errors import IdentificationError
from antid.identification.twomass import fit_two_mass, two_mass_response

TRUTH = {"J_M": 2.0e-3, "J_L": 3.0e-3, "c": 0.03, "k": 400.0, "b_M": 0.05, "T_d": 1.5e-4}


def _noisy_frf(rel_std: float, seed: int):
    f = np.arange(5.0, 300.0)
    H = two_mass_response(f, TRUTH)
    rng = np.random.default_rng(seed)
    sd = rel_std * np.abs(H)
    noise = sd / np.sqrt(2) * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    return f, H + noise, sd


def test_response_matches_scipy_transfer_function():
    # (TM1) without friction and delay against the polynomial form evaluated by scipy
    t = {k: TRUTH[k] for k in ("J_M", "J_L", "c", "k")}
    JM, JL, c, k = t.values()
    num = [JL, c, k]
    den = np.polymul([1, 0, 0], [JM * JL, c * (JM + JL), k * (JM + JL)])
    f = np.linspace(1, 200, 50)
    _, h = scipy.signal.freqs(num, den, worN=2 * np.pi * f)
    np.testing.assert_allclose(two_mass_response(f, t), h, rtol=1e-10)


def test_fit_recovers_parameters_and_intervals_cover():
    f, H, sd = _noisy_frf(0.01, seed=1)
    fit = fit_two_mass(f, H, sd)
    p = fit.params
    for name, true in TRUTH.items():
        assert p[name].identifiable, name
        lo, hi = p[name].ci95
        assert lo <= true <= hi, (name, true, p[name].ci95)
        assert p[name].value == pytest.approx(true, rel=0.05), name
    w_ar = np.sqrt(TRUTH["k"] / TRUTH["J_L"])
    w_r = np.sqrt(TRUTH["k"] * (TRUTH["J_M"] + TRUTH["J_L"]) / (TRUTH["J_M"] * TRUTH["J_L"]))
    assert p["f_antires"].value == pytest.approx(w_ar / (2 * np.pi), rel=2e-3)
    assert p["f_res"].value == pytest.approx(w_r / (2 * np.pi), rel=2e-3)
    assert p["J_L/J_M"].value == pytest.approx(1.5, rel=0.01)
    assert fit.fit.s2 == pytest.approx(1.0, abs=0.3)  # weights were the true noise


def test_absent_friction_is_flagged_not_invented():
    # truth without friction: b_M is a flat direction, reported unidentifiable at its ~0 start
    truth = dict(TRUTH, b_M=0.0)
    f = np.arange(5.0, 300.0)
    H = two_mass_response(f, truth)
    fit = fit_two_mass(f, H * (1 + 1e-3 * np.cos(f)), None)
    assert not fit.params["b_M"].identifiable
    assert fit.params["b_M"].ci95 is None
    assert fit.params["k"].value == pytest.approx(truth["k"], rel=0.01)


def test_too_few_lines_is_an_error():
    with pytest.raises(IdentificationError, match="lines"):
        fit_two_mass(np.arange(1.0, 5.0), np.ones(4, complex))
