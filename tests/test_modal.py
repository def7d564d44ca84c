"""Modal state space (2.23-2.32) and discretisation (2.33-2.42) against python-control/scipy."""
import warnings

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from antid.analytical.modal import (
    ModalModel,
    check_sampling,
    discrete_mode_poles,
    discretize,
    discretize_closed_form,
    modal_state_space,
    mode_poles,
)
from antid.errors import AntidError


def _model(omega, zeta, rng=np.random.default_rng(1)):
    n = len(omega)
    return ModalModel(omega, zeta, rng.uniform(0.5, 2.0, n), rng.normal(size=(n, 2)),
                      rng.normal(size=(2, n)), rng.normal(size=(2, n)))


def test_block_form_poles_and_transfer_function():
    w, z = np.array([0.0, 13.2, 18.1, 18.8, 24.3]), np.array([0.0, 0.01, 0.02, 0.015, 0.05])
    m = _model(w, z)
    sys = modal_state_space(m)
    p = sys.poles()
    expected = mode_poles(w[1:], z[1:])
    for q in expected:
        assert np.min(np.abs(p - q)) < 1e-9 * abs(q)
    assert np.sum(np.abs(p) < 1e-12) == 2  # the rigid mode's double pole at 0 (2.32)
    # independent: y = sum_i (c_q + s c_v) b^T / (s^2 + 2 zeta w s + w^2)
    s = 1j * np.array([0.3, 5.0, 17.0, 40.0])
    H = np.stack([sys(x) for x in s])
    ref = np.stack(
        [sum((m.Cmq[:, [i]] + x * m.Cmv[:, [i]]) @ m.Bm[[i]] / (x**2 + 2 * z[i] * w[i] * x + w[i] ** 2)
             for i in range(len(w))) for x in s])
    np.testing.assert_allclose(H, ref, rtol=1e-10)


def test_exact_discretisation_matches_scipy_expm():
    m = _model(np.array([0.0, 13.2, 24.3]), np.array([0.0, 0.02, 0.05]))
    ct = modal_state_space(m)
    dt = 0.005
    d = discretize(ct, dt)
    n, k = ct.A.shape[0], ct.B.shape[1]
    E = scipy.linalg.expm(np.block([[ct.A, ct.B], [np.zeros((k, n + k))]]) * dt)
    np.testing.assert_allclose(d.A, E[:n, :n], atol=1e-13)
    np.testing.assert_allclose(d.B, E[:n, n:], atol=1e-13)
    ref = scipy.signal.cont2discrete((ct.A, ct.B, ct.C, ct.D), dt, method="zoh")
    np.testing.assert_allclose(d.A, ref[0], atol=1e-13)


def test_closed_form_exact_without_damping_and_for_rigid_modes():
    m = _model(np.array([0.0, 13.2, 18.1, 24.3]), np.zeros(4))
    dt = 0.01
    cf, ex = discretize_closed_form(m, dt), discretize(modal_state_space(m), dt)
    np.testing.assert_allclose(cf.A, ex.A, atol=1e-13)
    np.testing.assert_allclose(cf.B, ex.B, atol=1e-13)
    np.testing.assert_allclose(cf.C, ex.C)


def _closed_form_error(zeta, wdt, w=13.2):
    m = ModalModel([w], [zeta], [1.0], [[1.0]], [[1.0]], [[0.0]])
    dt = wdt / w
    cf, ex = discretize_closed_form(m, dt), discretize(modal_state_space(m), dt)
    return (np.linalg.norm(cf.A - ex.A) / np.linalg.norm(ex.A), np.linalg.norm(cf.B - ex.B) / np.linalg.norm(ex.B))


def test_closed_form_error_grows_with_damping_and_step():
    errs = {(z, wdt): _closed_form_error(z, wdt) for z in (0.01, 0.05, 0.2) for wdt in (0.066, 0.5, 2.0)}
    for key, (ea, eb) in sorted(errs.items()):
        print(f"closed form vs expm: zeta={key[0]:<5} w dt={key[1]:<5}  |dA|/|A|={ea:.2e}  |dB|/|B|={eb:.2e}")
    for wdt in (0.066, 0.5, 2.0):
        a = [errs[(z, wdt)] for z in (0.01, 0.05, 0.2)]
        assert a[0][0] < a[1][0] < a[2][0] and a[0][1] < a[1][1] < a[2][1]
    for z in (0.01, 0.05, 0.2):
        b = [errs[(z, wdt)][1] for wdt in (0.066, 0.5, 2.0)]
        assert b[0] < b[1] < b[2]
    # at the dsn34 loop rate (200 Hz, 2.1 Hz mode, 1.5 % damping) the closed form is good to ~1e-4
    ea, eb = _closed_form_error(0.015, 13.2 * 0.005)
    assert ea < 1e-3 and eb < 1e-3


def test_discrete_poles_2_40_versus_exact():
    w, z, dt = np.array([13.2, 24.3]), np.array([0.01, 0.2]), 0.005
    exact = np.exp(mode_poles(w, z) * dt)
    approx = discrete_mode_poles(w, z, dt)
    # 2.40 rotates at omega instead of omega sqrt(1 - zeta^2): angle error omega dt (1 - sqrt(1 - zeta^2))
    np.testing.assert_allclose(np.abs(approx), np.abs(exact), rtol=1e-14)
    np.testing.assert_allclose(np.angle(approx) - np.angle(exact), w * dt * (1 - np.sqrt(1 - z**2)), rtol=1e-9)
    m = ModalModel(w, z, [1.0, 1.0], [[1.0], [1.0]], [[1.0, 1.0]], [[0.0, 0.0]])
    p = np.linalg.eigvals(discretize(modal_state_space(m), dt).A)
    for q in exact:
        assert np.min(np.abs(p - q)) < 1e-12


def test_nyquist_check():
    check_sampling([0.0, 24.3], 0.999 * np.pi / 24.3)
    with pytest.raises(AntidError, match="sample time"):
        check_sampling([0.0, 24.3], 0.2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_sampling([24.3], 0.2, warn=True)
    assert caught and "pi/max(omega)" in str(caught[0].message)
    with pytest.raises(AntidError):
        discretize_closed_form(_model(np.array([100.0]), np.array([0.01])), 0.05)
