"""antid.identification.modalform against python-control (frequency response, damp, hsvd, sample_system)."""
import control
import numpy as np
import pytest

from antid.identification.modalform import modal_form
from antid.lti import c2d, d2c

MODES = [(2.10, 0.02), (2.88, 0.015), (2.99, 0.02), (3.87, 0.012)]


def _system(seed=0):
    """Integrator + four modes + a lag, continuous, in a random (non-modal) basis."""
    rng = np.random.default_rng(seed)
    blocks = [np.zeros((1, 1))]
    for f, z in MODES:
        w = 2 * np.pi * f
        blocks.append(np.array([[0, w], [-w, -2 * z * w]]))
    blocks.append(np.array([[-30.0]]))
    from scipy.linalg import block_diag
    A = block_diag(*blocks)
    n = A.shape[0]
    B, C, D = rng.standard_normal((n, 1)), rng.standard_normal((1, n)), np.array([[0.1]])
    T = rng.standard_normal((n, n))
    return np.linalg.solve(T, A @ T), np.linalg.solve(T, B), C @ T, D


@pytest.mark.parametrize("discrete", [False, True])
def test_modal_form_keeps_the_response_and_reports_modes(discrete):
    A, B, C, D = _system()
    dt = 0.005 if discrete else None
    if discrete:
        A, B, C, D = c2d(A, B, C, D, dt)
    mf = modal_form(A, B, C, D, dt)
    sys0 = control.ss(A, B, C, D, dt if discrete else 0)
    sys1 = control.ss(mf.A, mf.B, mf.C, mf.D, dt if discrete else 0)
    f = np.linspace(0.2, 20, 300)
    x = np.exp(2j * np.pi * f * dt) if discrete else 2j * np.pi * f
    np.testing.assert_allclose(sys1(x), sys0(x), rtol=1e-6)
    assert [m.kind for m in mf.modes] == ["rigid"] + ["flexible"] * 4
    got = [(m.frequency_hz, m.damping) for m in mf.modes[1:]]
    # independent: python-control's damp() of the continuous system
    wn, zeta, _ = control.damp(control.ss(*_system()), doprint=False)
    want = sorted({(round(w / (2 * np.pi), 9), round(z, 9)) for w, z in zip(wn, zeta) if 0 < z < 0.5})
    np.testing.assert_allclose(got, want, rtol=1e-6)
    # 2x2 blocks [[s, w], [-w, s]], zero couplings, input column [0, beta]
    for sl in mf.blocks[1:5]:
        blk = mf.A[sl, sl]
        assert blk[0, 0] == pytest.approx(blk[1, 1]) and blk[0, 1] == pytest.approx(-blk[1, 0])
        assert abs(mf.B[sl.start, 0]) < 1e-9 * abs(mf.B[sl.start + 1, 0])
    off = mf.A.copy()
    for sl in mf.blocks:
        off[sl, sl] = 0
    assert np.all(off == 0)


def test_mode_hsv_is_the_hsv_of_the_mode_subsystem():
    A, B, C, D = _system(1)
    mf = modal_form(A, B, C, D)
    for sl, m in zip(mf.blocks[1:5], mf.modes[1:]):
        sub = control.ss(mf.A[sl, sl], mf.B[sl], mf.C[:, sl], 0)
        assert m.hankel_singular_value == pytest.approx(max(control.hsvd(sub)), rel=1e-6)
        # Gawronski's light-damping approximation |b||c| / (4 zeta omega)
        approx = np.linalg.norm(mf.B[sl]) * np.linalg.norm(mf.C[:, sl]) / (4 * m.damping * 2 * np.pi * m.frequency_hz)
        assert m.hankel_singular_value == pytest.approx(approx, rel=0.05)
    assert mf.modes[0].hankel_singular_value is None     # the integrator has none


def test_d2c_inverts_zoh_exactly_with_the_integrator():
    A, B, C, D = _system(2)
    mf = modal_form(A, B, C, D)
    sysd = control.sample_system(control.ss(mf.A, mf.B, mf.C, mf.D), 0.005, "zoh")
    Ac, Bc, Cc, Dc = d2c(sysd.A, sysd.B, sysd.C, sysd.D, 0.005)
    np.testing.assert_allclose(Ac, mf.A, atol=1e-7 * np.abs(mf.A).max())
    np.testing.assert_allclose(Bc, mf.B, rtol=1e-7, atol=1e-9)


def test_double_integrator_is_one_rigid_block():
    # a Jordan block at z = 1 has no eigenvector basis: one rigid mode, transfer function kept
    import control
    w = 2 * np.pi * 75.0
    G = control.tf([1], [1, 0, 0]) * control.tf([1, 0.2 * w, (w / 1.4) ** 2], [1, 0.04 * w, w**2])
    dt = 4e-4
    d = control.c2d(control.ss(G), dt)
    mf = modal_form(d.A, d.B, d.C, d.D, dt=dt)
    assert [m.kind for m in mf.modes] == ["rigid", "flexible"]
    assert mf.blocks[0] == slice(0, 2)
    assert mf.modes[1].frequency_hz == pytest.approx(75.0, rel=1e-9)
    z = np.exp(2j * np.pi * np.array([3.0, 40.0, 75.0, 300.0]) * dt)
    H = [(mf.C @ np.linalg.solve(zk * np.eye(4) - mf.A, mf.B) + mf.D)[0, 0] for zk in z]
    np.testing.assert_allclose(H, d(z), rtol=1e-9)
