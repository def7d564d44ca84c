"""Pole candidates of an m-input p-output record set by PO-MOESP (the multichannel ``subspace``).

The block Hankel matrix of ``antid.identification.subspace.hankel_r_factor`` with m inputs and
p outputs a row block: each column (one window of 2i samples) is

    [u[k+i..k+2i−1]; u[k..k+i−1]; y[k..k+i−1]; y[k+i..k+2i−1]],   u[t] ∈ ℝᵐ, y[t] ∈ ℝᵖ stacked by time,

so the extended observability matrix Γ = U₁ S₁^{1/2} (the SVD of L₃₂) has p rows per time
step: C = Γ[:p], and A solves Γ↑ A = Γ↓ (p rows shifted). Outputs with z = 1 integrators are
differenced as many times (Δ^{k_o} y_o, each its own k_o) so the subspace step sees no pole
at z = 1, and the records are decimated to about 5× the band's top first (``subspace.decimate``).
Only the poles are wanted (the refinement fits the numerators): a stabilisation diagram
over orders, its stable modes and the poles of the smallest order holding them are the
candidates, in the band each rung owns, as ``pipeline.pole_candidates`` does for one channel.

References
----------
M. Verhaegen, "Identification of the deterministic part of MIMO state space models given
in innovations form from input-output data", Automatica 30 (1994) 61-74.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import linalg

from antid.errors import IdentificationError
from antid.identification.subspace import (
    SAMPLES_PER_BLOCK_ROW,
    StabilisationDiagram,
    _auto_order,
    _stable_flags,
    decimate,
    decimation_factor,
    hankel_r_factor,
    pole_modes,
)

MAX_DECIMATED = 100_000    # decimated samples per rung, at most (the cost is O(N i² (m + p)²))


def prepare(records: Sequence[tuple[np.ndarray, np.ndarray]], q: int, integrators: Sequence[int]
            ) -> list[tuple[np.ndarray, np.ndarray]]:
    """(U, Y) records decimated by q, U less its mean, each output y_o differenced k_o times.

    Parameters
    ----------
    records : sequence of (numpy.ndarray, numpy.ndarray)
        (U (N × m), Y (N × p)).
    q : int
        Decimation factor.
    integrators : sequence of int
        k_o per output.

    Returns
    -------
    list of (numpy.ndarray, numpy.ndarray)
        Records at fs/q, trimmed by the filter's edge (30 samples a side) and max k_o.
    """
    out = []
    trim, kmax = (30 if q > 1 else 0), max(integrators)
    for U, Y in records:
        x = np.vstack([(U - U.mean(axis=0)).T, (Y - Y[0]).T])
        xd = decimate(x, q)
        if trim:
            xd = xd[:, trim:-trim]
        m = U.shape[1]
        ud, yd = xd[:m].T, xd[m:].T
        if xd.shape[1] <= kmax + 1:
            continue
        ys = [np.diff(yd[:, o], n=k)[kmax - k:] if k else yd[kmax:, o] for o, k in enumerate(integrators)]
        out.append((ud[kmax:], np.column_stack(ys)))
    return out


def observability(records, i: int, m: int, p: int) -> tuple[np.ndarray, np.ndarray]:
    """U₁, s of the SVD of L₃₂ (module docstring), L the ridge-regularised factor of the block
    Hankel matrix with m and p channels a row block (``subspace.hankel_r_factor``).

    Parameters
    ----------
    records : sequence of (numpy.ndarray, numpy.ndarray)
        Prepared (U, Y).
    i : int
        Block rows.
    m, p : int
        Inputs, outputs.

    Returns
    -------
    U1 : numpy.ndarray
        (i p, i p).
    s : numpy.ndarray
        Singular values.
    """
    R = hankel_r_factor(records, i)
    L = R.T
    a, b = 2 * i * m + i * p, i * m
    U1, s, _ = linalg.svd(L[a:, b:a], full_matrices=False, check_finite=False)
    return U1, s


def diagram(records, fs: float, f_top: float, integrators: Sequence[int], n_max: int = 30,
            block_rows: int = 16, tol_f: float = 0.01, tol_z: float = 0.1) -> tuple[StabilisationDiagram, np.ndarray]:
    """The stabilisation diagram of one rung (decimated to ~5 f_top) and the poles of its automatic order.

    Parameters
    ----------
    records : sequence of (numpy.ndarray, numpy.ndarray)
        (U (N × m), Y (N × p)) at ``fs``.
    fs : float
        Hz.
    f_top : float
        Hz, top of the rung's band.
    integrators : sequence of int
        Per output.
    n_max : int
        Highest order.
    block_rows : int
        i, at most (shrunk to the data).
    tol_f, tol_z : float
        Stability tolerances.

    Returns
    -------
    diagram : StabilisationDiagram
    poles : numpy.ndarray
        (f Hz, ζ) rows of the poles of the automatic order, or of the middle order when that is
        higher (real ones excluded).

    Raises
    ------
    IdentificationError
        Too few samples.
    """
    q = decimation_factor(fs, f_top)
    data = prepare(records, q, integrators)
    total = sum(len(u) for u, _ in data)
    if total > MAX_DECIMATED:       # the first samples: poles for a start need minutes, not hours
        cut, left = [], MAX_DECIMATED
        for u, y in data:
            if left <= 0:
                break
            cut.append((u[:left], y[:left]))
            left -= len(u)
        data, total = cut, MAX_DECIMATED
    m, p = data[0][0].shape[1], data[0][1].shape[1]
    # SAMPLES_PER_BLOCK_ROW is per block row of a single-channel Hankel (4 rows): here 2(m + p) rows
    i = min(block_rows, 2 * total // (SAMPLES_PER_BLOCK_ROW * (m + p)))
    if i < 3:
        raise IdentificationError(f"too few samples for a multichannel subspace model: {total} after decimation by {q}")
    top = min(n_max, i * p - p)
    U1, s = observability(data, i, m, p)
    dt = q / fs
    Q, Rw = linalg.qr(U1[:-p, :top], mode="economic", check_finite=False)
    M = Q.T @ U1[p:, :top]
    orders, fs_, zs_, st_ = list(range(2, top + 1)), [], [], []
    for n in orders:
        f, z = pole_modes(linalg.solve_triangular(Rw[:n, :n], M[:n, :n], check_finite=False), dt)
        st_.append(_stable_flags(f, z, fs_[-1] if fs_ else np.array([]), zs_[-1] if zs_ else np.array([]),
                                 tol_f, tol_z))
        fs_.append(f)
        zs_.append(z)
    diag = StabilisationDiagram(orders, fs_, zs_, st_, s, f_max=min(f_top, 0.45 / dt))
    # the automatic order's poles, at least those of the middle order: with no stable mode the
    # automatic order is the smallest, and a short record's diagram may hold none (the BIC prunes
    # what the data do not support)
    n = max(_auto_order(diag, tol_f), orders[len(orders) // 2])
    f, z = fs_[orders.index(n)], zs_[orders.index(n)]
    keep = (f > 0) & (z > 0) & (z < 0.9)
    return diag, np.column_stack([f[keep], z[keep]])
