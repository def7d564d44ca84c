"""Kalman fast path against filterpy, and the ALS noise covariances against known noise."""
from __future__ import annotations

from pathlib import Path

import control
import numpy as np
import pytest

from antid.errors import AntidError
from antid.lti import StateSpaceMatrices, simulate_discrete
from antid.validation.kalman import (
    SteadyStateKalman,
    estimate_initial_state,
    estimate_noise,
    filter_filterpy,
    free_response,
    kalman_from_data,
)

DT = 0.005


def _plant(f_hz=2.0, zeta=0.02) -> StateSpaceMatrices:
    """Rate command -> angle: integrator times one lightly damped mode, ZOH at 200 Hz."""
    s = control.tf("s")
    w = 2 * np.pi * f_hz
    d = control.c2d(control.ss(w ** 2 / (s * (s ** 2 + 2 * zeta * w * s + w ** 2))), DT)
    return StateSpaceMatrices(d.A, d.B, d.C, d.D)


def _data(ss, n, q, r, seed=0, x0=None):
    """y = model(u + w) + v with w ~ N(0, q), v ~ N(0, r): the estimator's own noise model."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    w = np.sqrt(q) * rng.standard_normal(n)
    y = simulate_discrete(ss.A, ss.B, ss.C, ss.D, (u + w)[:, None], x0)[:, 0] + np.sqrt(r) * rng.standard_normal(n)
    return u, y


def test_fast_filter_matches_filterpy_from_steady_state():
    ss = _plant()
    u, y = _data(ss, 3000, q=0.05, r=1e-6)
    kf = SteadyStateKalman.design(ss, 0.05 * ss.B @ ss.B.T, np.array([[1e-6]]))
    fast = kf.filter(u, y)
    ref, K = filter_filterpy(kf, u, y)
    assert np.allclose(K, kf.K, rtol=1e-10, atol=0)
    for a, b in ((fast.innovations, ref.innovations), (fast.states, ref.states)):
        assert np.max(np.abs(a - b)) <= 1e-8 * np.max(np.abs(b))


def test_fast_filter_matches_filterpy_after_gain_convergence():
    ss = _plant()
    u, y = _data(ss, 4000, q=1.0, r=1e-6, seed=1)
    kf = SteadyStateKalman.design(ss, ss.B @ ss.B.T, np.array([[1e-6]]))
    # filterpy starts from a large, wrong covariance and zero state; its gain converges to kf.K
    ref, K = filter_filterpy(kf, u, y, P0=1e3 * np.eye(3))
    assert np.allclose(K, kf.K, rtol=1e-9, atol=0)
    fast = kf.filter(u, y)
    # the start-up difference decays with the filter's poles; compare the second half
    half = slice(2000, None)
    for a, b in ((fast.innovations, ref.innovations), (fast.states, ref.states)):
        assert np.max(np.abs(a[half] - b[half])) <= 1e-8 * np.max(np.abs(b[half]))


def test_feedthrough_is_handled_like_filterpy_on_y_minus_Du():
    ss = _plant()
    ss = StateSpaceMatrices(ss.A, ss.B, ss.C, [[0.3]])
    u, y = _data(ss, 1000, q=0.05, r=1e-4, seed=2)
    kf = SteadyStateKalman.design(ss, 0.05 * ss.B @ ss.B.T, np.array([[1e-4]]))
    fast, (ref, _) = kf.filter(u, y), filter_filterpy(kf, u, y)
    assert np.max(np.abs(fast.innovations - ref.innovations)) <= 1e-8 * np.max(np.abs(ref.innovations))


def test_als_recovers_known_noise_covariances():
    ss = _plant()
    q, r = 0.04, 1e-6
    u, y = _data(ss, 20000, q, r, seed=3)
    noise = estimate_noise(ss, u, y)
    assert noise.Q_w[0, 0] == pytest.approx(q, rel=0.15)
    assert noise.R[0, 0] == pytest.approx(r, rel=0.15)
    assert np.allclose(noise.Q, noise.Q_w[0, 0] * ss.B @ ss.B.T)


def test_output_error_data_give_tiny_process_noise_and_consistent_nis():
    ss = _plant()
    u, y = _data(ss, 20000, q=0.0, r=1e-6, seed=4, x0=np.array([0.3, 0.1, -0.2]))
    kf, noise = kalman_from_data(ss, u[:14000], y[:14000])
    assert noise.R[0, 0] == pytest.approx(1e-6, rel=0.05)
    assert noise.Q_w[0, 0] < 1e-3 * 0.04      # far below any real disturbance
    res = kf.filter(u[14000:], y[14000:], x0="estimate")
    assert res.nis.mean() == pytest.approx(1.0, abs=0.05)   # χ²₁ per sample


def test_initial_state_estimate_recovers_the_true_state():
    ss = _plant()
    x0 = np.array([0.3, -0.1, 0.2])
    rng = np.random.default_rng(5)
    u = rng.standard_normal(500)
    y = simulate_discrete(ss.A, ss.B, ss.C, ss.D, u[:, None], x0)[:, 0]
    assert np.allclose(estimate_initial_state(ss.A, ss.B, ss.C, ss.D, u, y), x0, rtol=1e-6, atol=1e-9)


def _direct(F, G, H, u, x0=None):
    """The recursion stepped one sample at a time: the reference for the lifted runner."""
    x = np.zeros(F.shape[0]) if x0 is None else x0.copy()
    out = []
    for uk in u:
        out.append(H @ x)
        x = F @ x + G @ np.atleast_1d(uk)
    return np.array(out)


def test_free_response_is_h_times_powers_of_f():
    ss = _plant()
    H = np.vstack([ss.C, 2 * ss.C])
    obs = free_response(ss.A, H, 300)
    for k in (0, 1, 63, 64, 65, 299):
        assert np.allclose(obs[k], H @ np.linalg.matrix_power(ss.A, k), rtol=1e-10, atol=1e-13)


def test_non_normal_predictor_is_stepped_exactly():
    # The Kalman predictor A - KC of the two-mass bench's companion-form model (entries 1e8,
    # spectral radius 0.99999): its computed square already has spectral radius 2.4, so
    # lifting the recursion over chunks diverged (inf) where the direct recursion does not.
    # Its trajectories are so sensitive that two direct recursions differing only in BLAS
    # summation order differ by 5e-5: that is the accuracy to ask for.
    d = np.load(Path(__file__).with_name("nonnormal_predictor.npz"))
    F, H = d["F"], d["H"]
    rng = np.random.default_rng(0)
    G, u = rng.standard_normal((F.shape[0], 1)), rng.standard_normal(5000)
    ref = _direct(F, G, H, u)
    y = simulate_discrete(F, G, H, np.zeros((1, 1)), u)
    assert np.max(np.abs(y - ref)) < 1e-3 * np.max(np.abs(ref))
    obs = free_response(F, H, 2000)
    ref = _direct(F.T, np.zeros((F.shape[0], 1)), np.eye(F.shape[0]), np.zeros(2000), H[0])
    assert np.max(np.abs(obs[:, 0, :] - ref)) < 1e-3 * np.max(np.abs(ref))


def test_too_short_data_is_a_user_error():
    ss = _plant()
    with pytest.raises(AntidError, match="too few samples"):
        estimate_noise(ss, np.ones(30), np.ones(30))


def test_initial_conditions_with_offsets_recover_state_and_offsets_of_a_double_integrator():
    # x0, a constant input offset d and an output offset c are one linear least squares:
    # on a double integrator d makes a t² drift that x0 alone cannot follow
    from antid.validation.kalman import estimate_initial_conditions

    dt = 1e-3
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[dt ** 2 / 2], [dt]])
    C, D = np.array([[1.0, 0.0]]), np.zeros((1, 1))
    rng = np.random.default_rng(6)
    u = rng.standard_normal(3000)
    x0, d, c = np.array([0.4, -2.0]), 0.7, 0.0     # c and x0[0] are not separable here: c = 0
    y = simulate_discrete(A, B, C, D, u[:, None] + d, x0)[:, 0] + c
    ic = estimate_initial_conditions(A, B, C, D, u, y, offsets=True)
    assert ic.input_offset[0] == pytest.approx(d, rel=1e-6)
    fitted = simulate_discrete(A, B, C, D, u[:, None] + ic.input_offset, ic.x0)[:, 0] + ic.output_offset[0]
    assert np.max(np.abs(fitted - y)) < 1e-8 * np.max(np.abs(y))
    assert ic.x0[1] == pytest.approx(x0[1], rel=1e-6)
    assert ic.x0[0] + ic.output_offset[0] == pytest.approx(x0[0], rel=1e-6)
    # without offsets the drift is left in the residual
    x0_only = estimate_initial_state(A, B, C, D, u, y)
    assert np.max(np.abs(simulate_discrete(A, B, C, D, u[:, None], x0_only)[:, 0] - y)) > 0.01


def test_initial_conditions_are_numpys_least_squares_and_share_one_design_per_length():
    # the cached SVD solve is numpy's minimum-norm lstsq on the design [O, S, 1]; equal-length
    # records of one system reuse its factorisation (a hit), another system or length gets its
    # own (a miss)
    from antid.validation import kalman
    ss = _plant()
    rng = np.random.default_rng(7)

    def estimate(A, u, y):
        before = kalman.initial_conditions_cache_info()
        ic = kalman.estimate_initial_conditions(A, ss.B, ss.C, ss.D, u, y, offsets=True)
        after = kalman.initial_conditions_cache_info()
        return ic, (after.hits - before.hits, after.misses - before.misses)

    for k in range(3):
        u, y = rng.standard_normal(800), rng.standard_normal(800)
        ic, lookups = estimate(ss.A, u, y)
        N, n = len(u), ss.A.shape[0]
        X = np.hstack([kalman.free_response(ss.A, ss.C, N).reshape(-1, n),
                       simulate_discrete(ss.A, ss.B, ss.C, ss.D, np.ones((N, 1))), np.ones((N, 1))])
        resid = y - simulate_discrete(ss.A, ss.B, ss.C, ss.D, u[:, None])[:, 0]
        sc = np.linalg.norm(X, axis=0)
        ref = np.linalg.lstsq(X / sc, resid, rcond=None)[0] / sc
        np.testing.assert_allclose(np.concatenate([ic.x0, ic.input_offset, ic.output_offset]), ref,
                                   rtol=1e-9, atol=1e-12 * np.max(np.abs(ref)))
        assert sum(lookups) == 1 and (k == 0 or lookups == (1, 0)), (k, lookups)
    assert estimate(ss.A, u[:700], y[:700])[1] == (0, 1)
    assert estimate(0.5 * ss.A, u, y)[1] == (0, 1)


def test_lifted_runner_with_no_states_is_the_feedthrough():
    u = np.arange(200.0)
    y = simulate_discrete(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.full((1, 1), 2.0), u)
    assert np.array_equal(y[:, 0], 2 * u)


def test_a_batch_of_equal_length_records_is_filtered_and_fitted_as_each_alone():
    # the blocks of a split go through the filter and the initial-condition fit as one
    # (records, samples, 1) array: the same numbers as one record at a time
    from antid.validation import kalman
    ss = _plant()
    records = [_data(ss, 1500, q=1e-4, r=1e-8, seed=s, x0=[0.3 * s, 0.0, 0.1]) for s in range(3)]
    u3 = np.array([u for u, _ in records])[:, :, None]
    y3 = np.array([y for _, y in records])[:, :, None]
    kf = SteadyStateKalman.design(ss, 1e-4 * ss.B @ ss.B.T, np.array([[1e-8]]))
    batch = kf.filter(u3, y3, x0="estimate")
    ic = kalman.estimate_initial_conditions(ss.A, ss.B, ss.C, ss.D, u3, y3, offsets=True)
    assert batch.innovations.shape == (3, 1500, 1) and batch.nis.shape == (3, 1500)
    assert ic.x0.shape == (3, 3) and ic.input_offset.shape == ic.output_offset.shape == (3, 1)
    for k, (u, y) in enumerate(records):
        alone = kf.filter(u, y, x0="estimate")
        np.testing.assert_allclose(batch.innovations[k], alone.innovations, rtol=0,
                                   atol=1e-9 * np.max(np.abs(alone.innovations)))
        np.testing.assert_allclose(batch.states[k], alone.states, rtol=0, atol=1e-9 * np.max(np.abs(alone.states)))
        one = kalman.estimate_initial_conditions(ss.A, ss.B, ss.C, ss.D, u, y, offsets=True)
        got = np.concatenate([ic.x0[k], ic.input_offset[k], ic.output_offset[k]])
        want = np.concatenate([one.x0, one.input_offset, one.output_offset])
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * np.max(np.abs(want)))
    with pytest.raises(AntidError, match="batch"):
        kf.filter(u3, y3[0])


def test_noise_estimate_of_records_filtered_by_length_is_that_of_records_filtered_one_by_one(monkeypatch):
    # estimate_noise filters the records of each length together (records.map_by_length): two
    # lengths here; the covariances equal those of filtering every record alone
    from antid.validation import kalman
    ss = _plant()
    us, ys = zip(*[_data(ss, n, q=1e-4, r=1e-8, seed=s) for s, n in enumerate((2000, 2000, 2000, 1700))])
    grouped = kalman.estimate_noise(ss, list(us), list(ys))
    from antid import records
    monkeypatch.setattr(records, "by_length", lambda lengths: [[i] for i, _ in enumerate(lengths)])
    alone = kalman.estimate_noise(ss, list(us), list(ys))
    np.testing.assert_allclose(np.diag(grouped.Q_w), np.diag(alone.Q_w), rtol=1e-6)
    np.testing.assert_allclose(np.diag(grouped.R), np.diag(alone.R), rtol=1e-6)


def test_a_long_record_gets_the_same_fit_from_blocks_of_normal_equations(monkeypatch):
    # above IC_DIRECT_MAX_ENTRIES the design is not factorised whole (N p (n + m + p) entries:
    # gigabytes for an hour at 1 kHz) but summed block by block; the fitted output is the
    # direct one's, the double integrator's inseparable c and x0[0] included
    from antid.validation import kalman

    dt = 1e-3
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[dt ** 2 / 2], [dt]])
    C, D = np.array([[1.0, 0.0]]), np.zeros((1, 1))
    rng = np.random.default_rng(8)
    u = rng.standard_normal(23_000)
    y = simulate_discrete(A, B, C, D, u[:, None] + 0.3, np.array([0.2, -1.0]))[:, 0]
    y += 1e-6 * rng.standard_normal(len(u))

    def fitted():
        ic = kalman.estimate_initial_conditions(A, B, C, D, u, y, offsets=True, max_samples=len(u))
        return simulate_discrete(A, B, C, D, u[:, None] + ic.input_offset, ic.x0)[:, 0] + ic.output_offset[0]

    direct = fitted()
    monkeypatch.setattr(kalman, "IC_DIRECT_MAX_ENTRIES", 1000)
    monkeypatch.setattr(kalman, "IC_BLOCK", 5000)
    blocks = fitted()
    assert np.max(np.abs(blocks - direct)) < 1e-6 * np.max(np.abs(y))
    assert np.sqrt(np.mean((blocks - y) ** 2)) < 2e-6
