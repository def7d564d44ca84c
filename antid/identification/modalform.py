"""Real block-diagonal modal form and the mode table.

A complex pole pair λ = σ ± jω of A (discrete or continuous) with eigenvector v becomes
the real 2 × 2 block [[σ, ω], [−ω, σ]] on the basis [Re v, Im v]; real poles stay 1 × 1.
Each block is then rotated and scaled (both commute with the block) so that its input
column is [0, β]ᵀ with β = ‖C_i‖, as in antenna-model.md (2.23–2.32, B_mi = [0, b_mi]ᵀ).
Discrete poles map to continuous ones by s = log(z)/Δt; frequency ω = |s|, damping
ζ = −Re(s)/|s| (2.32: poles −ζω ± jω√(1−ζ²)). A pole at z = 1 (s = 0) is the rigid-body
mode, reported with kind "rigid" and frequency 0. Several poles there (a double
integrator: current → angle) are one rigid-body mode and one block: A has a Jordan block at
z = 1, no eigenvector basis, so the block is spanned by the Schur vectors of that invariant
subspace (``scipy.linalg.schur`` ordered to put it first), the other blocks by eigenvectors.

Per-mode Hankel singular value: the largest HSV of the mode's own 2-state subsystem
(gramians from scipy.linalg.solve_{discrete_,}lyapunov); Gawronski's approximation
‖B_i‖‖C_i‖/(4ζ_iω_i) for the continuous model is what it tends to for light damping.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg

from antid.lti import StateSpaceMatrices, continuous_poles, pole_frequency_damping
from antid.modeldoc import Mode

RIGID_TOL = 1e-6


@dataclass
class ModalForm(StateSpaceMatrices):
    """A model in real block-diagonal modal form (module docstring) with its mode table.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        The model in the modal basis.
    blocks : list of slice
        State ranges of each block, in the order of ``modes`` then the real poles.
    modes : list of Mode
        Rigid first, then flexible by frequency; real non-rigid poles are not listed.
    """

    blocks: list[slice]
    modes: list[Mode]


def _block_hsv(A: np.ndarray, B: np.ndarray, C: np.ndarray, dt: float | None) -> float | None:
    ev = np.linalg.eigvals(A)
    if (dt is None and np.any(ev.real >= 0)) or (dt is not None and np.any(np.abs(ev) >= 1)):
        return None
    if dt is None:
        P = linalg.solve_continuous_lyapunov(A, -B @ B.T)
        Q = linalg.solve_continuous_lyapunov(A.T, -C.T @ C)
    else:
        P = _dlyap_block(A, B @ B.T)
        Q = _dlyap_block(A.T, C.T @ C)
    return float(np.sqrt(np.max(np.abs(np.linalg.eigvals(P @ Q)))))


def _dlyap_block(A: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """X = A X Aᵀ + Q for a mode's 1 × 1 or 2 × 2 block: (I − A ⊗ A) vec X = vec Q, what
    ``scipy.linalg.solve_discrete_lyapunov`` does below 10 states, without its per-call checks
    (0.2 ms of each of the two solves a mode)."""
    n = A.shape[0]
    return np.linalg.solve(np.eye(n * n) - np.kron(A, A), Q.reshape(-1)).reshape(n, n)


def modal_form(A, B, C, D, dt: float | None = None) -> ModalForm:
    """Transform (A, B, C, D) to real block-diagonal modal form with its mode table.

    Parameters
    ----------
    A, B, C, D : state-space matrices (single input used for the block normalisation)
    dt : sample time for a discrete model, None for continuous

    Returns
    -------
    ModalForm; the transfer function is unchanged.
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D))
    lam, V = linalg.eig(A)
    s = continuous_poles(lam, dt)
    tol = RIGID_TOL * (1 if dt is None else 1 / dt)
    order = np.lexsort((np.abs(s.imag) < 1e-12 * np.maximum(1, np.abs(s)), np.abs(s)))
    cols, kinds, used = [], [], np.abs(s) < tol
    if np.any(used):
        _, Z, nr = linalg.schur(A, output="real",
                                sort=lambda re, im: bool(abs(continuous_poles(re + 1j * im, dt)) < tol))
        cols.append(Z[:, :nr])
        kinds.append(("rigid", 0j))
    for k in order:
        if used[k] or lam[k].imag < 0:
            continue
        used[k] = True
        if abs(lam[k].imag) > 1e-10 * max(1.0, abs(lam[k])):
            j = np.argmin(np.abs(lam - np.conj(lam[k])) + used * 1e9)
            used[j] = True
            cols.append(np.column_stack([V[:, k].real, V[:, k].imag]))
            kinds.append(("pair", s[k]))
        else:
            cols.append(V[:, k].real[:, None])
            kinds.append(("real", s[k]))
    T = np.hstack(cols)
    Am = linalg.solve(T, A @ T)
    Bm = linalg.solve(T, B)
    Cm = C @ T
    blocks, idx = [], 0
    Tn = np.eye(len(lam))
    for (kind, sk), cl in zip(kinds, cols):
        w = cl.shape[1]
        sl = slice(idx, idx + w)
        idx += w
        if kind == "pair":
            Tn[sl, sl] = _normalise_pair(Bm[sl, 0], Cm[0, sl])
        elif w == 1:
            nb, nc = abs(Bm[sl, 0][0]), abs(Cm[0, sl][0])
            Tn[sl, sl] = np.sqrt(nb / nc) if nb > 0 and nc > 0 else 1.0
        blocks.append(sl)
    Am = linalg.solve(Tn, Am @ Tn)
    Bm = linalg.solve(Tn, Bm)
    Cm = Cm @ Tn
    # clean the numerically zero couplings between blocks
    mask = np.zeros_like(Am, bool)
    for sl in blocks:
        mask[sl, sl] = True
    Am[~mask] = 0.0
    rigid, flex, reals = [], [], []
    for sl, (kind, sk) in zip(blocks, kinds):
        if kind == "rigid":
            rigid.append((sl, Mode(0.0, 0.0, "rigid", None)))
        elif kind == "pair":
            f, z = pole_frequency_damping(sk)
            flex.append((sl, Mode(f, z, "flexible", _block_hsv(Am[sl, sl], Bm[sl], Cm[:, sl], dt))))
        else:
            reals.append((sl, None))
    flex.sort(key=lambda t: t[1].frequency_hz)
    ordered = rigid + flex + reals
    perm = np.concatenate([np.arange(sl.start, sl.stop) for sl, _ in ordered]) if ordered else np.arange(0)
    Am, Bm, Cm = Am[np.ix_(perm, perm)], Bm[perm], Cm[:, perm]
    new_blocks, i = [], 0
    for sl, _ in ordered:
        w = sl.stop - sl.start
        new_blocks.append(slice(i, i + w))
        i += w
    return ModalForm(Am, Bm, Cm, D.copy(), new_blocks, [m for _, m in ordered if m is not None])


def _normalise_pair(b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Rotation × scale M (commutes with [[σ, ω], [−ω, σ]]) with M⁻¹ b = [0, β]ᵀ and ‖c M‖ = β."""
    nb, nc = np.hypot(*b), np.hypot(*c)
    if nb == 0 or nc == 0:
        return np.eye(2)
    # new b = M⁻¹ b = [0, β]: M = (nb/β) R(θ) with R(θ)[0, 1] direction = b/nb
    beta = np.sqrt(nb * nc)
    ang = np.arctan2(b[0], b[1])     # rotate b onto the second axis
    c_, s_ = np.cos(ang), np.sin(ang)
    R = np.array([[c_, s_], [-s_, c_]])
    return R * (nb / beta)
