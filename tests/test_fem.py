"""FE -> modal (2.4-2.22) against direct solution of the full FE model."""
import numpy as np
import pytest
import scipy.linalg
from scipy.sparse.linalg import spsolve

from antid.analytical.fem import fe_modes, fe_to_modal, lumped_antenna_example
from antid.analytical.modal import modal_state_space
from antid.errors import AntidError
from antid.lti import StateSpaceMatrices


@pytest.fixture(scope="module")
def fe():
    return lumped_antenna_example(200)


def _full_frf(fe, f_hz):
    """Encoder angle per pinion torque: solve (-w^2 M + j w D + K) x = B_o at each frequency."""
    b = np.zeros(fe.M.shape[0], dtype=complex)
    b[fe.pinion] = 1.0
    return np.array([spsolve((-(2 * np.pi * f) ** 2 * fe.M + 2j * np.pi * f * fe.D + fe.K).tocsc(), b)[fe.encoder]
                     for f in f_hz])


def test_sparse_shift_invert_matches_dense_and_finds_one_rigid_mode(fe):
    w_sparse, phi = fe_modes(fe.M, fe.K, 10)
    lam = scipy.linalg.eigh(fe.K.toarray(), fe.M.toarray(), eigvals_only=True, subset_by_index=[0, 9])
    np.testing.assert_allclose(w_sparse[1:] ** 2, lam[1:10], rtol=1e-9)
    m = fe_to_modal(fe.M, fe.K, fe.D, inputs=[fe.pinion], displacement_outputs=[fe.encoder], n_modes=10)
    assert m.omega[0] == 0.0 and np.all(m.omega[1:] > 0) and m.rigid.sum() == 1
    # rigid-body mode: K phi = 0, uniform rotation; its modal input/output give 1/(J s^2)
    assert np.linalg.norm(fe.K @ phi[:, 0]) < 1e-6 * np.linalg.norm(fe.K.toarray()) * np.linalg.norm(phi[:, 0])
    J = fe.M.diagonal().sum()
    assert m.Bm[0, 0] * m.Cmq[0, 0] == pytest.approx(1.0 / J, rel=1e-9)
    # the documented low frequencies
    np.testing.assert_allclose(m.omega[1:5] / (2 * np.pi), [1.6, 2.1, 2.6, 4.6], rtol=0.03)


def test_proportional_damping_gives_closed_form_zeta(fe):
    m = fe_to_modal(fe.M, fe.K, fe.D, inputs=[fe.pinion], displacement_outputs=[fe.encoder], n_modes=8)
    beta = fe.D.toarray()[0, 0] / fe.K.toarray()[0, 0]
    np.testing.assert_allclose(m.zeta[1:], beta * m.omega[1:] / 2, rtol=1e-9)
    np.testing.assert_allclose(m.zeta[1], 0.01 * m.omega[1] / (2 * np.pi * 2.0), rtol=1e-9)
    given = fe_to_modal(fe.M, fe.K, None, inputs=[0], displacement_outputs=[1], n_modes=4, modal_damping=0.02)
    assert given.zeta[0] == 0.0 and np.all(given.zeta[1:] == 0.02)
    with pytest.raises(AntidError, match="damping"):
        fe_to_modal(fe.M, fe.K, None, inputs=[0], displacement_outputs=[1], n_modes=4)


def test_all_modes_reproduce_the_fe_frf_exactly():
    fe = lumped_antenna_example(40)
    f = np.logspace(-1, 1.5, 200)
    m = fe_to_modal(fe.M.toarray(), fe.K.toarray(), fe.D.toarray(), inputs=[fe.pinion],
                    displacement_outputs=[fe.encoder], n_modes=40)
    H = modal_state_space(m)(2j * np.pi * f)
    assert np.max(np.abs(20 * np.log10(np.abs(H / _full_frf(fe, f))))) < 1e-6


def test_lowest_modes_reproduce_the_fe_frf_within_0p1_db(fe):
    """60 of 200 modes: < 0.1 dB from 0.1 Hz to the 6th flexible mode; fewer modes miss the
    truncated modes' static compliance, worst at the encoder's antiresonances."""
    f = np.logspace(-1, np.log10(7.0), 150)
    full = _full_frf(fe, f)
    errs = {}
    for n in (12, 30, 60):
        m = fe_to_modal(fe.M, fe.K, fe.D, inputs=[fe.pinion], displacement_outputs=[fe.encoder], n_modes=n)
        sys = modal_state_space(m)
        H = StateSpaceMatrices(sys.A, sys.B, sys.C, sys.D).frequency_response(f, None)
        errs[n] = np.max(np.abs(20 * np.log10(np.abs(H / full))))
        print(f"{n} lowest modes: max |error| {errs[n]:.3f} dB over 0.1-7 Hz")
    assert errs[12] > errs[30] > errs[60]
    assert errs[60] < 0.1


def test_bad_inputs(fe):
    with pytest.raises(AntidError, match="n_modes"):
        fe_modes(fe.M, fe.K, 0)
    with pytest.raises(AntidError, match="square"):
        fe_modes(np.eye(3), np.eye(4), 2)
    with pytest.raises(AntidError, match="n_dof"):
        lumped_antenna_example(3)
