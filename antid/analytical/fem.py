"""Finite-element model to modal model (antenna-model.md 2.4-2.22) and a lumped-mass antenna.

``M q'' + D q' + K q = B_o u``, ``y = C_oq q + C_ov q'``. The n lowest modes of
``K phi = omega^2 M phi`` come from ``scipy.linalg.eigh`` (dense) or
``scipy.sparse.linalg.eigsh`` in shift-invert mode (sparse; the shift sits just below
zero so that ``K - sigma M`` stays non-singular with rigid-body modes). With the modal
matrix Phi (N x n) only at the actuator and sensor rows (2.21-2.22)::

    m_i = phi_i^T M phi_i                          modal masses (2.12)
    zeta_i = phi_i^T D phi_i / (2 m_i omega_i)     modal damping, diagonal of Z (2.16)
    B_m = M_m^-1 Phi^T B_o,  C_mq = C_oq Phi,  C_mv = C_ov Phi   (2.17-2.20)

The damping formula is exact for proportional damping (D diagonal in modal coordinates);
modal damping can also be given directly. Modes with omega below ``rigid_tol`` times the
largest computed frequency are rigid-body modes (K phi = 0) and get omega = 0 exactly.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from antid.analytical.modal import ModalModel
from antid.errors import AntidError


def fe_modes(M, K, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``n_modes`` lowest eigenpairs of ``K phi = omega^2 M phi``: (omega (n,), Phi (N, n)).

    Eigenvectors are M-orthonormal; tiny negative eigenvalues of singular K clip to 0.
    """
    N = M.shape[0]
    if M.shape != (N, N) or K.shape != (N, N):
        raise AntidError(f"FE model: M {M.shape} and K {K.shape} must be square and of one size")
    if not 1 <= n_modes <= N - (1 if scipy.sparse.issparse(K) else 0):
        raise AntidError(f"FE model: n_modes must be in 1..{N - 1}, got {n_modes}")
    if scipy.sparse.issparse(K) or scipy.sparse.issparse(M):
        Ks, Ms = scipy.sparse.csc_matrix(K), scipy.sparse.csc_matrix(M)
        scale = float(np.median(Ks.diagonal() / Ms.diagonal()))
        lam, phi = scipy.sparse.linalg.eigsh(Ks, k=n_modes, M=Ms, sigma=-1e-4 * scale, which="LM")
    else:
        lam, phi = scipy.linalg.eigh(np.asarray(K, float), np.asarray(M, float),
                                     subset_by_index=[0, n_modes - 1])
    order = np.argsort(lam)
    return np.sqrt(np.clip(lam[order], 0.0, None)), phi[:, order]


def fe_to_modal(M, K, D=None, *, inputs: Sequence[int], displacement_outputs: Sequence[int] = (),
                velocity_outputs: Sequence[int] = (), n_modes: int,
                modal_damping: float | Sequence[float] | None = None, rigid_tol: float = 1e-6,
                input_names: Sequence[str] = (), output_names: Sequence[str] = ()) -> ModalModel:
    """Modal model of an FE model with unit inputs at DOFs ``inputs`` and sensors at DOFs.

    Outputs are the displacement sensors, then the velocity sensors. ``modal_damping``
    (scalar or one per mode) overrides the damping from D; one of the two is required.
    """
    omega, phi = fe_modes(M, K, n_modes)
    omega = np.where(omega < rigid_tol * omega.max(), 0.0, omega)
    mass = np.einsum("ij,ij->j", phi, np.asarray(M @ phi))
    if modal_damping is not None:
        zeta = np.broadcast_to(np.asarray(modal_damping, float), omega.shape).copy()
    elif D is not None:
        d = np.einsum("ij,ij->j", phi, np.asarray(D @ phi))
        zeta = np.divide(d, 2 * mass * omega, out=np.zeros_like(d), where=omega > 0)
    else:
        raise AntidError("FE model: give the damping matrix D or modal_damping")
    zeta[omega == 0] = 0.0
    rows_q, rows_v = phi[list(displacement_outputs)], phi[list(velocity_outputs)]
    Cmq = np.vstack([rows_q, np.zeros_like(rows_v)])
    Cmv = np.vstack([np.zeros_like(rows_q), rows_v])
    return ModalModel(omega, zeta, mass, phi[list(inputs)].T / mass[:, None], Cmq, Cmv,
                      inputs=list(input_names), outputs=list(output_names))


@dataclass(frozen=True)
class FEModel:
    """A finite-element model with its drive (pinion) and encoder degrees of freedom."""

    M: scipy.sparse.csr_matrix
    K: scipy.sparse.csr_matrix
    D: scipy.sparse.csr_matrix
    pinion: int
    encoder: int


def lumped_antenna_example(n_dof: int = 200, *, damping: float = 0.01) -> FEModel:
    """Torsional lumped-mass antenna about one axis, free to rotate (one rigid-body mode).

    DOF 0 is the pinion (200 N·m·s²); a stiff spring joins it to the base of the alidade,
    a chain of a quarter of the DOFs (4000 N·m·s² in all); the encoder sits at the
    alidade's top, where three branches hang: the two halves of the reflector and the
    counterweight (3000, 2000, 1000 N·m·s²), each a chain. Each chain splits one
    physical stiffness into equal springs in series, so the low frequencies (about
    1.6, 2.1, 2.6, 4.6 Hz) barely depend on ``n_dof``. Damping is stiffness-proportional,
    ``D = beta K`` with ``damping`` at 2 Hz (zeta_i = beta omega_i / 2).
    """
    if n_dof < 8:
        raise AntidError(f"lumped antenna example needs n_dof >= 8, got {n_dof}")
    n_alidade = (n_dof - 1) // 4
    n_rest = n_dof - 1 - n_alidade
    branch_len = [n_rest // 3 + (1 if i < n_rest % 3 else 0) for i in range(3)]
    # (inertia N·m·s², stiffness N·m/rad) of each chain
    chains = [(4000.0, 4.0e6)] + list(zip((3000.0, 2000.0, 1000.0), (1.1e5, 1.1e5, 0.9e5)))
    lengths = [n_alidade] + branch_len
    m = np.zeros(n_dof)
    m[0] = 200.0
    springs: list[tuple[int, int, float]] = [(0, 1, 5.0e7)]
    start = 1
    top = n_alidade  # last alidade DOF
    for c, ((J, k), n) in enumerate(zip(chains, lengths)):
        dofs = np.arange(start, start + n)
        m[dofs] = J / n
        prev = [top] if c > 0 else []
        chain = prev + list(dofs)
        springs += [(a, b, k * n) for a, b in zip(chain[:-1], chain[1:])]
        start += n
    rows, cols, vals = [], [], []
    for a, b, k in springs:
        rows += [a, b, a, b]
        cols += [a, b, b, a]
        vals += [k, k, -k, -k]
    K = scipy.sparse.csr_matrix((vals, (rows, cols)), shape=(n_dof, n_dof))
    M = scipy.sparse.diags(m).tocsr()
    beta = 2 * damping / (2 * np.pi * 2.0)
    return FEModel(M, K, (beta * K).tocsr(), pinion=0, encoder=top)


def structure_from_fe(src) -> ModalModel:
    """The loop's structure (inputs gear_torque, wind_torque; outputs pinion_rate, encoder)
    from an :class:`antid.analytical.antennas.FESource`."""
    if src.example != "lumped":
        raise AntidError(f"unknown FE example {src.example!r} (known: lumped)")
    fe = lumped_antenna_example(src.n_dof)
    return fe_to_modal(fe.M, fe.K, fe.D, inputs=[fe.pinion, fe.encoder], displacement_outputs=[fe.encoder],
                       velocity_outputs=[fe.pinion], n_modes=src.n_modes, modal_damping=src.damping,
                       input_names=["gear_torque", "wind_torque"], output_names=["encoder", "pinion_rate"])
