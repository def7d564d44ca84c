"""antid.lti.mode_shapes against a closed form (two masses on springs) and scipy's residues."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from antid.lti import c2d, mode_shapes


def two_masses(m1=2.0, m2=1.0, k1=3.0e3, k2=1.0e3, alpha=0.2, beta=2.0e-4):
    """ground -k1- m1 -k2- m2, proportional damping D = alpha M + beta K; inputs the forces on
    m1, m2; outputs q1, q2 and the rate of m1."""
    M = np.diag([m1, m2])
    K = np.array([[k1 + k2, -k2], [-k2, k2]])
    D = alpha * M + beta * K
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ K, -Mi @ D]])
    B = np.vstack([np.zeros((2, 2)), Mi])
    C = np.vstack([np.hstack([np.eye(2), np.zeros((2, 2))]), [[0.0, 0.0, 1.0, 0.0]]])
    # Closed form: m1 m2 w^4 - (m1 k2 + m2 (k1 + k2)) w^2 + k1 k2 = 0, phi = (1, (k1 + k2 - w^2 m1) / k2),
    # modal mass phi^T M phi, zeta = alpha / (2 w) + beta w / 2.
    w2 = np.roots([m1 * m2, -(m1 * k2 + m2 * (k1 + k2)), k1 * k2])
    w = np.sqrt(np.sort(w2.real))
    modes = []
    for wi in w:
        phi = np.array([1.0, (k1 + k2 - wi**2 * m1) / k2])
        zeta = alpha / (2 * wi) + beta * wi / 2
        lam = -zeta * wi + 1j * wi * np.sqrt(1 - zeta**2)
        # residue of phi phi^T / (m (s^2 + 2 zeta w s + w^2)) at lam; the rate output is lam times q1's
        R = np.outer(phi, phi) / (phi @ M @ phi * (lam - np.conj(lam)))
        modes.append((wi / (2 * np.pi), zeta, lam, np.vstack([R, lam * R[0]])))
    return A, B, C, modes


def test_two_masses_match_the_closed_form():
    A, B, C, truth = two_masses()
    found = mode_shapes(A, B, C)
    assert len(found) == 2
    for m, (f, zeta, lam, R) in zip(found, truth):
        assert m.frequency_hz == pytest.approx(f, rel=1e-12) and m.damping == pytest.approx(zeta, rel=1e-10)
        k = int(np.argmax(np.abs(m.shape)))
        assert m.shape[k] == 1.0 + 0.0j and np.all(np.abs(m.shape) <= 1.0)
        np.testing.assert_allclose(np.outer(m.shape, m.participation), R, rtol=1e-10, atol=1e-12 * np.abs(R).max())
        # the shape is the mode shape: the position rows are phi, the rate row lam * phi_1, up to one factor
        np.testing.assert_allclose(m.shape, R[:, 0] / R[k, 0], rtol=1e-10)


def _three_modes():
    rng = np.random.default_rng(7)
    blocks = []
    for f, z in ((1.0, 0.02), (2.3, 0.05), (4.1, 0.01)):
        w = 2 * np.pi * f
        blocks.append(np.array([[0.0, w], [-w, -2 * z * w]]))
    T = rng.normal(size=(6, 6))
    A = T @ np.block([[blocks[0], np.zeros((2, 4))], [np.zeros((2, 2)), blocks[1], np.zeros((2, 2))],
                      [np.zeros((2, 4)), blocks[2]]]) @ np.linalg.inv(T)
    return A, rng.normal(size=(6, 2)), rng.normal(size=(3, 6))


@pytest.mark.parametrize("i,j", [(0, 0), (2, 1)])
def test_residues_agree_with_scipy_partial_fractions(i, j):
    A, B, C = _three_modes()
    found = mode_shapes(A, B, C)
    assert [round(m.frequency_hz, 9) for m in found] == [1.0, 2.3, 4.1]
    b, a = scipy.signal.ss2tf(A, B, C, np.zeros((3, 2)), input=j)
    r, p, _ = scipy.signal.residue(b[i], a)
    for m in found:
        s = -m.damping * 2 * np.pi * m.frequency_hz + 2j * np.pi * m.frequency_hz * np.sqrt(1 - m.damping**2)
        nearest = np.argmin(np.abs(p - s))
        assert abs(p[nearest] - s) < 1e-8 * abs(s)
        assert m.shape[i] * m.participation[j] == pytest.approx(r[nearest], rel=1e-7)


def test_discrete_system_has_the_continuous_shapes_and_zoh_participations():
    A, B, C = _three_modes()
    dt = 0.01
    Ad, Bd, _, _ = c2d(A, B, C, np.zeros((3, 2)), dt)
    cont, disc = mode_shapes(A, B, C), mode_shapes(Ad, Bd, C, dt)
    assert len(disc) == len(cont) == 3
    for mc, md in zip(cont, disc):
        assert md.frequency_hz == pytest.approx(mc.frequency_hz, rel=1e-9)
        assert md.damping == pytest.approx(mc.damping, rel=1e-7)
        np.testing.assert_allclose(md.shape, mc.shape, rtol=1e-8)
        s = -mc.damping * 2 * np.pi * mc.frequency_hz + 2j * np.pi * mc.frequency_hz * np.sqrt(1 - mc.damping**2)
        np.testing.assert_allclose(md.participation, mc.participation * (np.exp(s * dt) - 1) / s, rtol=1e-7)
    # and the discrete residue of one element is scipy's partial fraction in z
    b, a = scipy.signal.ss2tf(Ad, Bd, C, np.zeros((3, 2)), input=1)
    r, p, _ = scipy.signal.residue(b[0], a)
    for m in disc:
        z = np.exp(-m.damping * 2 * np.pi * m.frequency_hz * dt
                   + 2j * np.pi * m.frequency_hz * np.sqrt(1 - m.damping**2) * dt)
        nearest = np.argmin(np.abs(p - z))
        assert m.shape[0] * m.participation[1] == pytest.approx(r[nearest], rel=1e-6)


def test_real_poles_and_integrators_are_not_modes():
    A = np.diag([0.0, -3.0, -10.0])
    assert mode_shapes(A, np.ones((3, 1)), np.ones((1, 3))) == []
    assert mode_shapes(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0))) == []


def test_shape_intervals_are_the_monte_carlo_spread_of_the_shape():
    # MimoFit.shape_intervals (delta method on the normalised leading singular vector) against
    # the spread of |ψ_o| over residues drawn with the stated variances: half-widths within 10 %
    from antid.identification.mimofit import Z95, MimoFit
    rng = np.random.default_rng(4)
    psi, L = np.array([1.0, -0.6 + 0.2j, 0.3j]), np.array([0.8, 0.5 - 0.1j])
    R = np.outer(psi, L)
    var = np.array([[1e-4, 4e-4], [2e-4, 1e-4], [3e-4, 2e-4]])
    fit = MimoFit.__new__(MimoFit)
    fit.residue_var = var[None]
    fit.residues = lambda: R[None]
    ci = fit.shape_intervals(0)
    assert ci[0] == [1.0, 1.0]
    draws = []
    for _ in range(4000):
        noise = (rng.standard_normal(R.shape) + 1j * rng.standard_normal(R.shape)) * np.sqrt(var / 2)
        u = np.linalg.svd(R + noise)[0][:, 0]
        draws.append(np.abs(u / u[0]))
    sd = np.std(draws, axis=0)
    for o in (1, 2):
        lo, hi = ci[o]
        assert (lo + hi) / 2 == pytest.approx(abs(psi[o]), rel=1e-6)
        assert (hi - lo) / 2 == pytest.approx(Z95 * sd[o], rel=0.1)
