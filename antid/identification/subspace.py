"""Subspace identification (PO-MOESP), discrete time, with the rigid-body integrator exact.

Why not at the loop rate: at 200–1000 Hz with modes at 1–12 Hz every pole sits near z = 1
and the extended observability matrix is ill-conditioned (design.md, "What the peers do").
So the data are first decimated (``scipy.signal.decimate``, FIR anti-alias, zero phase) to
a rate ``fs_d`` of about 5× the top of the band of interest.

Why Δy: rate command → encoder angle has an exact pole at z = 1 (antenna-model.md 2.23–2.32,
rigid-body mode). Subspace methods estimate it with a bias that leaks into the flexible poles
(damping ×2.5 in the peers). We identify u → Δy, Δy[k] = y[k] − y[k−1] = (1 − z⁻¹) y[k],
which cancels the integrator, and put it back exactly: with x_I[k] = y[k−1],

    x[k+1]   = A x[k] + B u[k]
    x_I[k+1] = C x[k] + x_I[k] + D u[k]          A_aug = [[A, 0], [C, 1]], B_aug = [B; D]
    y[k]     = C x[k] + x_I[k] + D u[k]          C_aug = [C, 1],           D_aug = D

Algorithm (Verhaegen's PO-MOESP, past inputs and outputs as instruments, so coloured
output noise such as wind does not bias it): rows of the block Hankel matrix
[U_f; U_p; Y_p; Y_f] (i block rows each) are built chunk by chunk with
``numpy.lib.stride_tricks.sliding_window_view`` and reduced to Lᵀ of the LQ factorisation
by the Cholesky factor of their accumulated Gram matrix, with a ridge that damps the
directions of H below 10⁻⁵ of its largest singular value (``hankel_r_factor``), so memory is
O(chunk · i), never O(N²). The SVD of L₃₂ (Y_f on the
past, U_f removed) gives the extended observability matrix Γ = U₁ S₁^{1/2}; C = Γ[0],
A = Γ↑⁺ Γ↓ (least squares, no explicit inverse); B, D by linear least squares on the
simulated state-to-output regressors.
Written by hand here: the Hankel/Gram reduction, PO-MOESP and the stabilisation diagram;
numpy/scipy do the linear algebra and the decimation.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy import linalg

from antid.errors import IdentificationError
from antid.lti import StateSpaceMatrices, simulate_discrete

Pieces = Sequence[tuple[np.ndarray, np.ndarray]]   # (u, y) records

_CHUNK = 20000
# relative singular value of the Hankel matrix below which its directions are damped (hankel_r_factor)
RIDGE_RCOND = 1e-5
SAMPLES_PER_BLOCK_ROW = 40   # samples per Hankel block row: the LQ of 4i rows wants N ≫ 4i (10× here)
EXCITED_GAIN = 2.0   # ``excited_samples``: a stretch this much richer in the band than the first samples wins
EXCITED_MAX = 4      # ``excited_samples``: and a swept stretch grows to at most this many times the cap


@dataclass
class StabilisationDiagram:
    """Continuous-time poles s = ln(z)/Δt per model order and whether each is stable against the order before.

    Attributes
    ----------
    orders : list of int
        Model orders n_min..n_max.
    freq_hz, damping : list of numpy.ndarray
        Per order, one entry per pole pair or real pole (:func:`pole_modes`).
    stable : list of numpy.ndarray
        Per order, bool per pole: frequency within tol_f and damping within tol_z of the
        nearest pole of the order before.
    singular_values : numpy.ndarray
        Of L₃₂ (module docstring): the order's evidence.
    f_max : float
        Hz, top of the band the poles are trusted in.
    """

    orders: list[int]
    freq_hz: list[np.ndarray]
    damping: list[np.ndarray]
    stable: list[np.ndarray]
    singular_values: np.ndarray
    f_max: float

    def stable_modes(self, min_fraction: float = 0.4, tol_f: float = 0.01,
                     f_max: float | None = None) -> list[tuple[float, float]]:
        """Clusters of stable poles below ``f_max``, each found stable in at least ``min_fraction``
        of the orders from its first appearance to the top order.

        Parameters
        ----------
        min_fraction : float
            Share of the orders from a cluster's first to the top in which it must be stable
            (and at least two).
        tol_f : float
            Relative frequency span of one cluster.
        f_max : float, optional
            Hz; default the diagram's.

        Returns
        -------
        list of (float, float)
            Median frequency (Hz) and damping of each cluster, by frequency.
        """
        top = self.f_max if f_max is None else f_max
        pts = [(f, z, n) for n, fs, zs, st in zip(self.orders, self.freq_hz, self.damping, self.stable)
               for f, z, s in zip(fs, zs, st) if s and 0 < f < top]
        pts.sort()
        clusters: list[list[tuple[float, float, int]]] = []
        for p in pts:
            if clusters and p[0] - clusters[-1][-1][0] <= tol_f * p[0] / 2:
                clusters[-1].append(p)
            else:
                clusters.append([p])
        out = []
        for c in clusters:
            first = min(n for _, _, n in c)
            span = sum(1 for n in self.orders if n >= first)
            if len({n for _, _, n in c}) >= max(2, min_fraction * span):
                out.append((float(np.median([f for f, _, _ in c])), float(np.median([z for _, z, _ in c]))))
        return out


@dataclass
class SubspaceResult(StateSpaceMatrices):
    """A discrete model x⁺ = A x + B u, y = C x + D u at ``dt`` (:func:`po_moesp`), its integrators included.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        The model, the ``integrators`` z = 1 states last.
    dt : float
        Sample time, s: the decimated rate's.
    order : int
        Flexible/lag states, without the integrators.
    integrators : int
        z = 1 integrators put back (0, 1, 2).
    decimation : int
        Factor q, dt = q/fs.
    stabilisation : StabilisationDiagram
        Poles of every order.
    """

    dt: float
    order: int
    integrators: int
    decimation: int
    stabilisation: StabilisationDiagram


def decimation_factor(fs: float, f_top: float, ratio: float = 5.0) -> int:
    """Largest integer q with fs/q ≥ ratio · f_top (at least 1).

    Parameters
    ----------
    fs : float
        Sample rate, Hz.
    f_top : float
        Top of the band of interest, Hz.
    ratio : float
        Decimated rate over f_top.

    Returns
    -------
    int
    """
    return max(1, int(np.floor(fs / (ratio * f_top))))


@lru_cache(maxsize=16)
def _decimation_filter(q: int) -> np.ndarray:
    """``scipy.signal.decimate``'s FIR filter for factor q: ``firwin(20 q + 1, 1/q, window="hamming")``.

    The windowed sinc h[j] = sinc((j − 10 q)/q) w[j] / q, w the symmetric Hamming window,
    scaled to unit gain at DC (``firwin``'s ``scale``).
    """
    j = np.arange(20 * q + 1) - 10 * q
    h = np.sinc(j / q) * np.hamming(20 * q + 1)
    return h / h.sum()


def _fir_decimate(x: np.ndarray, h: np.ndarray, q: int) -> np.ndarray:
    """y[k] = Σ_j h[j] x[q k + c − j], c = (len(h) − 1)/2, x zero outside: the centred filter kept every q-th sample.

    ``scipy.signal.resample_poly(x, 1, q, window=h)``, by its q polyphase branches: with
    h_r[m] = h[q m + r] and x_b[n] = x[q n + b], y[k] = Σ_r (h_r ∗ x_{b_r})[k + a_r] where
    c − r = q a_r + b_r, so every product computed is one that is kept.
    """
    n = x.shape[-1]
    n_out = -(-n // q)
    c = (len(h) - 1) // 2
    lead = -(-c // q) * q                        # zeros before x, a multiple of q: x_b[n] = x[q n + b − lead]
    width = lead // q + n_out + (c + q) // q + 1  # branch samples that reach y[0..n_out)
    xp = np.zeros(x.shape[:-1] + (q * width,))
    xp[..., lead:lead + n] = x
    branches = np.ascontiguousarray(xp.reshape(-1, width, q).transpose(0, 2, 1))
    y = np.zeros((len(branches), n_out))
    for r in range(min(q, len(h))):
        a, b = divmod(c - r + lead, q)
        for row, xb in zip(y, branches[:, b]):
            row += np.convolve(xb, h[r::q])[a:a + n_out]
    return y.reshape(x.shape[:-1] + (n_out,))


def decimate(x: np.ndarray, q: int) -> np.ndarray:
    """x_d[k] = (h * x)[q k]: the rows of x low-pass filtered (FIR h, zero phase) and kept every q-th sample.

    ``scipy.signal.decimate(x, q, ftype="fir", zero_phase=True)`` (h: order 20 q, Hamming),
    in stages of at most 10 where q factors so (scipy's advice for large factors), each
    stage's filter designed once per factor.

    Parameters
    ----------
    x : numpy.ndarray
        Signals along the last axis.
    q : int
        Decimation factor (1: x unchanged).

    Returns
    -------
    numpy.ndarray
        ⌈N/q⌉ samples along the last axis.
    """
    x = np.asarray(x, float)
    while q > 1:
        step = next((s for s in range(10, 1, -1) if q % s == 0), q)
        x = _fir_decimate(x, _decimation_filter(step), step)
        q //= step
    return x


def prepare(pieces: Pieces, q: int, integrators: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Δ^k y[n] and u[n] decimated by q: each (u, y) record decimated and y differenced k = ``integrators`` times.

    u less its mean and y referred to its first sample before filtering; the filter's edge
    transients (30 decimated samples at each end) are dropped; a record left with no sample is
    dropped (the short remainder ``first_samples`` can leave of a split's last block).

    Parameters
    ----------
    pieces : sequence of (numpy.ndarray, numpy.ndarray)
        (u, y) records.
    q : int
        Decimation factor (:func:`decimation_factor`).
    integrators : int
        k, the z = 1 poles the difference cancels (module docstring).

    Returns
    -------
    list of (numpy.ndarray, numpy.ndarray)
        (u, Δ^k y) records at fs/q, k samples shorter.
    """
    out = []
    trim = 30 if q > 1 else 0
    for u, y in pieces:
        ud, yd = decimate(np.stack([np.asarray(u, float) - np.mean(u), np.asarray(y, float) - y[0]]), q)
        if trim:
            ud, yd = ud[trim:-trim], yd[trim:-trim]
        if integrators:
            ud, yd = ud[int(integrators):], np.diff(yd, n=int(integrators))
        if len(ud):
            out.append((ud, yd))
    return out


def first_samples(pieces: Pieces, n: int | None) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (u, y) records cut to their first n samples in all, dropping what is left.

    Parameters
    ----------
    pieces : sequence of (numpy.ndarray, numpy.ndarray)
        (u, y) records in order.
    n : int or None
        Samples kept in all; None keeps all.

    Returns
    -------
    list of (numpy.ndarray, numpy.ndarray)
    """
    if n is None:
        return list(pieces)
    out = []
    for u, y in pieces:
        if n <= 0:
            break
        out.append((u[:n], y[:n]))
        n -= len(u)
    return out


def excited_samples(pieces: Pieces, n: int | None, fs: float, band: tuple[float, float]
                    ) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (u, y) records cut to about n samples in all, from where the input has the most power
    in ``band`` (Hz): ``first_samples`` unless those give the band less than 1/EXCITED_GAIN of
    the in-band input energy the richest stretches hold. A swept sine's first samples hold only
    the bottom of its sweep, and a subspace rung capped to them never saw the band it owns
    (its noise poles there gave dsn34 on a chirp an 8.6 Hz start mode for the BIC to remove);
    stationary input keeps its first samples.

    Energy is counted per block of four periods of the band's lower edge (one DFT each). Each
    record's richest run of blocks (n samples at most) is its stretch, and the stretches are
    taken richest per sample first until n samples. Each is then grown over the neighbouring
    blocks that hold half its mean in-band energy, up to EXCITED_MAX n samples in all: n samples
    of a sweep cover a narrow part of the band, to which the subspace fit gave a pole at the
    sweep's frequency (dsn70 on a chirp: 11.0 Hz, ζ 0.02).

    Parameters
    ----------
    pieces : sequence of (numpy.ndarray, numpy.ndarray)
        (u, y) records at ``fs``.
    n : int or None
        Samples wanted in all; None (or at least all of them) returns every record whole.
    fs : float
        Sample rate, Hz.
    band : (float, float)
        Hz, the band whose excitation counts.

    Returns
    -------
    list of (numpy.ndarray, numpy.ndarray)
        The stretches, in record order.
    """
    if n is None or sum(len(u) for u, _ in pieces) <= n:
        return list(pieces)
    blk = max(8, int(np.ceil(4 * fs / max(band[0], 1e-9))))
    f = np.fft.rfftfreq(blk, 1 / fs)
    lines = (f >= band[0]) & (f <= band[1])
    stretches, first, left, energy = [], 0.0, n, {}   # (energy per sample, record, first block, blocks)
    for r, (u, _) in enumerate(pieces):
        nb, share = len(u) // blk, min(len(u), max(left, 0))     # share: first_samples' part of it
        left -= len(u)
        if nb == 0 or not lines.any():
            continue
        U = np.fft.rfft(np.reshape(np.asarray(u[:nb * blk], float), (nb, blk)), axis=1)[:, lines]
        energy[r] = np.sum(U.real ** 2 + U.imag ** 2, axis=1)
        e = np.concatenate([[0.0], np.cumsum(energy[r])])
        first += e[min(nb, share // blk)]
        w = min(nb, max(1, n // blk))
        run = e[w:] - e[:-w]
        k = int(np.argmax(run))
        stretches.append((run[k] / (w * blk), r, k, w))
    out, left, best = [], n, 0.0
    for dens, r, k, w in sorted(stretches, key=lambda t: -t[0]):
        if left <= 0:
            break
        w = min(w, -(-left // blk))
        out.append([r, k, w])
        best += dens * w * blk
        left -= w * blk
    if not out or best <= EXCITED_GAIN * first:
        return first_samples(pieces, n)
    # a swept input: each stretch grown to sweep the whole band (docstring)
    extra = (EXCITED_MAX - 1) * n // blk
    for o in out:
        r, k, w = o
        e, lo, hi = energy[r], k, k + w
        floor = 0.5 * np.mean(e[lo:hi])
        while extra > 0 and (lo > 0 and e[lo - 1] >= floor or hi < len(e) and e[hi] >= floor):
            if lo > 0 and e[lo - 1] >= floor and (hi >= len(e) or e[lo - 1] >= e[hi]):
                lo -= 1
            else:
                hi += 1
            extra -= 1
        o[1], o[2] = lo, hi - lo
    return [(pieces[r][0][k * blk:(k + w) * blk], pieces[r][1][k * blk:(k + w) * blk]) for r, k, w in sorted(out)]


def hankel_r_factor(pieces: Sequence[tuple[np.ndarray, np.ndarray]], i: int) -> np.ndarray:
    """R (4i × 4i, upper triangular) with RᵀR = HHᵀ + δ D², H = [U_f; U_p; Y_p; Y_f] the block
    Hankel matrix and D² its rows' squared norms: the transpose of the L of the LQ
    factorisation of [H, √δ D], up to the signs of its rows, δ = RIDGE_RCOND².

    Column k of H (one per window of 2i samples of a record, the records side by side) is
    [u[k+i:k+2i]; u[k:k+i]; y[k:k+i]; y[k+i:k+2i]]; records shorter than 6i are left out.

    By the Cholesky factor of the Gram matrix HHᵀ (accumulated chunk by chunk, its rows scaled
    to unit norm), one matrix product where a QR of Hᵀ takes Householder sweeps (an order of
    magnitude slower at i = 32). Squaring H squares its condition number: a singular value σ of H comes out with
    an absolute error ≈ ε σ_max²/σ, and an input band-limited well below the Nyquist
    frequency (the first rung: 2× decimation of a 20 Hz excitation) leaves directions with σ
    at rounding level, whose pivots then amplify that error into every later row. The ridge δ
    bounds every pivot below by √δ σ_max: directions of H above RIDGE_RCOND σ_max are kept to a
    relative error (RIDGE_RCOND/σ)², those below it — no excitation the data can tell from
    rounding and noise — are damped, as a truncated rank would drop them (Tikhonov: the
    exact LQ of H with the rows √δ D appended, so the factor is that of a well-posed matrix).

    Parameters
    ----------
    pieces : sequence of (numpy.ndarray, numpy.ndarray)
        (u, y) records: one input and one output, or u N × m and y N × p.
    i : int
        Block rows of each of U_f, U_p, Y_p, Y_f.

    Returns
    -------
    numpy.ndarray
        R, (2i(m + p), 2i(m + p)): 4i × 4i for one input and one output.

    Raises
    ------
    IdentificationError
        When no record has 6i samples.
    """
    first = pieces[0] if len(pieces) else (np.zeros(0), np.zeros(0))
    m, p = (1 if np.ndim(x) == 1 else np.shape(x)[1] for x in first)
    G = np.zeros((2 * i * (m + p), 2 * i * (m + p)))
    for block in _hankel_chunks(pieces, i):
        G += block.T @ block
    if not G.any():
        raise IdentificationError(f"too few samples for subspace identification with {i} block rows")
    scale = np.sqrt(np.diag(G))
    scale[scale == 0] = 1.0
    Gs = G / np.outer(scale, scale)
    Gs[np.diag_indices_from(Gs)] += RIDGE_RCOND ** 2
    return linalg.cholesky(Gs, lower=False, check_finite=False) * scale


def _hankel_chunks(pieces: Sequence[tuple[np.ndarray, np.ndarray]], i: int):
    """Rows of Hᵀ = [U_f; U_p; Y_p; Y_f]ᵀ, _CHUNK at a time (records shorter than 6i skipped);
    with several channels (u N × m, y N × p) each block row stacks them by time, then channel
    (``antid.identification.mimosubspace``)."""
    for u, y in pieces:
        if len(u) < 2 * i + 4 * i:
            continue
        Wu = sliding_window_view(np.reshape(u, (len(u), -1)), 2 * i, axis=0)     # (K, m, 2i)
        Wy = sliding_window_view(np.reshape(y, (len(y), -1)), 2 * i, axis=0)
        for a in range(0, len(Wu), _CHUNK):
            wu, wy = Wu[a:a + _CHUNK], Wy[a:a + _CHUNK]
            K = len(wu)

            def block(w, lo, hi, K=K):
                return w[:, :, lo:hi].transpose(0, 2, 1).reshape(K, -1)      # time-major: t, then channel

            yield np.hstack([block(wu, i, 2 * i), block(wu, 0, i), block(wy, 0, i), block(wy, i, 2 * i)])


def _ac(U1: np.ndarray, s: np.ndarray, n: int, stable: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """C = Γ[0], A from Γ↓ = Γ↑ A; ``stable``: Γ A = [Γ↓; 0] instead, whose solution has every
    pole inside the unit circle (Maciejowski 1995)."""
    G = U1[:, :n] * np.sqrt(s[:n])
    if stable:
        A = linalg.lstsq(G, np.vstack([G[1:], np.zeros((1, n))]), check_finite=False)[0]
    else:
        A = linalg.lstsq(G[:-1], G[1:], check_finite=False)[0]
    return A, G[:1]


def pole_modes(A: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """f = |s|/2π and ζ = −Re s/|s| of the continuous poles s = ln(z)/dt of A, one per conjugate pair.

    Parameters
    ----------
    A : numpy.ndarray
        Discrete state matrix.
    dt : float
        Its sample time, s.

    Returns
    -------
    f : numpy.ndarray
        Hz; 0 for a real pole.
    zeta : numpy.ndarray
        Damping ratio (1 at s = 0).
    """
    z = np.linalg.eigvals(A)      # numpy's: less overhead for the diagram's ~30 small matrices a rung
    z = z[z.imag >= 0]
    s = np.log(z.astype(complex)) / dt
    w = np.abs(s)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(w > 0, -s.real / w, 1.0)
    f = np.where(np.abs(z.imag) > 0, w / (2 * np.pi), 0.0)
    return f, zeta


def _stable_flags(f, z, fp, zp, tol_f, tol_z):
    """Whether each mode (f, z) of an order is stable against the nearest mode of the order before
    (fp, zp): frequency within tol_f and damping within tol_z (relative), for 0 < ζ < 0.5."""
    if len(fp) == 0:
        return np.zeros(len(f), bool)
    j = np.argmin(np.abs(fp[None, :] - f[:, None]), axis=1)
    return ((f > 0) & (z > 0) & (z < 0.5) & (np.abs(fp[j] - f) <= tol_f * f)
            & (np.abs(zp[j] - z) <= tol_z * z))


def estimate_bd(pieces: Pieces, A: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """B, D by least squares: y = Φ B + D u + C Aᵏ x₀, each record its own initial state x₀.

    Φ[k] = C (zI − A)⁻¹ e_j u, simulated as the transposed system x̃⁺ = Aᵀ x̃ + Cᵀ u
    (``antid.lti.simulate_discrete``: exact also for the near-repeated poles where an
    eigenbasis would be ill-conditioned); Ψ[k] = C Aᵏ, the free response, likewise, cut once
    it is negligible. A record's x₀ columns touch only its rows, so they are projected out
    record by record (Frisch–Waugh–Lovell: the same B, D as the joint least squares, without
    its n columns per record) and B, D solve the stacked projected rows.

    Parameters
    ----------
    pieces : sequence of (numpy.ndarray, numpy.ndarray)
        (u, y) records, one input and one output.
    A : numpy.ndarray
        (n, n) state matrix.
    C : numpy.ndarray
        (1, n) output matrix.

    Returns
    -------
    B : numpy.ndarray
        (n, 1).
    D : numpy.ndarray
        (1, 1).
    """
    n = A.shape[0]
    X, Y = [], []
    for u, y in pieces:
        Phi = simulate_discrete(A.T, C.reshape(n, 1), np.eye(n), np.zeros((n, 1)), u)
        K = min(len(u), 20 * n + 200)                 # C Aᵏ decays: stop once negligible
        Psi = simulate_discrete(A.T, np.zeros((n, 1)), np.eye(n), np.zeros((n, 1)), np.zeros((K, 1)), C.ravel())
        W, sv, _ = linalg.svd(Psi, full_matrices=False, check_finite=False)
        W = W[:, sv > sv[0] * max(Psi.shape) * np.finfo(float).eps] if len(sv) and sv[0] > 0 else W[:, :0]
        Xs = np.hstack([Phi, u[:, None]])
        Xs[:K] -= W @ (W.T @ Xs[:K])      # y needs no projection: the projected columns are ⊥ W
        X.append(Xs)
        Y.append(np.asarray(y, float))
    theta = linalg.lstsq(np.vstack(X), np.concatenate(Y), check_finite=False)[0]
    return theta[:n, None], theta[n:n + 1, None]


def reflect_unstable_poles(A: np.ndarray) -> np.ndarray | None:
    """A = V Λ V⁻¹ with every pole |λ| ≥ 1 replaced by 0.999/λ̄ (same frequency, damping sign flipped).

    A u → Δ^k y model has no such pole (the integrators are removed), and simulating one for
    B, D diverges to inf (LAPACK then stops with "SVD did not converge").

    The reflection is done on the eigendecomposition when it is well conditioned. Near a
    repeated pole (a Jordan block, e.g. an integrator left in the data when ``integrators`` is
    too small) V is nearly singular and V Λ V⁻¹ is not A: then the shift-invariance least
    squares is solved again with a zero block appended to Γ↓, which is stable by construction
    (Maciejowski, "Guaranteed stability with subspace methods", Syst. Control Lett. 1995):
    None is returned for the caller to do so.

    Parameters
    ----------
    A : numpy.ndarray
        Discrete state matrix.

    Returns
    -------
    numpy.ndarray or None
        A itself when every pole is inside the unit circle, else the reflected matrix
        (real, every pole inside), or None where the eigendecomposition cannot be trusted.
    """
    lam, V = linalg.eig(A)
    out = np.abs(lam) >= 1
    if not np.any(out):
        return A
    if np.linalg.cond(V) < 1e6:
        # conjugate pairs are reflected together: a pair straddling |z| = 1 by rounding stays a pair
        partner = np.array([np.argmin(np.abs(lam - np.conj(x))) for x in lam])
        lam = np.where(out | out[partner], 0.999 / np.conj(lam), lam)
        As = np.real(V @ np.diag(lam) @ linalg.inv(V))
        if np.max(np.abs(linalg.eigvals(As))) < 1:
            return As
    return None


def augment_integrator(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A_aug = [[A, 0], [C, 1]], B_aug = [B; D], C_aug = [C, 1], D_aug = D: a u → Δy model's integrator put back.

    With x_I[k] = y[k−1] the augmented model's output is y (module docstring).

    Parameters
    ----------
    A, B, C, D : numpy.ndarray
        The u → Δy model (one output).

    Returns
    -------
    (A_aug, B_aug, C_aug, D_aug) : tuple of numpy.ndarray
        The u → y model, the integrator's state last.
    """
    n = A.shape[0]
    Aa = np.block([[A, np.zeros((n, 1))], [C, np.ones((1, 1))]])
    Ba = np.vstack([B, D])
    Ca = np.hstack([C, np.ones((1, 1))])
    return Aa, Ba, Ca, D.copy()


def po_moesp(pieces: Pieces, fs: float, *, f_top: float, order: int | None = None,
          n_max: int = 30, n_min: int = 2, integrators: int = 1, block_rows: int | None = None,
          tol_f: float = 0.01, tol_z: float = 0.1, max_samples: int | None = 100_000,
          excited_band: tuple[float, float] | None = None,
          progress: Callable[[float, str], None] | None = None) -> SubspaceResult:
    """Γ = U₁ S₁^{1/2} from the SVD of L₃₂, C = Γ[0], A = Γ↑⁺ Γ↓ (PO-MOESP) on decimated data, and the
    stabilisation diagram over orders n_min..n_max.

    Parameters
    ----------
    pieces : sequence of (numpy.ndarray, numpy.ndarray)
        (u, y) records at ``fs`` (several segments or logs of one axis).
    fs : float
        Sample rate, Hz.
    f_top : float
        Hz, top of the band of interest; decimation brings fs to about 5 f_top.
    order : int, optional
        Force the model order (states without the integrator); default automatic: the
        smallest order whose poles contain every stable mode of the diagram.
    n_max, n_min : int
        Orders of the diagram; n_max is an upper bound (below).
    integrators : int
        Number k of z = 1 integrators (0, 1, 2; a bool counts as 0/1): identify u → Δ^k y
        and augment k times (module docstring); 0 identifies u → y as it is.
    block_rows : int, optional
        Block rows i (default n_max + 6). Both it and n_max are upper bounds:
        i ≤ N / SAMPLES_PER_BLOCK_ROW for N decimated samples, n_max ≤ i − 1 (but ≥ ``order``).
    tol_f, tol_z : float
        Relative frequency and damping change for a pole to count as stable.
    max_samples : int or None
        Use at most this many decimated samples (the first ones): poles for a start need
        minutes, not hours, of data, and the cost is O(N i²).
    excited_band : (float, float), optional
        Hz; with it the capped samples are those where the input has the most power in this
        band (``excited_samples``: a chirp's stretch that sweeps it, which may grow to
        EXCITED_MAX × the cap).
    progress : callable, optional
        ``(fraction, message)`` callback.

    Returns
    -------
    SubspaceResult
        The model at dt = q / fs and its diagram.

    Raises
    ------
    IdentificationError
        With fewer than SAMPLES_PER_BLOCK_ROW · (order + 1) decimated samples.

    References
    ----------
    M. Verhaegen, "Identification of the deterministic part of MIMO state space models given
    in innovations form from input-output data", Automatica 30 (1994) 61-74. J. M. Maciejowski,
    "Guaranteed stability with subspace methods", Systems & Control Letters 26 (1995) 153-156.
    """
    q = decimation_factor(fs, f_top)
    cap = None if max_samples is None else max_samples * q
    capped = first_samples(pieces, cap) if excited_band is None else excited_samples(pieces, cap, fs, excited_band)
    data = prepare(capped, q, integrators)
    dt = q / fs
    top = max(n_max, order or 0)
    i = block_rows or top + 6
    nsamp = sum(len(u) for u, _ in data)
    # block rows and top order shrink to the data (i ≤ N/SAMPLES_PER_BLOCK_ROW, i ≥ order + 1):
    # a short record gets a smaller diagram instead of none
    need = (order or n_min) + 1
    if nsamp < SAMPLES_PER_BLOCK_ROW * need:
        raise IdentificationError(f"too few samples for order {order or n_min}: {nsamp} after decimation by {q}, "
                                  f"need {SAMPLES_PER_BLOCK_ROW * need}")
    i = min(i, nsamp // SAMPLES_PER_BLOCK_ROW)
    top = max(order or 0, min(top, i - 1))
    R = hankel_r_factor(data, i)
    L = R.T
    L32 = L[3 * i:, i:3 * i]
    U1, s, _ = linalg.svd(L32, full_matrices=False, check_finite=False)
    if progress:
        progress(0.5, "subspace: stabilisation diagram")
    orders = list(range(n_min, top + 1))
    # the shift-invariance least squares of every order from one QR (``_ac`` per order gives
    # the same poles): with U1↑ = Q R, order n's A is similar to R_n⁻¹ (Qᵀ U1↓)_n, R_n and
    # (Qᵀ U1↓)_n the leading n × n blocks (the scaling by S^{1/2} changes no eigenvalue)
    Q, Rw = linalg.qr(U1[:-1, :top], mode="economic", check_finite=False)
    M = Q.T @ U1[1:, :top]
    fs_, zs_, st_ = [], [], []
    for n in orders:
        f, z = pole_modes(linalg.solve_triangular(Rw[:n, :n], M[:n, :n], check_finite=False), dt)
        st_.append(_stable_flags(f, z, fs_[-1] if fs_ else np.array([]), zs_[-1] if zs_ else np.array([]),
                                 tol_f, tol_z))
        fs_.append(f)
        zs_.append(z)
    diag = StabilisationDiagram(orders, fs_, zs_, st_, s, f_max=min(f_top, 0.45 / dt))
    n = order if order is not None else _auto_order(diag, tol_f)
    A, C = _ac(U1, s, n)
    A = reflect_unstable_poles(A)
    if A is None:
        A = _ac(U1, s, n, stable=True)[0]
    B, D = estimate_bd(data, A, C)
    for _ in range(int(integrators)):
        A, B, C, D = augment_integrator(A, B, C, D)
    return SubspaceResult(A, B, C, D, dt, n, int(integrators), q, diag)


def _auto_order(diag: StabilisationDiagram, tol_f: float) -> int:
    """Smallest order whose poles include every stable mode (within 2 tol_f in frequency) and
    that has room for them plus two real poles (2 per mode + 2)."""
    modes = diag.stable_modes(tol_f=tol_f)
    for n, f in zip(diag.orders, diag.freq_hz):
        if n >= 2 * len(modes) + 2 and all(np.any(np.abs(f - fm) <= 2 * tol_f * fm) for fm, _ in modes):
            return n
    return diag.orders[-1]
