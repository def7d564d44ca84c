"""Log-parametrised grey-box FRF fit (antid.identification.greybox) on small closed-form models."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize

from antid.errors import IdentificationError
from antid.identification.greybox import fit_log_parameters, frf_weight

F = np.linspace(0.1, 10.0, 200)


def lowpass(t):
    """gain * a / (1 + s/w1) / (1 + s/w2): only the product gain * a is determined."""
    s = 2j * np.pi * F
    return t["gain"] * t["a"] / (1 + s / t["w1"]) / (1 + s / t["w2"])


TRUE = {"gain": 2.0, "a": 1.5, "w1": 6.0, "w2": 40.0}


def _measured(rel: float, seed: int):
    rng = np.random.default_rng(seed)
    H = lowpass(TRUE)
    sd = rel * np.abs(H)
    return H + sd / np.sqrt(2) * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)), sd


def test_matches_a_direct_least_squares_and_its_covariance():
    H, sd = _measured(0.02, seed=0)
    prior = {"gain": 1.0, "a": 1.5, "w1": 3.0, "w2": 40.0}
    fit = fit_log_parameters(lowpass, H, frf_weight(H, sd), prior, ["gain", "w1"])
    assert fit.identifiable == {"gain": True, "w1": True}

    # independent: plain complex residual / sigma on the linear parameters, scipy's own solver
    def resid(p):
        r = (lowpass({**prior, "gain": p[0], "w1": p[1]}) - H) / sd
        return np.concatenate([r.real, r.imag])
    ref = scipy.optimize.least_squares(resid, [1.0, 3.0], xtol=1e-14, ftol=1e-14)
    np.testing.assert_allclose([fit.values["gain"], fit.values["w1"]], ref.x, rtol=2e-3)
    # covariance: to first order the same on both parametrisations (log vs linear)
    cov_lin = np.linalg.inv(ref.jac.T @ ref.jac) * (2 * ref.cost / (2 * F.size - 2))
    std_log = np.sqrt(np.diag(fit.cov_log))
    np.testing.assert_allclose(std_log, np.sqrt(np.diag(cov_lin)) / ref.x, rtol=0.1)
    assert fit.s2 == pytest.approx(1.0, abs=0.25)
    for n in ("gain", "w1"):
        lo, hi = fit.ci95[n]
        assert lo < {"gain": 2.0, "w1": 6.0}[n] < hi  # gain: truth gain * a / prior a


def test_product_pair_is_flagged_and_the_other_kept_at_its_prior():
    H, sd = _measured(0.01, seed=1)
    prior = {"gain": 1.0, "a": 1.0, "w1": 5.0, "w2": 40.0}
    fit = fit_log_parameters(lowpass, H, frf_weight(H, sd), prior, ["gain", "a", "w1"])
    flagged = [n for n in ("gain", "a") if not fit.identifiable[n]]
    assert len(flagged) == 1
    kept = "a" if flagged == ["gain"] else "gain"
    assert fit.values[flagged[0]] == prior[flagged[0]]
    assert fit.ci95[flagged[0]] is None
    assert fit.values["gain"] * fit.values["a"] == pytest.approx(3.0, rel=0.01)
    assert fit.identifiable[kept] and fit.identifiable["w1"]


def test_pole_far_above_the_band_is_flagged_not_invented():
    # w2 = 1e5 rad/s sits 1600x above the top line: its phase lag there (6e-4 rad) is
    # below what 200 lines at 2 % noise resolve
    truth = dict(TRUE, w2=1e5)
    rng = np.random.default_rng(2)
    H = lowpass(truth) * (1 + 0.02 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)) / np.sqrt(2))
    sd = 0.02 * np.abs(H)
    prior = dict(truth, w2=3e4)
    fit = fit_log_parameters(lowpass, H, frf_weight(H, sd), prior, ["gain", "w1", "w2"])
    assert not fit.identifiable["w2"]
    assert fit.values["w2"] == 3e4
    assert fit.values["w1"] == pytest.approx(6.0, rel=0.02)


def test_bad_requests():
    H = lowpass(TRUE)
    w = np.ones(F.size)
    with pytest.raises(IdentificationError, match="unknown parameter"):
        fit_log_parameters(lowpass, H, w, TRUE, ["nope"])
    with pytest.raises(IdentificationError, match="must start > 0"):
        fit_log_parameters(lowpass, H, w, dict(TRUE, w1=0.0), ["w1"])
