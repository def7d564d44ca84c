"""antid.refine: frequency-domain ML on the full-record DFT against a known system."""
import numpy as np
import pytest

from _identsys import DAMPING, MODES_HZ, make_system, simulate
from antid.errors import IdentificationError
from antid.frf import estimate_frf
from antid.modeldoc import StateSpaceMatrices
from antid.refine import line_data, refine_modal

FS = 200.0
BAND = (0.1, 15.0)


@pytest.fixture(scope="module")
def lines():
    s = make_system(FS)
    u, y = simulate(s, 300, seed=21)
    frf = estimate_frf(u, y, FS)
    return s, line_data([(u, y)], FS, BAND, lambda f: np.interp(f, frf.f, frf.noise_var))


def _check(fit, s, f_tol=0.002, z_tol=0.1):
    assert len(fit.freq_hz) == len(MODES_HZ)
    np.testing.assert_allclose(fit.freq_hz, MODES_HZ, rtol=f_tol)
    np.testing.assert_allclose(fit.damping, DAMPING, rtol=z_tol)
    f = np.linspace(*BAND, 400)
    err = 20 * np.log10(np.abs(fit.response(f) / s.response(f)))
    assert np.median(np.abs(err)) < 0.1


def test_converges_from_perturbed_poles_and_cis_cover_truth(lines):
    s, data = lines
    fit = refine_modal(data, 1 / FS, np.array(MODES_HZ) * [1.01, 0.99, 1.01, 0.99], np.array(DAMPING) * 1.5,
                       [2 * np.pi * 8], select=False)
    _check(fit, s)
    # 95 % intervals: the truth inside (allowing 2x width for the 8 checks together)
    for (lo, hi), f0 in zip(fit.ci_freq, MODES_HZ):
        c, h = (lo + hi) / 2, (hi - lo) / 2
        assert abs(c - f0) <= 2 * h
    for (lo, hi), z0 in zip(fit.ci_damping, DAMPING):
        c, h = (lo + hi) / 2, (hi - lo) / 2
        assert abs(c - z0) <= 2 * h
    # the state space built from the fit is the same model
    A, B, C, D = fit.state_space()
    f = np.linspace(0.2, 10, 50)
    np.testing.assert_allclose(StateSpaceMatrices(A, B, C, D).frequency_response(f, 1 / FS), fit.response(f),
                               rtol=1e-8)


@pytest.mark.parametrize("start,what", [
    (([2.1, 2.88, 2.99, 3.87, 2.5], [0.02, 0.015, 0.02, 0.012, 0.3]), "removed"),   # a spurious extra mode
    (([2.1, 2.9, 3.87], [0.02, 0.03, 0.012]), "added"),                            # 2.99 merged into 2.88
])
def test_bic_selects_the_true_number_of_modes(lines, start, what):
    s, data = lines
    fit = refine_modal(data, 1 / FS, *start, [2 * np.pi * 8])
    _check(fit, s)
    assert any(what in h for h in fit.history), fit.history


def test_too_few_lines():
    s = make_system(FS)
    u, y = simulate(s, 5, seed=1, wind=0)
    data = line_data([(u, y)], FS, (1.0, 2.0), lambda f: np.ones_like(f))
    with pytest.raises(IdentificationError, match="frequency lines"):
        refine_modal(data, 1 / FS, [1.5], [0.02])
