"""antid.identification.refine: frequency-domain ML on the full-record DFT against a known system."""
import numpy as np
import pytest
from _identsys import DAMPING, MODES_HZ, make_system, simulate

from antid.errors import IdentificationError
from antid.identification.frf import estimate_frf, lpm_noise_var
from antid.identification.refine import line_data, refine_modal
from antid.lti import StateSpaceMatrices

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


def test_an_unpolished_selection_is_within_one_bic_unit_of_the_polished_one(lines):
    # polish=False (a structure to be refitted on other data) stops the selected model at the
    # selection's tolerance: the same structure, its cost above the polished one by at most
    # about one unit of the BIC's cost/σ₀ (σ₀ = cost/dof), and no more evaluations
    from antid.identification import refine
    s, data = lines
    start = (np.array(MODES_HZ) * [1.01, 0.99, 1.01, 0.99], np.array(DAMPING) * 1.5)
    counts, last = [], [None]
    solve = refine.ModalProblem.solve

    def counted(self, alpha, m):
        # an evaluation is a solve at a new point (the Jacobian at the last one reuses its solve)
        if last[0] != (m, alpha.tobytes()):
            counts[-1] += 1
            last[0] = (m, alpha.tobytes())
        return solve(self, alpha, m)
    fits = []
    for polish in (True, False):
        counts.append(0)
        last[0] = None
        refine.ModalProblem.solve = counted
        try:
            fits.append(refine_modal(data, 1 / FS, *start, [2 * np.pi * 8], polish=polish))
        finally:
            refine.ModalProblem.solve = solve
    polished, rough = fits
    _check(rough, s)
    assert len(rough.freq_hz) == len(polished.freq_hz) and len(rough.real_rates) == len(polished.real_rates)
    sigma0 = polished.cost / (2 * polished.n_lines - polished.n_params)
    assert 0 < rough.cost - polished.cost <= sigma0        # 0.40 σ₀ measured
    assert counts[1] < counts[0], counts


@pytest.mark.parametrize("start,parent_polished", [
    (([2.1, 2.88, 2.99, 3.87, 2.5], [0.02, 0.015, 0.02, 0.012, 0.3]), False),  # a spurious mode: removed from it
    ((np.array(MODES_HZ) * [1.01, 0.99, 1.01, 0.99], np.array(DAMPING) * 1.5), True),  # nothing to remove
])
def test_a_loosely_fitted_parent_selects_as_a_polished_one(lines, monkeypatch, start, parent_polished):
    # the start of the BIC's removals is fitted to START_UNITS units of the BIC, not one: a trial
    # must then beat it by twice its predicted gain left, else the parent is fitted again from the
    # start to one unit and the removals ranked again. The decisions are those of a parent fitted
    # to one unit (START_UNITS = 1)
    from antid.identification import refine
    s, data = lines
    fit = refine.fit_poles
    fits, calls = [], []

    def spy(prob, f0, z0, a0, *args, **kw):
        calls[-1].append((len(f0) + len(a0), kw.get("ftol")))
        return fit(prob, f0, z0, a0, *args, **kw)
    monkeypatch.setattr(refine, "fit_poles", spy)
    for units in (1.0, refine.START_UNITS):
        monkeypatch.setattr(refine, "START_UNITS", units)
        calls.append([])
        fits.append(refine_modal(data, 1 / FS, *start, [2 * np.pi * 6]))
    tight, loose = fits
    _check(loose, s)
    assert [h.split(" at ")[0] for h in loose.history] == [h.split(" at ")[0] for h in tight.history]
    assert len(loose.real_rates) == len(tight.real_rates)
    np.testing.assert_allclose(loose.freq_hz, tight.freq_hz, rtol=1e-4)
    np.testing.assert_allclose(loose.damping, tight.damping, rtol=1e-2)
    (n0, start_ftol), *rest = calls[1]
    assert start_ftol == pytest.approx(refine.START_UNITS * calls[0][0][1])
    # the parent refitted (same poles, the selection's tolerance) only where no trial beat it
    assert any(n == n0 and ftol == calls[0][0][1] for n, ftol in rest) == parent_polished, calls[1]


def test_too_few_lines():
    s = make_system(FS)
    u, y = simulate(s, 5, seed=1, wind=0)
    data = line_data([(u, y)], FS, (1.0, 2.0), lambda f: np.ones_like(f))
    with pytest.raises(IdentificationError, match="frequency lines"):
        refine_modal(data, 1 / FS, [1.5], [0.02])


def test_output_error_recovers_a_known_system_from_a_poor_start():
    # noise-free output of a scipy-built 4th-order system; start 5 % off in both pole pairs
    # and the gains: the simulation-error minimum is the truth
    from scipy import signal as ss

    from antid.identification.refine import output_error
    dt = 0.01
    p = [0.97 * np.exp(1j * 0.3), 0.9 * np.exp(1j * 1.1)]
    den = np.real(np.poly([p[0], np.conj(p[0]), p[1], np.conj(p[1])]))
    true = ss.tf2ss([0.2, -0.1, 0.05, 0.02], den)
    rng = np.random.default_rng(5)
    u = rng.standard_normal(800)
    y = ss.dlsim((*true, dt), u)[1][:, 0]
    q = [0.95 * np.exp(1j * 0.315), 0.92 * np.exp(1j * 1.05)]
    start = ss.tf2ss([0.21, -0.09, 0.05, 0.02], np.real(np.poly([q[0], np.conj(q[0]), q[1], np.conj(q[1])])))
    A, B, C, D = output_error(*start, [(u, y)], dt)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(np.roots(den)), atol=1e-6)
    ys = ss.dlsim((A, B, C, D, dt), u)[1][:, 0]
    assert np.linalg.norm(y - ys) < 1e-6 * np.linalg.norm(y)


@pytest.mark.parametrize("n", [400, 401])
def test_output_error_covariance_of_white_noise_is_sigma2_inverse_gram(monkeypatch, n):
    # a flat noise spectrum E|V(k)|² = N σ² makes the DFT-domain sandwich σ² (JᵀJ)⁻¹: the N⁻²
    # and the one-sided lines' weights (0 and N/2 once) of refine.output_error_fit's docstring
    from antid.identification import refine
    rng = np.random.default_rng(0)
    J = rng.standard_normal((n, 4))
    monkeypatch.setattr(refine, "lpm_noise_var", lambda U, Y, **kw: np.full(Y.shape, n * 0.3))
    a, th, cols = np.array([-0.05]), np.array([0.4]), np.array([0])
    sd = refine._oe_log_sd(J, [(np.zeros(n), np.zeros(n))], a, th, cols)
    cov = 0.3 * np.linalg.inv(J.T @ J)
    rho2 = a[0] ** 2 + th[0] ** 2
    g = np.array([[a[0] / rho2 / np.exp(a[0]), th[0] / rho2, 0, 0],
                  [(1 / a[0] - a[0] / rho2) / np.exp(a[0]), -th[0] / rho2, 0, 0]])
    np.testing.assert_allclose(sd[0], np.sqrt(np.diag(g @ cov @ g.T)), rtol=1e-10)


@pytest.mark.slow
def test_output_error_intervals_cover_under_coloured_noise():
    # one lightly damped pair, AR(1) output noise (pole 0.95: most of its power at low
    # frequencies, as wind's): over 40 seeds the stated σ of ln f and ln ζ is the spread of the
    # errors (a white-noise σ̂² (JᵀJ)⁻¹ gave 1.33 σ in ζ and 80 % coverage here)
    from scipy import signal as ss

    from antid.identification.refine import output_error_fit
    dt, pz = 0.05, 0.97 * np.exp(0.4j)
    true = ss.tf2ss([0.1, 0.05], np.real(np.poly([pz, np.conj(pz)])))
    s0 = np.log(pz) / dt
    f0, z0 = abs(s0) / (2 * np.pi), -s0.real / abs(s0)
    err = []
    for seed in range(40):
        rng = np.random.default_rng(seed)
        u = rng.standard_normal(3000)
        y = ss.dlsim((*true, dt), u)[1][:, 0] + 0.05 * ss.lfilter([1], [1, -0.95], rng.standard_normal(3000))
        fit = output_error_fit(*true, [(u - u.mean(), y - y.mean())], dt, intervals=True)
        sd = np.log(fit.ci_freq[0, 1] / fit.freq_hz[0]) / 1.96, np.log(fit.ci_damping[0, 1] / fit.damping[0]) / 1.96
        err.append((np.log(fit.freq_hz[0] / f0) / sd[0], np.log(fit.damping[0] / z0) / sd[1]))
    err = np.abs(np.array(err))
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    assert np.all((rms > 0.8) & (rms < 1.25)), rms
    assert np.all(np.mean(err < 1.96, axis=0) >= 0.85)


def _full_least_squares_cost(prob, f, z, a) -> float:
    """numpy's least squares on the whole design of ``prob``'s records: shared G columns times
    U, one block of transient columns per record (the weights pooled as ``prob.data``)."""
    from antid.identification.refine import modal_basis
    S, blocks, rhs = len(prob.data), [], []
    for k, d in enumerate(prob.data):
        Phi = modal_basis(d.z, f, z, a, 1 / FS) / d.sigma[:, None]
        M = np.zeros((len(d.z), Phi.shape[1] * (S + 1)), complex)
        M[:, :Phi.shape[1]] = Phi * d.U[:, None]
        M[:, Phi.shape[1] * (k + 1):Phi.shape[1] * (k + 2)] = Phi
        blocks.append(M)
        rhs.append(d.Y / d.sigma)
    M, b = np.vstack(blocks), np.concatenate(rhs)
    M, b = np.vstack([M.real, M.imag]), np.concatenate([b.real, b.imag])
    r = b - M @ np.linalg.lstsq(M, b, rcond=None)[0]
    return float(r @ r)


def test_projection_by_record_is_the_full_least_squares():
    # three records: the fit's residual equals numpy's least squares on the whole design
    from antid.identification.refine import ModalProblem
    s = make_system(FS)
    u, y = simulate(s, 90, seed=8)
    pieces = [(u[a:a + 5000], y[a:a + 5000]) for a in (0, 6000, 12000)]
    prob = ModalProblem(line_data(pieces, FS, BAND), 1 / FS)
    f, z, a = np.array([2.0, 3.0]), np.array([0.03, 0.02]), np.array([40.0])
    r = prob.residual(np.log(np.concatenate([f, z, a])), 2)
    np.testing.assert_allclose(r @ r, _full_least_squares_cost(prob, f, z, a), rtol=1e-9)


def test_normal_equations_and_qr_give_one_least_squares_and_one_jacobian(monkeypatch):
    # the projection by the normal equations (refined once) is the QR one: residual,
    # coefficients and Jacobian, on records of two lengths (a group of three and one alone);
    # a near-collinear design (two real poles 1e-7 apart) is past its conditioning limit and
    # is solved by QR, still numpy's least squares
    from antid.identification import refine
    s = make_system(FS)
    u, y = simulate(s, 120, seed=9)
    pieces = [(u[a:a + 5000], y[a:a + 5000]) for a in (0, 6000, 12000)] + [(u[17000:], y[17000:])]
    prob = refine.ModalProblem(line_data(pieces, FS, BAND), 1 / FS)
    f, z, a = np.array(MODES_HZ) * 1.01, np.array(DAMPING) * 1.2, np.array([40.0, 300.0])
    alpha, m = np.log(np.concatenate([f, z, a])), len(f)
    sol = prob.solve(alpha, m)
    r, th, proj = sol.residual, sol.theta, sol.projection
    J = prob.jac(alpha, m)
    assert proj.normal is not None
    monkeypatch.setattr(refine, "NORMAL_MAX_COND", 0.0)
    prob_qr = refine.ModalProblem(line_data(pieces, FS, BAND), 1 / FS)
    sol_qr = prob_qr.solve(alpha, m)
    r_qr, th_qr, proj_qr = sol_qr.residual, sol_qr.theta, sol_qr.projection
    assert proj_qr.normal is None
    # to 1e-13: 1e-14 measured; without the refinement step 7e-13 (r) and 2e-13 (θ)
    np.testing.assert_allclose(r, r_qr, rtol=0, atol=1e-13 * np.max(np.abs(r_qr)))
    np.testing.assert_allclose(th, th_qr, rtol=0, atol=1e-13 * np.max(np.abs(th_qr)))
    np.testing.assert_allclose(J, prob_qr.jac(alpha, m), rtol=0, atol=1e-8 * np.max(np.abs(J)))
    monkeypatch.undo()
    a2 = np.array([40.0, 40.0 * (1 + 1e-7)])
    sol2 = prob.solve(np.log(np.concatenate([f, z, a2])), m)
    r2, proj2 = sol2.residual, sol2.projection
    assert proj2.normal is None
    np.testing.assert_allclose(r2 @ r2, _full_least_squares_cost(prob, f, z, a2), rtol=1e-7)


def test_removal_costs_are_the_held_least_squares_of_each_removal(monkeypatch):
    # every pole's removal with the others held, from the projection's factors: the cost rise equals
    # that of solving the least squares without the pole, for records of two lengths (two groups)
    from antid.identification.refine import ModalProblem
    s = make_system(FS)
    u, y = simulate(s, 120, seed=9)
    pieces = [(u[a:a + 5000], y[a:a + 5000]) for a in (0, 6000, 12000)] + [(u[17000:], y[17000:])]
    prob = ModalProblem(line_data(pieces, FS, BAND), 1 / FS)
    f, z, a = np.array(MODES_HZ) * 1.01, np.array(DAMPING) * 1.2, np.array([40.0, 300.0])
    alpha, m = np.log(np.concatenate([f, z, a])), len(f)
    r = prob.residual(alpha, m)
    exact = []
    for k in range(m + len(a)):
        keep = np.delete(np.arange(len(alpha)), [k, m + k] if k < m else [m + k])
        rk = prob.residual(alpha[keep], m - (k < m))
        exact.append(rk @ rk - r @ r)
    rise = prob.removal_costs(alpha, m, range(m + len(a)))
    np.testing.assert_allclose(rise, exact, rtol=1e-6)
    assert min(exact) > 0
    # past its size limit the held covariances are not formed, and the ranking solves instead: same choice
    from antid.identification import refine
    sigma0 = float(r @ r) / (2 * prob.L)
    choice = refine.cheapest_removal(prob, alpha, m, sigma0, range(m + len(a)))
    monkeypatch.setattr(refine, "REMOVAL_MAX_RECORDS", 3)
    assert prob.removal_costs(alpha, m, range(m + len(a))) is None
    again = refine.cheapest_removal(prob, alpha, m, sigma0, range(m + len(a)))
    assert choice[0] == again[0] and choice[2] == again[2]
    np.testing.assert_array_equal(choice[1], again[1])


def test_jacobian_is_the_derivative_of_the_residual():
    # noise-free records at the true poles: the residual is ~0, where Kaufman's variable-
    # projection Jacobian is the exact one; three same-length records (one with 3x the σ: a
    # pooled group with unequal levels) and one of another length, against central differences
    from _identsys import LAG_HZ

    from antid.identification.refine import ModalProblem
    s = make_system(FS)
    u, y = simulate(s, 90, seed=8, noise_rad=0.0, wind=0.0)
    pieces = [(u[a:a + n], y[a:a + n]) for a, n in ((0, 5000), (6000, 5000), (12000, 5000), (17500, 4000))]
    data = line_data(pieces, FS, BAND, lambda f: np.full(len(f), 1e-12))
    data[1].sigma = 3 * data[1].sigma
    prob = ModalProblem(data, 1 / FS)
    alpha = np.log(np.concatenate([MODES_HZ, DAMPING, [2 * np.pi * LAG_HZ]]))
    r = prob.residual(alpha, 4)
    assert r @ r < 1e-6 * sum(np.sum(np.abs(d.Y / d.sigma) ** 2) for d in prob.data)
    J = prob.jac(alpha, 4)
    h = 1e-6
    fd = np.column_stack([(prob.residual(alpha + h * e, 4) - prob.residual(alpha - h * e, 4)) / (2 * h)
                          for e in np.eye(len(alpha))])
    np.testing.assert_allclose(J, fd, atol=1e-4 * np.max(np.abs(fd)))


def test_pooled_noise_keeps_each_record_level():
    # records with the same lines share one noise shape, scaled to each record's own level
    # (here white output noise, 3x as large in the second record); records with other lines
    # keep their own estimate
    from antid.identification.refine import ModalProblem
    rng = np.random.default_rng(3)
    u = rng.standard_normal(16000)
    pieces = [(u[a:a + n], k * 1e-3 * rng.standard_normal(n)) for k, a, n in ((1, 0, 5000), (3, 6000, 5000),
                                                                             (1, 12000, 4000))]
    raw = line_data(pieces, FS, BAND)
    pooled = ModalProblem(raw, 1 / FS).data
    ratio = pooled[1].sigma / pooled[0].sigma
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)                # proportional
    assert 2.5 < ratio[0] < 3.5                                             # 3 ± LPM scatter
    np.testing.assert_allclose(np.mean(pooled[1].sigma ** 2), np.mean(raw[1].sigma ** 2), rtol=1e-12)
    np.testing.assert_array_equal(pooled[2].sigma, raw[2].sigma)
    # the pooled shape is the better estimate of the flat truth, N σ² per line
    spread = [np.std(d.sigma ** 2) / np.mean(d.sigma ** 2) for d in (raw[0], pooled[0])]
    assert spread[1] < 0.8 * spread[0]


def test_wide_damping_intervals_stay_positive_and_cover_the_truth():
    # 60 s with 500x the encoder noise: two modes' ζ is known only to a factor of several, where
    # ζ ± 1.96 σ_ζ (the delta method) went below zero; intervals in ln ζ, the parameter fitted,
    # stay positive and still hold the truth there
    s = make_system(FS)
    u, y = simulate(s, 60, seed=4, noise_rad=1e-3)
    fit = refine_modal(line_data([(u, y)], FS, BAND), 1 / FS, MODES_HZ, DAMPING, [2 * np.pi * 8], select=False)
    lo, hi = fit.ci_damping.T
    wide = hi / fit.damping > np.exp(1.0)       # 1.96 σ_ln ζ > 1: the linear interval's lower end < 0
    assert np.sum(wide) >= 2 and np.all(lo > 0)
    truth = np.asarray(DAMPING)
    assert np.all(((lo <= truth) & (truth <= hi))[wide]), (fit.ci_damping, DAMPING)


def test_thin_lines_stride_bounded_by_count_and_spacing(lines):
    from antid.identification.refine import thin_lines
    _, data = lines                              # 300 s: 1/300 Hz apart
    L = sum(len(d.z) for d in data)
    few = thin_lines(data, 1000, 1.0)
    assert sum(len(d.z) for d in few) <= 1000 and np.allclose(few[0].f, data[0].f[::-(-L // 1000)])
    fine = thin_lines(data, 10, 0.01)            # the spacing wins: every 3rd line
    np.testing.assert_allclose(np.diff(fine[0].f), 3 / 300, rtol=1e-9)


def test_records_of_one_length_get_the_lines_and_noise_each_would_get_alone():
    s = make_system(200.0)
    u, y = simulate(s, 120, seed=4)
    # three blocks of one length (estimated together) and a longer record (alone)
    pieces = [(u[a:a + 4000], y[a:a + 4000]) for a in (0, 4000, 8000)] + [(u[12000:], y[12000:])]
    together = line_data(pieces, 200.0, (0.1, 20.0))
    for d, p in zip(together, pieces):
        alone, = line_data([p], 200.0, (0.1, 20.0))
        np.testing.assert_array_equal(d.U, alone.U)
        np.testing.assert_array_equal(d.f, alone.f)
        np.testing.assert_allclose(d.sigma, alone.sigma, rtol=1e-12)
        # the local polynomial estimate on the record's own spectrum, band widened by 5 lines
        # (not below line 1: the mean)
        U, Y = np.fft.rfft(p[0]), np.fft.rfft(p[1])
        k = np.flatnonzero(np.isin(np.fft.rfftfreq(len(p[0]), 1 / 200.0), d.f))
        a = max(k[0] - 5, 1)
        var = lpm_noise_var(U[a:k[-1] + 6], Y[a:k[-1] + 6], half_width=5)[k - a]
        np.testing.assert_allclose(d.sigma, np.sqrt(var), rtol=1e-12)


@pytest.mark.parametrize("m, p, records", [(1, 1, 1), (2, 2, 2), (1, 3, 1)])
def test_output_error_jacobian_is_the_finite_difference_one(m, p, records):
    # the analytic Jacobian of the output-error fit (poles, B, C, D, each record's x0) against
    # scipy's central differences: equal to their truncation error, which shrinks as h² (a 17x
    # larger step gives about 300x the discrepancy)
    import scipy.signal
    from scipy.optimize._numdiff import approx_derivative

    from antid.identification.refine import OutputErrorProblem
    from antid.lti import c2d
    rng = np.random.default_rng(2)
    dt = 0.01
    Ac = np.zeros((5, 5))
    for k, (w, z) in enumerate(zip(2 * np.pi * np.array([3.0, 7.0]), (0.02, 0.05))):
        Ac[2 * k:2 * k + 2, 2 * k:2 * k + 2] = [[0, 1], [-w ** 2, -2 * z * w]]
    Ac[4, 4] = -20.0
    A, B, C, D = c2d(Ac, rng.normal(size=(5, m)), rng.normal(size=(p, 5)), 0.1 * rng.normal(size=(p, m)), dt)
    pieces = []
    for s in range(records):
        u = rng.normal(size=(300 + 50 * s, m))
        y = scipy.signal.dlsim((A, B, C, D, dt), u)[1] + 0.01 * rng.normal(size=(len(u), p))
        pieces.append((u if m > 1 else u[:, 0], y if p > 1 else y[:, 0]))
    prob = OutputErrorProblem(A, B, C, D, pieces, dt)
    th = np.clip(prob.theta0 * (1 + 0.01 * rng.normal(size=prob.theta0.size)), prob.lo + 1e-9, prob.hi - 1e-9)
    J = prob.jacobian(th)
    assert J.shape == (len(prob.residual(th)), len(th))
    scale = np.max(np.abs(J), axis=0)
    err = [np.max(np.abs(J - approx_derivative(prob.residual, th, abs_step=h * np.maximum(1, np.abs(th)))),
                   axis=0) / scale
           for h in (6e-6, 1e-4)]
    assert np.max(err[0]) < 1e-6 and np.max(err[0][prob.na:]) < 1e-8
    assert np.max(err[1][:prob.na]) > 30 * np.max(err[0][:prob.na])
