"""antid.identification.frf against the exact response of known discrete systems (tests/_identsys.py)."""
import numpy as np
import pytest
from _identsys import make_system, simulate, zoh_filter

from antid.errors import IdentificationError
from antid.identification.frf import estimate_frf

FS = 200.0


@pytest.fixture(scope="module")
def system():
    return make_system(FS)


def test_h1_matches_exact_response_and_coherence(system):
    u, y = simulate(system, 300, wind=0.0, seed=1)
    frf = estimate_frf(u, y, FS)
    m = (frf.f > 0.1) & (frf.f < 15)
    err_db = 20 * np.log10(np.abs(frf.H[m] / system.response(frf.f[m])))
    assert np.median(np.abs(err_db)) < 0.3
    assert np.median(frf.coherence[m]) > 0.9
    # the excitation is a 20 Hz low-pass: band found from the input PSD
    assert frf.band[0] < 0.2 and 15 < frf.band[1] < 30
    assert frf.n_averages > 10


def test_noise_std_predicts_the_actual_error(system):
    u, y = simulate(system, 300, wind=1.0, noise_rad=2e-5, seed=2)
    frf = estimate_frf(u, y, FS)
    m = (frf.f > 0.5) & (frf.f < 15) & (frf.coherence > 0.3)
    z = np.abs(frf.H[m] - system.response(frf.f[m])) / frf.H_std[m]
    # |complex error| / std: Rayleigh-like with RMS 1 when H_std is right (per real part 1/sqrt 2)
    assert 0.5 < np.sqrt(np.mean(z ** 2)) < 2.0


def test_h2_and_hv_agree_with_h1_at_high_coherence(system):
    u, y = simulate(system, 120, wind=0.0, seed=3)
    h1, h2, hv = (estimate_frf(u, y, FS, method=m) for m in ("H1", "H2", "Hv"))
    m = (h1.f > 0.2) & (h1.f < 10) & (h1.coherence > 0.98)
    for other in (h2, hv):
        assert np.median(np.abs(20 * np.log10(np.abs(other.H[m] / h1.H[m])))) < 0.1


def test_segments_and_lists_average_their_spectra(system):
    u, y = simulate(system, 200, wind=0.0, seed=4)
    n = len(u) // 2
    a = estimate_frf([u[:n], u[n:]], [y[:n], y[n:]], FS, nperseg=2048)
    b = estimate_frf(u, y, FS, nperseg=2048, segments=[(0, n), (n, len(u))])
    np.testing.assert_allclose(a.H, b.H)
    assert a.n_averages == b.n_averages == 2 * (1 + (n - 1 - 2048) // 1024)


@pytest.mark.parametrize("nperseg", [1024, 999])
def test_spectra_are_scipys_welch_and_csd_averaged_over_records(system, nperseg):
    # the batched Welch against scipy's, record by record, weighted by its segment count
    from scipy import signal

    from antid.identification.frf import welch_spectra
    u, y = simulate(system, 60, wind=0.0, seed=5)
    pieces = [(u[:5000], y[:5000]), (u[5000:12000], y[5000:12000])]
    sp = welch_spectra(pieces, FS, nperseg, "hann", 0.5)
    f, Suu, Syy, Syu = sp.f, sp.Suu, sp.Syy, sp.Syu
    kw = dict(fs=FS, window="hann", nperseg=nperseg, noverlap=nperseg // 2 if nperseg % 2 == 0 else 500)
    ref, total = 0, 0
    for a, b in pieces:
        k = 1 + (len(a) - 1 - nperseg) // (nperseg - kw["noverlap"])
        spectra = (signal.welch(a[1:], **kw)[1], signal.welch(np.diff(b), **kw)[1],
                   signal.csd(a[1:], np.diff(b), **kw)[1])
        ref, total = ref + k * np.array(spectra), total + k
    assert sp.n_averages == total
    np.testing.assert_allclose(f, signal.welch(u[1:5000], **kw)[0])
    for mine, theirs in zip((Suu, Syy, Syu), ref / total):
        np.testing.assert_allclose(mine, theirs, rtol=1e-10, atol=1e-12 * np.max(np.abs(theirs)))


def test_poor_coherence_reported_where_the_input_has_a_notch(system):
    from scipy import signal
    u, y = simulate(system, 300, wind=0.0, noise_rad=1e-5, seed=5)
    sos = signal.butter(4, [7, 9], btype="bandstop", fs=FS, output="sos")
    u2 = signal.sosfiltfilt(sos, u)
    y2 = zoh_filter(system.num, system.den, FS, u2) + 1e-5 * np.random.default_rng(0).standard_normal(len(u2))
    frf = estimate_frf(u2, y2, FS)
    assert any(lo <= 8.0 <= hi for lo, hi in frf.poor_coherence)


def test_period_synchronous_multisine_has_no_leakage(system):
    u, y = simulate(system, 300, excitation="multisine", wind=0.0, noise_rad=0.0, seed=6)
    period = int(20 * FS)
    frf = estimate_frf(u, y, FS, period=period)
    assert frf.n_averages == len(u) // period - 1
    m = frf.f < 15
    err = np.abs(frf.H[m] / system.response(frf.f[m]) - 1)
    # no noise: what is left is the decay of the transient past the dropped first period
    assert np.median(err) < 1e-4 and np.max(err) < 3e-3
    welch = estimate_frf(u, y, FS)
    mw = (welch.f > frf.f[0]) & (welch.f < 15)
    assert np.median(np.abs(welch.H[mw] / system.response(welch.f[mw]) - 1)) > 10 * np.median(err)
    assert np.all(np.diff(frf.f) > 0) and frf.f[0] == pytest.approx(1 / 20)


@pytest.mark.parametrize("case", ["constant_input", "constant_output", "nan", "short"])
def test_bad_input_raises_one_line_error(case):
    rng = np.random.default_rng(0)
    u, y = rng.standard_normal(5000), np.cumsum(rng.standard_normal(5000))
    if case == "constant_input":
        u = np.ones(5000)
    elif case == "constant_output":
        y = np.zeros(5000)
    elif case == "nan":
        y[100] = np.nan
    else:
        u, y = u[:100], y[:100]
    with pytest.raises(IdentificationError) as exc:
        estimate_frf(u, y, FS, nperseg=256 if case != "short" else 512)
    assert "\n" not in str(exc.value)


def test_lpm_noise_variance_is_the_output_noise(system):
    # y = G u + white noise of known σ: E|V(k)|² = N σ² on every full-record DFT line, where
    # the signal is 10⁴ times the noise (the modes) as where it is below it (above 15 Hz)
    from antid.identification.frf import lpm_noise_var
    sigma = 3e-5
    u, y0 = simulate(system, 300, wind=0.0, noise_rad=0.0, seed=4)
    y = y0 + sigma * np.random.default_rng(9).standard_normal(len(y0))
    f = np.fft.rfftfreq(len(u), 1 / FS)
    var = lpm_noise_var(np.fft.rfft(u)[1:], np.fft.rfft(y)[1:])
    truth = len(u) * sigma ** 2
    for lo, hi in [(1.5, 4.5), (5, 15), (15, 19)]:
        m = (f[1:] >= lo) & (f[1:] <= hi)
        assert 0.85 < np.median(var[m]) / truth < 1.15, (lo, hi, np.median(var[m]) / truth)


@pytest.mark.parametrize("unexcited", [False, True])
def test_lpm_local_fits_equal_one_least_squares_per_line(unexcited):
    # the projected, stacked form (_local_residual_var) against numpy's lstsq of the joint local
    # model at every line, the end lines' shifted windows included; ``unexcited``: every other
    # line's U is ~1e-12 of the rest, as a multisine's unexcited lines, where normal equations fail
    from scipy.ndimage import median_filter

    from antid.identification.frf import lpm_noise_var
    rng = np.random.default_rng(3)
    n, R, d = 400, 5, 2
    k = np.arange(n)
    U = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    if unexcited:
        U[1::2] *= 1e-12
    G = 1 / (1 - 0.95 * np.exp(-2j * np.pi * (k - 120) / 300))
    Y = G * U + 0.1 * np.exp(-k / 50) + 0.01 * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    ref = np.empty(n)
    for line in k:
        idx = np.arange(min(max(line - R, 0), n - 2 * R - 1), min(max(line - R, 0), n - 2 * R - 1) + 2 * R + 1)
        P = ((idx - line) / R)[:, None] ** np.arange(d + 1)
        A = np.hstack([P * U[idx][:, None], P.astype(complex)])
        x = np.linalg.lstsq(A, Y[idx], rcond=None)[0]
        ref[line] = np.sum(np.abs(Y[idx] - A @ x) ** 2) / (2 * R + 1 - 2 * (d + 1))
    np.testing.assert_allclose(lpm_noise_var(U, Y, half_width=R, degree=d, smooth=1), ref, rtol=1e-6)
    np.testing.assert_allclose(lpm_noise_var(U, Y), median_filter(ref, size=31, mode="nearest"), rtol=1e-6)


def test_lpm_windows_with_dependent_input_columns_count_the_columns_kept():
    # a multisine's unexcited lines: U exactly zero but on every 7th line, so a window's input
    # columns have rank 1 or 2, not 3. The estimate is the least-squares residual on the columns
    # that are there (numpy's lstsq, its numerical rank) over the degrees of freedom left,
    # w − (d + 1) − rank: unbiased, which the median over many windows shows against the truth
    from antid.identification.frf import lpm_noise_var
    rng = np.random.default_rng(5)
    n, R, d, sigma = 4000, 5, 2, 0.01
    k = np.arange(n)
    U = np.zeros(n, complex)
    U[::7] = rng.standard_normal(len(U[::7])) + 1j * rng.standard_normal(len(U[::7]))
    G = 1 / (1 - 0.95 * np.exp(-2j * np.pi * (k - 120) / 300))
    V = sigma * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    Y = G * U + 0.1 * np.exp(-k / 50) + V
    ref, dof = np.empty(n), np.empty(n)
    for line in k:
        a = min(max(line - R, 0), n - 2 * R - 1)
        idx = np.arange(a, a + 2 * R + 1)
        P = ((idx - line) / R)[:, None] ** np.arange(d + 1)
        A = np.hstack([P * U[idx][:, None], P.astype(complex)])
        x = np.linalg.lstsq(A, Y[idx], rcond=None)[0]
        dof[line] = 2 * R + 1 - np.linalg.matrix_rank(A)
        ref[line] = np.sum(np.abs(Y[idx] - A @ x) ** 2) / dof[line]
    assert set(np.unique(dof)) == {6.0, 7.0}       # ranks 1 and 2 of the input columns
    var = lpm_noise_var(U, Y, half_width=R, degree=d, smooth=1)
    np.testing.assert_allclose(var, ref, rtol=1e-6)
    truth = 2 * sigma ** 2
    assert 0.95 < np.mean(var) / truth < 1.05, np.mean(var) / truth
