"""antid.identification.subspace on a known system: modes, the exact integrator, order selection, errors."""
import numpy as np
import pytest
from _identsys import DAMPING, MODES_HZ, make_system, simulate
from scipy import signal

from antid.errors import IdentificationError
from antid.identification import subspace
from antid.identification.subspace import augment_integrator, decimation_factor, po_moesp, prepare
from antid.lti import StateSpaceMatrices

FS = 200.0


@pytest.fixture(scope="module")
def data():
    s = make_system(FS)
    return s, simulate(s, 300, seed=11)


def test_stable_modes_found_and_close_pair_resolved(data):
    s, (u, y) = data
    r = po_moesp([(u, y)], FS, f_top=6.0, block_rows=40)
    assert r.decimation == decimation_factor(FS, 6.0) == 6
    modes = r.stabilisation.stable_modes()
    for f0, z0 in zip(MODES_HZ, DAMPING):
        f, z = min(modes, key=lambda m: abs(m[0] - f0))
        assert abs(f - f0) < 0.01 * f0
        assert abs(z - z0) < 0.3 * z0
    # the model keeps the pole at z = 1 exactly
    assert np.min(np.abs(np.linalg.eigvals(r.A) - 1)) < 1e-12
    # and its response is the system's in the band it was identified in
    f = np.linspace(0.3, 2.0, 50)
    H = StateSpaceMatrices(r.A, r.B, r.C, r.D).frequency_response(f, r.dt)
    assert np.median(np.abs(20 * np.log10(np.abs(H / s.response(f))))) < 1.0


def test_augment_integrator_is_exact():
    rng = np.random.default_rng(0)
    A = np.diag([0.9, 0.5])
    B, C, D = rng.standard_normal((2, 1)), rng.standard_normal((1, 2)), np.array([[0.3]])
    Aa, Ba, Ca, Da = augment_integrator(A, B, C, D)
    z = np.exp(2j * np.pi * np.linspace(0.01, 0.4, 20))
    Gd = StateSpaceMatrices(A, B, C, D).frequency_response(np.linspace(0.01, 0.4, 20), 1.0)
    Ga = StateSpaceMatrices(Aa, Ba, Ca, Da).frequency_response(np.linspace(0.01, 0.4, 20), 1.0)
    np.testing.assert_allclose(Ga, Gd * z / (z - 1), rtol=1e-10)


def test_forced_order_and_too_short_data(data):
    _, (u, y) = data
    r = po_moesp([(u, y)], FS, f_top=6.0, order=8, n_max=12, block_rows=20)
    assert r.order == 8 and r.A.shape == (9, 9)
    with pytest.raises(IdentificationError, match="too few samples"):
        po_moesp([(u[:500], y[:500])], FS, f_top=6.0, n_max=30)


def test_integrator_left_in_the_data_gives_a_finite_model():
    # u -> y with a double integrator identified with integrators=0 and 1: the shift-invariance
    # estimate has poles on/outside |z| = 1 (a Jordan block), which used to make the B, D
    # simulation overflow ("SVD did not converge in Linear Least Squares")
    import control
    w = 2 * np.pi * 3.0
    d = control.c2d(control.ss(control.tf([w**2], [1, 0.1 * w, w**2]) * control.tf([1], [1, 0, 0])), 1 / FS)
    rng = np.random.default_rng(4)
    u = rng.standard_normal(12000)
    y = signal.dlsim((d.A, d.B, d.C, d.D, 1 / FS), u)[1][:, 0]
    for k in (0, 1, 2):
        r = po_moesp([(u, y)], FS, f_top=6.0, order=4, n_max=6, integrators=k, block_rows=12)
        assert np.all(np.isfinite(r.B)) and np.all(np.isfinite(r.D)), k
        assert r.A.shape == (4 + k, 4 + k) and r.integrators == k
    assert np.sort(np.abs(np.linalg.eigvals(r.A)))[-2:] == pytest.approx(1.0, abs=1e-9)


def test_unstable_shift_invariance_estimate_is_stabilised(tmp_path):
    # the service tests' 3.3 Hz loop (240 s, seed 2) at a low rung and a high order: the
    # shift-invariance A has poles up to |z| ≈ 1.2, whose simulation in the B, D least squares
    # overflowed (LinAlgError "SVD did not converge in Linear Least Squares")
    from _service_server import make_log

    from antid.identification.subspace import reflect_unstable_poles
    from fieldlogs import read_signals
    rec = read_signals(make_log(tmp_path / "l.mcap", mode_hz=3.3, seed=2, duration_s=240),
                       ["/az/rate_cmd", "/az/encoder"])
    u, y = rec.signals["/az/rate_cmd"], rec.signals["/az/encoder"]
    r = po_moesp([(u, y)], rec.rate_hz, f_top=3.2, order=20, n_max=20, block_rows=40)
    assert np.min(r.stabilisation.damping[-1]) < 0          # the raw estimate is unstable
    assert np.all(np.isfinite(r.B)) and np.all(np.isfinite(r.D))
    lam = np.abs(np.linalg.eigvals(r.A))
    assert np.sum(lam > 1 - 1e-9) == 1 and np.sort(lam)[-2] < 1   # the integrator, the rest stable
    # a near-Jordan block (repeated pole past |z| = 1): the reflection would not be A; the
    # guaranteed-stable fallback is used instead
    assert reflect_unstable_poles(np.array([[1.001, 1.0], [1e-14, 1.001]])) is None


def _hankel_t(pieces, i):
    """Hᵀ from its definition: one row [u_f, u_p, y_p, y_f] per window of 2i samples of each record."""
    rows = [np.hstack([u[k + i:k + 2 * i], u[k:k + i], y[k:k + i], y[k + i:k + 2 * i]])
            for u, y in pieces if len(u) >= 6 * i for k in range(len(u) - 2 * i + 1)]
    return np.array(rows)


def test_gram_cholesky_r_is_the_qr_r_of_the_hankel_matrix_with_its_ridge_rows(data):
    s, (u, y) = data
    i = 16
    for q in (12, 1):
        pieces = prepare([(u, y)], q, 1)
        Ht = _hankel_t(pieces, i)
        D = np.sqrt(np.sum(Ht ** 2, axis=0))
        R = subspace.hankel_r_factor(pieces, i)
        # Householder QR of [Hᵀ; √δ D]: the matrix whose exact factor the ridge is
        R_qr = np.linalg.qr(np.vstack([Ht, np.diag(subspace.RIDGE_RCOND * D)]), mode="r")
        R, R_qr = R * np.sign(np.diag(R))[:, None], R_qr * np.sign(np.diag(R_qr))[:, None]
        d = np.abs(np.diag(np.linalg.qr(Ht, mode="r")))
        if q == 12:
            # decimated, H is well conditioned: the Gram's rounding is negligible, and the ridge
            # changes nothing the QR of H itself would give
            assert d.min() / d.max() > 1e-3
            assert np.allclose(R, R_qr, rtol=0, atol=1e-12 * np.abs(R_qr).max())
            R_h = np.linalg.qr(Ht, mode="r")
            assert np.allclose(R, R_h * np.sign(np.diag(R_h))[:, None], rtol=0, atol=1e-7 * np.abs(R_h).max())
        else:
            # at 200 Hz the band-limited input leaves directions at rounding level, where the
            # plain Gram Cholesky fails or amplifies its rounding ε σ_max²/σ into the later rows:
            # the ridge bounds every pivot, |R_kk| ≥ √δ D_k, so that error stays ≤ ε/δ ≈ 2e-6
            assert d.min() / d.max() < 1e-6
            assert np.all(np.abs(np.diag(R)) >= 0.999 * subspace.RIDGE_RCOND * D)
            assert np.allclose(R, R_qr, rtol=0, atol=1e-6 * np.abs(R_qr).max())


def test_a_remainder_shorter_than_the_filter_edges_is_dropped(data):
    # po_moesp's sample budget (first_samples) can leave a split's last block a short remainder;
    # decimated, it loses its 2 × 30 edge samples to nothing. It used to reach the B, D least
    # squares as an empty record and fail there (a 120 s chirp test, interleaved split).
    s, (u, y) = data
    pieces = [(u[:3000], y[:3000]), (u[3000:6000], y[3000:6000])]
    q = decimation_factor(FS, 6.0)
    cut = subspace.first_samples(pieces, 510 * q)
    assert len(cut) == 2 and len(cut[1][0]) == 60
    assert len(prepare(cut, q, 1)) == 1
    r = po_moesp(pieces, FS, f_top=6.0, max_samples=510)
    assert np.all(np.isfinite(r.B)) and np.all(np.isfinite(r.D))


def test_decimation_is_scipy_decimate():
    # the cached filter and u, y in one call: scipy.signal.decimate(ftype="fir", zero_phase=True)
    # stage by stage (12 = 6 × 2, 7 stays one stage)
    x = np.random.default_rng(2).standard_normal((2, 5000))
    for q in (2, 7, 12):
        ref = x
        for step in ((6, 2) if q == 12 else (q,)):
            ref = signal.decimate(ref, step, ftype="fir", zero_phase=True)
        np.testing.assert_allclose(subspace.decimate(x, q), ref, rtol=0, atol=1e-12)


def test_b_d_with_per_record_initial_states_equal_the_joint_least_squares():
    # estimate_bd projects each record's x0 columns out (Frisch–Waugh–Lovell); the joint least squares
    # [Φ_s, u_s, C A^k in record s's own columns] solved whole must give the same B, D, and
    # (noise 1e-3) close to the true ones
    from antid.lti import simulate_discrete
    rng = np.random.default_rng(5)
    blocks = [r * np.array([[np.cos(w), np.sin(w)], [-np.sin(w), np.cos(w)]])
              for r, w in ((0.97, 0.3), (0.95, 0.8), (0.9, 1.5))]
    V = rng.standard_normal((6, 6))
    A = V @ np.block([[blocks[0], np.zeros((2, 4))], [np.zeros((2, 2)), blocks[1], np.zeros((2, 2))],
                      [np.zeros((2, 4)), blocks[2]]]) @ np.linalg.inv(V)
    B, C, D = rng.standard_normal((6, 1)), rng.standard_normal((1, 6)), np.array([[0.3]])
    n = A.shape[0]
    pieces = []
    for N in (900, 1300, 700):
        u, x0 = rng.standard_normal(N), rng.standard_normal(n)
        y = simulate_discrete(A, B, C, D, u[:, None], x0)[:, 0] + 1e-3 * rng.standard_normal(N)
        pieces.append((u, y))
    rows, rhs = [], []
    for s, (u, y) in enumerate(pieces):
        Phi = simulate_discrete(A.T, C.reshape(n, 1), np.eye(n), np.zeros((n, 1)), u[:, None])
        Psi = np.zeros((len(u), n))     # C A^k, cut where estimate_bd cuts it (20 n + 200 samples)
        Psi[:20 * n + 200] = [C.ravel() @ np.linalg.matrix_power(A, k) for k in range(20 * n + 200)]
        init = np.zeros((len(u), n * len(pieces)))
        init[:, s * n:(s + 1) * n] = Psi
        rows.append(np.hstack([Phi, u[:, None], init]))
        rhs.append(y)
    theta = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    Bh, Dh = subspace.estimate_bd(pieces, A, C)
    np.testing.assert_allclose(Bh[:, 0], theta[:n], rtol=1e-6, atol=1e-9 * np.abs(theta[:n]).max())
    np.testing.assert_allclose(Dh[0, 0], theta[n], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(Bh[:, 0], B[:, 0], rtol=0.05, atol=0.05 * np.abs(B).max())


def test_excited_samples_take_a_chirp_where_it_sweeps_the_band():
    # a capped subspace rung gets the stretch where the input excites the band it owns: for a
    # linear sweep the samples whose instantaneous frequency is in the band, grown to sweep all
    # of it (at most EXCITED_MAX × the cap); for stationary input (no stretch twice as rich) the
    # first samples, as before
    from scipy.signal import chirp

    from antid.identification.subspace import EXCITED_MAX, excited_samples, first_samples
    fs, T, f0, f1 = 200.0, 300.0, 0.05, 20.0
    t = np.arange(int(T * fs)) / fs
    u = chirp(t, f0=f0, t1=t[-1], f1=f1)
    y = np.cumsum(u)
    band, n = (10.0, 15.6), 5000
    f_inst = f0 + (f1 - f0) * t / t[-1]
    for pieces, sweep in (([(u, y)], 0.95), ([(u[a:a + 6000], y[a:a + 6000]) for a in range(0, len(u), 6000)], 0.6)):
        out = excited_samples(pieces, n, fs, band)
        assert n - 80 < sum(len(a) for a, _ in out) <= EXCITED_MAX * n
        covered = 0.0
        for a, b in out:
            k = np.flatnonzero(u == a[0])[0]         # where the stretch starts in the record
            np.testing.assert_array_equal(b, y[k:k + len(a)])
            lo, hi = f_inst[k], f_inst[k + len(a) - 1]
            # within half the blocks' DFT resolution (4 periods of 10 Hz: 2.5 Hz) of the band
            assert band[0] - 1.25 <= lo and hi <= band[1] + 1.25, (lo, hi)
            covered += hi - lo
        assert covered >= sweep * (band[1] - band[0]), covered
    w = np.random.default_rng(1).standard_normal(len(u))
    first = first_samples([(w, y)], n)
    out = excited_samples([(w, y)], n, fs, band)
    assert len(out) == 1 and np.array_equal(out[0][0], first[0][0])
