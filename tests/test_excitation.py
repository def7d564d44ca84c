"""Excitation signals: spectra, periodicity, instantaneous frequency, MLS properties."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from antid.errors import AntidError
from antid.excitation import Excitation, chirp, multisine, prbs, prbs_plan, white_noise

FS = 200.0


def test_white_noise_power_stays_in_band_and_rms_is_amplitude():
    u = white_noise(2**16, FS, amplitude=0.3, f_lo=2.0, f_hi=20.0, rng=np.random.default_rng(1))
    assert u.dtype == np.float64 and u.shape == (2**16,)
    assert np.sqrt(np.mean(u**2)) == pytest.approx(0.3, rel=1e-12)
    f, p = scipy.signal.welch(u, FS, nperseg=2048)
    df = f[1] - f[0]
    inside = p[(f > 2.0 + 2 * df) & (f < 20.0 - 2 * df)].mean()
    outside = p[(f < 2.0 - 3 * df) | (f > 20.0 + 3 * df)].mean()
    assert inside > 1e4 * outside
    # Flat inside: the level is the variance spread evenly over the band.
    assert inside == pytest.approx(0.3**2 / 18.0, rel=0.1)


def test_white_noise_is_deterministic_for_a_seed():
    a = white_noise(5000, FS, amplitude=1, f_lo=0.1, f_hi=10, rng=np.random.default_rng(7))
    b = white_noise(5000, FS, amplitude=1, f_lo=0.1, f_hi=10, rng=np.random.default_rng(7))
    c = white_noise(5000, FS, amplitude=1, f_lo=0.1, f_hi=10, rng=np.random.default_rng(8))
    assert np.array_equal(a, b) and not np.allclose(a, c)


@pytest.mark.parametrize("phases", ["random", "schroeder"])
def test_multisine_is_periodic_and_excites_only_its_lines(phases):
    n, f_lo, f_hi = 12000, 0.5, 15.0
    ms = multisine(n, FS, amplitude=0.2, f_lo=f_lo, f_hi=f_hi, phases=phases, rng=np.random.default_rng(3))
    p = ms.period
    assert n % p == 0 and FS / p <= f_lo  # whole periods; the grid resolves the low edge
    periods = ms.u.reshape(n // p, p)
    assert np.array_equal(periods, np.broadcast_to(periods[0], periods.shape))
    assert np.sqrt(np.mean(ms.u**2)) == pytest.approx(0.2, rel=1e-12)
    # DFT over all n samples: energy only at bins (n/p) * line, flat amplitude there.
    X = np.abs(np.fft.rfft(ms.u))
    on = (n // p) * ms.lines
    expected = np.arange(int(np.ceil(f_lo * p / FS)), int(np.floor(f_hi * p / FS)) + 1)
    assert np.array_equal(ms.lines, expected)
    off = np.setdiff1d(np.arange(X.size), on)
    assert X[off].max() < 1e-9 * X[on].min()
    assert X[on].max() == pytest.approx(X[on].min(), rel=1e-9)


def test_multisine_schroeder_has_lower_crest_factor_than_zero_phases():
    ms = multisine(4000, FS, amplitude=1.0, f_lo=0.05, f_hi=20.0, phases="schroeder")
    crest = np.abs(ms.u).max() / np.sqrt(np.mean(ms.u**2))
    # All-zero phases would put every cosine's peak at m = 0: crest factor sqrt(2 K).
    assert crest < 0.2 * np.sqrt(2 * ms.lines.size)


def test_multisine_rejects_partial_periods():
    with pytest.raises(AntidError, match="whole number of periods"):
        multisine(1000, FS, amplitude=1, f_lo=1, f_hi=10, period=300, rng=np.random.default_rng(0))


@pytest.mark.parametrize("method", ["linear", "logarithmic"])
def test_chirp_instantaneous_frequency_follows_the_sweep(method):
    n, f0, f1 = 40000, 0.5, 20.0
    u = chirp(n, FS, amplitude=0.7, f0=f0, f1=f1, method=method)
    assert np.abs(u).max() == pytest.approx(0.7, rel=1e-3)
    # Instantaneous frequency from the analytic signal's phase, away from the ends.
    phase = np.unwrap(np.angle(scipy.signal.hilbert(u)))
    f_inst = np.diff(phase) * FS / (2 * np.pi)
    t = (np.arange(n - 1) + 0.5) / FS
    T = (n - 1) / FS
    truth = f0 + (f1 - f0) * t / T if method == "linear" else f0 * (f1 / f0) ** (t / T)
    mid = slice(n // 10, n - n // 10)
    assert np.max(np.abs(f_inst[mid] - truth[mid]) / truth[mid]) < 0.02


def test_prbs_is_plus_minus_amplitude_with_mls_autocorrelation():
    k, nbits = 3, 9
    L = 2**nbits - 1
    u = prbs(4 * L * k, FS, amplitude=0.05, f_lo=1.0, f_hi=10.0, hold=k, nbits=nbits,
             rng=np.random.default_rng(2))
    assert set(np.unique(u)) == {-0.05, 0.05}
    bits = u[::k][:L] / 0.05
    assert np.array_equal(0.05 * np.repeat(bits, k), u[:L * k])  # held k samples
    # Periodic autocorrelation of an MLS: L at lag 0, -1 at every other lag.
    r = np.array([bits @ np.roll(bits, lag) for lag in range(L)])
    assert r[0] == L and np.all(r[1:] == -1)
    assert np.array_equal(u[:L * k], u[L * k:2 * L * k])  # periodic


def test_prbs_default_plan_resolves_the_band():
    k, nbits = prbs_plan(FS, 0.05, 20.0)
    assert 0.443 * FS / k >= 20.0  # f_hi below the held spectrum's -3 dB point
    assert (2**nbits - 1) * k / FS >= 1 / 0.05 > (2 ** (nbits - 1) - 1) * k / FS


@pytest.mark.parametrize("kind", ["white_noise", "chirp", "multisine", "prbs"])
def test_excitation_generate_kinds(kind):
    exc = Excitation(kind, amplitude=0.01, f_lo=0.1, f_hi=20.0)
    a = exc.generate(20000, FS, np.random.default_rng(5))
    b = exc.generate(20000, FS, np.random.default_rng(5))
    assert a.u.dtype == np.float64 and a.u.shape == (20000,) and np.array_equal(a.u, b.u)
    if a.period is not None:
        assert np.array_equal(a.u[a.period:2 * a.period], a.u[:a.period])
    assert (a.period is not None) == (kind in ("multisine", "prbs"))


@pytest.mark.parametrize("kwargs, match", [
    (dict(kind="step"), "unknown excitation"),
    (dict(kind="white_noise", f_lo=5.0, f_hi=2.0), "band"),
    (dict(kind="chirp", f_hi=150.0), "band"),
    (dict(kind="multisine", amplitude=-1.0), "amplitude"),
])
def test_excitation_bad_parameters_raise_antid_error(kwargs, match):
    with pytest.raises(AntidError, match=match):
        Excitation(**kwargs).generate(1000, FS, np.random.default_rng(0))
