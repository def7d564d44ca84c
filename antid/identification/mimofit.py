"""Frequency-domain maximum-likelihood refinement of a modal model with m inputs and p outputs.

The single-channel model of ``antid.identification.refine`` with poles common to every
element (antenna-model.md 2.33–2.42, after ZOH): output o of record s obeys, on its
full-record DFT lines z_k,

    Y_o,s(k) = Σ_i G_oi(z_k) U_i,s(k) + T_o,s(z_k) + V_o,s(k),
    G_oi(z) = D_oi + Σ_{l ≤ n_I,o} k_oil/(z − 1)^l + Σ_j (b_oij1 z + b_oij0)/den_j(z) + Σ_r c_oir/(z − p_r),

one basis (``refine.modal_basis``) per output (its own integrators n_I,o: an encoder
integrates a rate command, a tachometer does not), the poles (f_j, ζ_j, a_r) shared, the
numerators free per element, and the transient T_o,s in the same basis. At fixed poles
each output is a linear least squares in its coefficients (the inputs' columns side by
side, so inputs excited together are separated by the fit itself, as the H1 estimator
separates them with S_uu⁻¹); variable projection solves them inside the residual and a
Levenberg–Marquardt (``antid.identification.levmar``) moves only the log-poles. Each output's
lines are weighted by their own noise σ_o (local polynomial method with all the inputs,
``antid.identification.frf.lpm_noise_var``), so the cost is χ²-scaled over every element.

Uncertainty, order selection (BIC = cost/σ̂₀² + P ln 2L, modes pruned while it falls and
added at the largest excess of residual power) and the Wald intervals in ln f, ln ζ are
those of ``antid.identification.refine``.

Mode shapes: a mode's numerators give its residue matrix at the discrete pole λ,
R_oi = (b_oi1 λ + b_oi0)/(λ − λ̄); a structural mode has R = ψ Lᵀ of rank one (shape ×
participation; the ZOH scales the participation, not the shape). The delivered state space
realises each mode by two states with the rank-one part of R (its leading singular pair),
each real pole by one, the integrators by a chain per output, and the transfer function's
direct term D; ``rank_one_loss`` says how much of the numerators that drops.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg, special
from scipy.ndimage import uniform_filter1d

from antid.errors import IdentificationError
from antid.identification.greybox import Z95
from antid.identification.levmar import levenberg_marquardt
from antid.identification.refine import (
    FTOL,
    RATE_MAX_DT,
    RATE_MIN,
    TRIAL_HOPELESS,
    TRIAL_NFEV,
    ZETA_MIN,
    bic,
    bic_cost,
    modal_basis,
    mode_intervals,
    mode_resolved,
    pole_derivatives,
    wald_intervals,
)
from antid.threads import one_blas_thread
from fieldlogs.progress import Progress, report

OUTPUT_THREADS = 2     # threads over the outputs' least squares (the machines antid runs on have 2+ cores)
MAX_ADD = 3            # modes added at residual excesses, at most
F_MAX_NYQUIST = 0.9     # MimoProblem.f_max
RIDGE = 1e-13          # _OutputSolve: on the unit-diagonal Grams, below any direction the data carry
# relative cost change that ends a fit inside the selection: the cost is χ²-scaled over ~10⁴ lines,
# so 10⁻⁴ of it is about one cost unit, below the BIC's ln(2L) per parameter; the chosen model is polished to FTOL
SELECT_FTOL = 1e-4
PRUNE_TRIALS = 3       # removals refitted per pruning step (the cheapest by the held-poles cost)
EXCESS = 3.0           # smoothed residual power over its median that marks a missing mode


@dataclass
class MimoLines:
    """Full-record DFT lines of one record with m inputs and p outputs.

    Attributes
    ----------
    z : numpy.ndarray
        e^{jω_kΔt}, (L,).
    f : numpy.ndarray
        Hz, (L,).
    U : numpy.ndarray
        (L, m) input lines.
    Y : numpy.ndarray
        (L, p) output lines.
    sigma : numpy.ndarray
        (L, p) noise standard deviation of each output line.
    """

    z: np.ndarray
    f: np.ndarray
    U: np.ndarray
    Y: np.ndarray
    sigma: np.ndarray


@dataclass
class MimoFit:
    """The refined m × p modal model: shared poles, each element's numerators, intervals.

    Attributes
    ----------
    dt : float
        Sample time, s.
    freq_hz, damping : numpy.ndarray
        The modes, by frequency.
    real_rates : numpy.ndarray
        Real poles' rates a_r (1/s).
    integrators : list of int
        n_I,o per output.
    theta : list of numpy.ndarray
        Per output, its G coefficients (basis columns × inputs).
    ci_freq, ci_damping : numpy.ndarray
        (modes, 2) 95 % intervals.
    cost : float
        χ²-scaled cost.
    n_lines : int
        Complex lines over every output.
    n_params : int
        Real parameters (poles, numerators, transients).
    history : list of str
        The selection's steps.
    n_inputs : int
        m.
    residue_var : numpy.ndarray, optional
        (modes, p, m): variance of each residue entry (the numerators' least-squares
        covariance at the fitted poles), for :meth:`mode_parts`.
    real_var : numpy.ndarray, optional
        (real poles, p, m): likewise for the real poles' coefficients (:meth:`real_parts`).
    rigid_var : list, optional
        Per output, (n_I,o, m): likewise for the integrator coefficients (:meth:`rigid_parts`).
    lines : list of MimoLines, optional
        The lines fitted, for the cost of leaving a residue's part out of the realisation
        (:meth:`mode_parts` with ``realise``).
    s2 : float, optional
        σ̂², the fit's residual variance (cost / degrees of freedom) that scales that cost.
    """

    dt: float
    freq_hz: np.ndarray
    damping: np.ndarray
    real_rates: np.ndarray
    integrators: list[int]
    theta: list[np.ndarray]
    ci_freq: np.ndarray
    ci_damping: np.ndarray
    cost: float
    n_lines: int
    n_params: int
    n_inputs: int
    history: list[str] = field(default_factory=list)
    residue_var: np.ndarray | None = None
    real_var: np.ndarray | None = None
    rigid_var: list | None = None
    lines: list | None = field(default=None, repr=False)
    s2: float | None = None

    def coefficients(self, o: int) -> np.ndarray:
        """Output o's G coefficients as (basis columns, inputs)."""
        return self.theta[o].reshape(-1, self.n_inputs)

    def response(self, f_hz: np.ndarray) -> np.ndarray:
        """G(e^{j2πfΔt}) with free numerators, [frequency, output, input].

        Parameters
        ----------
        f_hz : array_like
            Hz.

        Returns
        -------
        numpy.ndarray
        """
        z = np.exp(2j * np.pi * np.asarray(f_hz, float) * self.dt)
        return np.stack([modal_basis(z, self.freq_hz, self.damping, self.real_rates, self.dt, nI)
                         @ self.coefficients(o) for o, nI in enumerate(self.integrators)], axis=1)

    def residues(self) -> np.ndarray:
        """(modes, p, m) complex residue matrices R at the discrete poles λ = e^{s Δt} (module docstring)."""
        lam = _discrete_poles(self.freq_hz, self.damping, self.dt)
        R = np.empty((len(lam), len(self.integrators), self.n_inputs), complex)
        for o, nI in enumerate(self.integrators):
            c = self.coefficients(o)
            b1, b0 = c[1 + nI:1 + nI + 2 * len(lam):2], c[2 + nI:2 + nI + 2 * len(lam):2]
            R[:, o, :] = (b1 * lam[:, None] + b0) / (lam - lam.conj())[:, None]
        return R

    def mode_parts(self, realise: bool = False) -> list[list[tuple[np.ndarray, np.ndarray]]]:
        """Each mode's residue as a sum of r rank-one parts ψ Lᵀ (ψ's largest entry 1), r the
        smallest rank the residue's noise allows (:func:`rank_parts`).

        Two questions, two measures of what a left-out part costs. The mode table asks which
        shapes the data resolve, each part on its own: the remainder against its entries'
        variances. The realisation (``realise``) asks which parts the response needs: the rise
        of the fitted cost if the remainder is left out of the model as it stands (Σ over the
        lines of |ΔG U|²/σ², over σ̂²), with the other poles' residues held. Heavily damped
        poles close together have residues whose variances are large only because they trade
        off against each other; their second parts look like noise one at a time, yet left
        out they move the response far above its noise where it is small (the two-axis
        loop's cross-couplings at 15–20 Hz, 5 dB off).

        Parameters
        ----------
        realise : bool
            Rank by the cost in the response (needs ``lines``), not by the residue's variance.

        Returns
        -------
        list of list of (numpy.ndarray, numpy.ndarray)
            Per mode, its parts (ψ (p,), L (m,)) at the discrete pole, largest first.
        """
        var = self.residue_var
        lam = _discrete_poles(self.freq_hz, self.damping, self.dt)
        return [rank_parts(R, None if var is None else var[j], True, self.n_lines,
                           cost=self._left_out_cost(lam[j], True) if realise else None)
                for j, R in enumerate(self.residues())]

    def shape_intervals(self, j: int) -> list[list[float]] | None:
        r"""95 % intervals of the magnitudes |ψ_o| of mode j's shape (its residue's leading singular
        vector, largest entry 1), from the residue's variances; None without them.

        The delta method on the map R ↦ |ψ_o|: its derivative along the real and imaginary part of
        every entry R_oi (central differences of the normalised leading singular vector, step
        10⁻⁶ of ‖R‖), each part carrying half of var(R_oi); the entries are taken independent.
        |ψ_o| ± 1.96 σ, below clipped at 0; the reference entry is [1, 1] by the normalisation.

        Parameters
        ----------
        j : int
            The mode (the order of ``freq_hz``).

        Returns
        -------
        list of [float, float] or None
            Per output.
        """
        if self.residue_var is None:
            return None
        R = self.residues()[j]
        ref = int(np.argmax(np.abs(linalg.svd(R)[0][:, 0])))

        def magnitudes(X: np.ndarray) -> np.ndarray:
            u = linalg.svd(X)[0][:, 0]
            return np.abs(u / u[ref])

        h = 1e-6 * linalg.norm(R)
        var = np.zeros(R.shape[0])
        for (o, i), v in np.ndenumerate(self.residue_var[j]):
            for step in (h, 1j * h):
                E = np.zeros_like(R)
                E[o, i] = step
                d = (magnitudes(R + E) - magnitudes(R - E)) / (2 * h)
                var += d ** 2 * v / 2
        psi = magnitudes(R)
        var[ref] = 0.0                  # 1 by the normalisation (what remains is rounding)
        half = Z95 * np.sqrt(var)
        return [[float(max(x - w, 0.0)), float(x + w)] for x, w in zip(psi, half)]

    def real_parts(self, realise: bool = False) -> list[list[tuple[np.ndarray, np.ndarray]]]:
        """Each real pole's (real) residue matrix in rank-one parts, as :meth:`mode_parts`."""
        M = len(self.freq_hz)
        out = []
        for r, pr in enumerate(np.exp(-self.real_rates * self.dt)):
            R = np.array([self.coefficients(o)[1 + nI + 2 * M + r] for o, nI in enumerate(self.integrators)])
            out.append(rank_parts(R, None if self.real_var is None else self.real_var[r], False, self.n_lines,
                                  cost=self._left_out_cost(pr, False) if realise else None))
        return out

    def _left_out_cost(self, pole: complex, pair: bool):
        """left ↦ Σ_lines Σ_o |(ΔG U)_o / σ_o|² / σ̂², ΔG = left/(z − λ) (+ its conjugate pole's
        term for a pair): the cost of the model without the residue part ``left``; None
        without the lines (:meth:`mode_parts`)."""
        if self.lines is None or not self.s2:
            return None

        def cost(left: np.ndarray) -> float:
            total = 0.0
            for d in self.lines:
                zc = d.z[:, None, None]
                G = left / (zc - pole) + (np.conj(left) / (zc - np.conj(pole)) if pair else 0.0)
                dY = np.einsum("lpm,lm->lp", G, d.U) / d.sigma
                total += float(np.sum(dY.real ** 2 + dY.imag ** 2))
            return total / self.s2
        return cost

    def rigid_parts(self) -> list[tuple[int, list[tuple[np.ndarray, np.ndarray]]]]:
        """The rigid body: for the outputs of each integrator count n_I, the coefficients
        [K_1; …; K_nI] of 1/(z − 1)^l stacked (one residue matrix of the z = 1 pole's Jordan
        chain), in rank-one parts as :meth:`mode_parts` (a rigid body seen by every output is
        of rank one: one chain of n_I states, not one per output).

        Returns
        -------
        list of (int, list of (numpy.ndarray, numpy.ndarray))
            (n_I, parts): ψ over the stacked rows (level 1's outputs, then level 2's), L over the inputs.
        """
        out = []
        for nI in sorted({q for q in self.integrators if q}):
            rows = [o for o, q in enumerate(self.integrators) if q == nI]
            K = np.vstack([[self.coefficients(o)[lev] for o in rows] for lev in range(1, nI + 1)])
            var = None
            if self.rigid_var is not None:
                var = np.vstack([[self.rigid_var[o][lev - 1] for o in rows] for lev in range(1, nI + 1)])
            out.append((nI, rank_parts(K, var, False, self.n_lines)))
        return out

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """Discrete (A, B, C, D): the rigid body's chains (:meth:`rigid_parts`), each mode's rank-one parts
        (:meth:`mode_parts` with ``realise``: those the response needs, two states each), the real
        poles' (likewise), D; and the loss.

        Returns
        -------
        (A, B, C, D, loss) : tuple
            ``loss``: ‖R − Σ ψLᵀ‖/‖R‖ over all modes (0 for residues of the rank kept).
        """
        p, m = len(self.integrators), self.n_inputs
        lam = _discrete_poles(self.freq_hz, self.damping, self.dt)
        rates = np.exp(-self.real_rates * self.dt)
        parts = self.mode_parts(realise=True)
        real_parts = self.real_parts(realise=True)
        rigid = self.rigid_parts()
        n = (sum(k * len(pt) for k, pt in rigid) + 2 * sum(len(pt) for pt in parts)
             + sum(len(pt) for pt in real_parts))
        A, B, C, D = np.zeros((n, n)), np.zeros((n, m)), np.zeros((p, n)), np.zeros((p, m))
        for o in range(p):
            D[o] = self.coefficients(o)[0]
        k = 0
        for nI, pt in rigid:
            rows = [o for o, q in enumerate(self.integrators) if q == nI]
            # a chain ξ_1⁺ = ξ_1 + L u, ξ_l⁺ = ξ_l + ξ_{l−1}: ξ_l = L u/(z − 1)^l, seen by ψ's level-l rows
            for psi, L in pt:
                for j in range(nI):
                    A[k + j, k + j] = 1.0
                    if j:
                        A[k + j, k + j - 1] = 1.0
                    C[rows, k + j] = psi[j * len(rows):(j + 1) * len(rows)]
                B[k] = L
                k += nI
        num, den = 0.0, 0.0
        for lj, R, pt in zip(lam, self.residues(), parts):
            num += linalg.norm(R - sum(np.outer(psi, L) for psi, L in pt)) ** 2
            den += linalg.norm(R) ** 2
            for psi, L in pt:
                s = slice(k, k + 2)
                # ξ⁺ = λξ + Lᵀu, y = ψξ + conj(ψξ), in the real coordinates (Re ξ, Im ξ)
                A[s, s] = [[lj.real, -lj.imag], [lj.imag, lj.real]]
                B[s] = [L.real, L.imag]
                C[:, s] = np.column_stack([2 * psi.real, -2 * psi.imag])
                k += 2
        for pr, pt in zip(rates, real_parts):
            for psi, L in pt:
                A[k, k], B[k], C[:, k] = pr, L, psi
                k += 1
        return A, B, C, D, float(np.sqrt(num / den)) if den else 0.0


def rank_parts(R: np.ndarray, var: np.ndarray | None, complex_: bool = True, n_lines: int = 1,
               cost: Callable[[np.ndarray], float] | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """R as Σ_k ψ_k L_kᵀ over its leading singular pairs, as many as the data support.

    Rank r is kept when the remainder's χ² = Σ |R − R_r|²/var(R) (R_r the SVD truncated to r)
    is below what one more rank-one part must explain to pay for itself by the selection's
    criterion (BIC: ln 2L per real parameter, 2L the real residuals; a part adds
    (p − r) + (m − r) − 1 dimensions, ×2 complex), and at least below the 99.9 % point of χ²
    with (p − r)(m − r) dimensions (×2 complex) of noise alone. A structural mode's residue is
    of rank one; two modes at one frequency (two identical axes) sum to rank two; a remainder
    of model error alone (a heavily damped pole close by) does not pay for a part. Without
    ``var``, rank one.

    Parameters
    ----------
    R : numpy.ndarray
        (p, m) residue matrix.
    var : numpy.ndarray or None
        (p, m) variance of each entry.
    complex_ : bool
        Whether R is complex (a mode) or real (a real pole).
    n_lines : int
        L, the complex lines fitted (for the BIC's ln 2L).
    cost : callable, optional
        remainder ↦ its χ², in place of Σ |R − R_r|²/var (``MimoFit.mode_parts``).

    Returns
    -------
    list of (numpy.ndarray, numpy.ndarray)
        (ψ (p,), L (m,)) with ψ's largest entry exactly 1.

    Examples
    --------
    >>> import numpy as np
    >>> from antid.identification.mimofit import rank_parts
    >>> R = np.outer([1.0, -0.5], [0.2, 0.1]) + 0j
    >>> parts = rank_parts(R, np.full((2, 2), 1e-6))
    >>> [(np.round(psi.real, 3).tolist(), np.round(L.real, 3).tolist()) for psi, L in parts]
    [([1.0, -0.5], [0.2, 0.1])]
    >>> len(rank_parts(np.eye(2) + 0j, np.full((2, 2), 1e-6)))          # two independent modes at one pole
    2
    """
    u, sv, vh = linalg.svd(R, full_matrices=False)
    r = 1
    if var is not None or cost is not None:
        if cost is None:
            cost = _variance_cost(np.maximum(var, 1e-300))
        k = 2 if complex_ else 1
        while r < len(sv):
            left = R - (u[:, :r] * sv[:r]) @ vh[:r]
            p, m = R.shape[0] - r, R.shape[1] - r
            need = max(special.chdtri(k * p * m, 0.001), k * (p + m - 1) * np.log(2 * n_lines))
            if cost(left) <= need:
                break
            r += 1
    parts = []
    for k in range(r):
        i = np.argmax(np.abs(u[:, k]))
        big, psi = u[i, k], u[:, k] / u[i, k]
        psi[i] = 1.0
        parts.append((psi, sv[k] * big * vh[k]))
    return parts


def _variance_cost(var: np.ndarray) -> Callable[[np.ndarray], float]:
    """remainder ↦ Σ |remainder|² / var: its χ² with independent entries (:func:`rank_parts`)."""
    return lambda left: float(np.sum(np.abs(left) ** 2 / var))


def _discrete_poles(f: np.ndarray, zeta: np.ndarray, dt: float) -> np.ndarray:
    w = 2 * np.pi * np.asarray(f)
    zeta = np.asarray(zeta)
    return np.exp((-zeta * w + 1j * w * np.sqrt(np.clip(1 - zeta ** 2, 0, None))) * dt)


def _cho(M: np.ndarray):
    """Cholesky factor of a unit-diagonal Gram with the smallest ridge (RIDGE, ×10³ …) that
    makes it positive definite in floating point."""
    for ridge in (RIDGE, 1e3 * RIDGE, 1e6 * RIDGE):
        try:
            return linalg.cho_factor(M + ridge * np.eye(len(M)), check_finite=False)
        except linalg.LinAlgError:
            continue
    raise IdentificationError("the fitted basis is rank-deficient at these poles")


class _OutputSolve:
    """One output's least squares at fixed poles, by the normal equations with each record's
    transient columns eliminated (their Schur complement).

    Record s's weighted lines y_s ≈ G_s θ + T_s t_s (G_s: the basis times each input, T_s: the
    basis; complex rows, real coefficients, so every Gram is Re(Xᴴ X), computed on the [Re; Im]
    rows in real arithmetic). With the columns scaled
    to unit norm, E = Σ_s (G_sᵀG_s − G_sᵀT_s (T_sᵀT_s)⁻¹ T_sᵀG_s) and θ = E⁻¹ Σ_s (G_sᵀy_s −
    G_sᵀT_s (T_sᵀT_s)⁻¹ T_sᵀy_s), t_s = (T_sᵀT_s)⁻¹ T_sᵀ(y_s − G_s θ): the joint least squares,
    at the cost of Gram products. A column no record moves (an input never excited) gets
    a zero coefficient (RIDGE of the scaled Gram)."""

    def __init__(self, data: list[MimoLines], bases: list[np.ndarray], o: int):
        self._X, self._TT, self._GT, self._sT = [], [], [], []
        Gy, Ty = [], []
        m = data[0].U.shape[1]
        nb = bases[0].shape[1]
        nbm = nb * m
        self._cols = nbm, nb
        GG = np.zeros((nbm, nbm))
        for d, basis in zip(data, bases):
            w = 1.0 / d.sigma[:, o]
            L = len(d.z)
            X = np.empty((L, nbm + nb + 1), complex)      # [G T y]: G the basis times each input
            np.multiply((basis * w[:, None])[:, :, None], d.U[:, None, :], out=X[:, :nbm].reshape(L, nb, m))
            X[:, nbm:nbm + nb] = basis * w[:, None]
            X[:, -1] = d.Y[:, o] * w
            Xr = np.concatenate([X.real, X.imag])       # real rows: Re(XᴴX) = XrᵀXr, half a complex product's work
            XX = Xr.T @ Xr
            TT = XX[nbm:nbm + nb, nbm:nbm + nb]
            sT = np.sqrt(np.diag(TT))
            sT[sT == 0] = 1.0
            TTf = _cho(TT / np.outer(sT, sT))
            GT = XX[:nbm, nbm:nbm + nb] / sT
            GG += XX[:nbm, :nbm]
            Gy.append(XX[:nbm, -1])
            Ty.append(XX[nbm:nbm + nb, -1] / sT)
            self._X.append(Xr)
            self._TT.append(TTf)
            self._GT.append(GT)
            self._sT.append(sT)
        E = GG - sum(GT @ linalg.cho_solve(TTf, GT.T, check_finite=False) for GT, TTf in zip(self._GT, self._TT))
        sG = np.sqrt(np.clip(np.diag(E), 0, None))
        sG[sG <= 1e-300] = 1.0
        self._sG = sG
        self._E = _cho(E / np.outer(sG, sG))
        rhs = sum(gy - GT @ linalg.cho_solve(TTf, ty, check_finite=False)
                  for gy, ty, GT, TTf in zip(Gy, Ty, self._GT, self._TT))
        self.theta = linalg.cho_solve(self._E, rhs / sG, check_finite=False) / sG
        self.ts, rs = [], []
        for Xr, TTf, GT, sT, ty in zip(self._X, self._TT, self._GT, self._sT, Ty):
            t = linalg.cho_solve(TTf, ty - GT.T @ self.theta, check_finite=False) / sT
            self.ts.append(t)
            rs.append(Xr[:, -1] - Xr[:, :nbm] @ self.theta - Xr[:, nbm:nbm + nb] @ t)   # [Re; Im] rows
        self.r = np.concatenate(rs)

    def covariance(self) -> np.ndarray:
        """(GᵀG − …)⁻¹ = E⁻¹ in the coefficients' own scale: cov(θ) = σ² E⁻¹."""
        Ei = linalg.cho_solve(self._E, np.eye(len(self._sG)), check_finite=False)
        return Ei / np.outer(self._sG, self._sG)

    def project(self, Vs: list[np.ndarray]) -> np.ndarray:
        """(I − P) V for each record's complex columns V_s, P the projector on the design's range:
        the same elimination with V in place of y; [Re; Im] rows of every record in turn."""
        nbm, nb = self._cols
        Vrs = [np.concatenate([V.real, V.imag]) for V in Vs]
        GV = [Xr[:, :nbm].T @ Vr for Xr, Vr in zip(self._X, Vrs)]
        TV = [Xr[:, nbm:nbm + nb].T @ Vr / sT[:, None] for Xr, Vr, sT in zip(self._X, Vrs, self._sT)]
        rhs = sum(gv - GT @ linalg.cho_solve(TTf, tv, check_finite=False)
                  for gv, tv, GT, TTf in zip(GV, TV, self._GT, self._TT))
        thV = linalg.cho_solve(self._E, rhs / self._sG[:, None], check_finite=False) / self._sG[:, None]
        out = []
        for Xr, Vr, TTf, GT, sT, tv in zip(self._X, Vrs, self._TT, self._GT, self._sT, TV):
            tV = linalg.cho_solve(TTf, tv - GT.T @ thV, check_finite=False) / sT[:, None]
            out.append(Vr - Xr[:, :nbm] @ thV - Xr[:, nbm:nbm + nb] @ tV)
        return np.vstack(out)


class MimoProblem:
    """min over the log-poles α of ‖r(α)‖², r the weighted residual of every output's projected
    least squares (module docstring). α = [ln f (M), ln ζ (M), ln a (R)].

    Parameters
    ----------
    data : list of MimoLines
        The records' lines.
    dt : float
        Sample time, s.
    integrators : sequence of int
        n_I,o per output.
    """

    def __init__(self, data: list[MimoLines], dt: float, integrators: Sequence[int]):
        self.data, self.dt, self.nI = [d for d in data if len(d.z)], dt, list(integrators)
        if not self.data:
            raise IdentificationError("no lines in the fitted band")
        self.m = self.data[0].U.shape[1]
        self.p = len(self.nI)
        self.L = sum(len(d.z) for d in self.data) * self.p
        self.f_lo = min(d.f[0] for d in self.data)
        self.f_hi = max(d.f[-1] for d in self.data)
        # modes above the fitted lines, up to F_MAX_NYQUIST of Nyquist: dynamics whose skirt the
        # band's top holds (the two-mass bench's shaft above its 11-250 Hz multisine); such a
        # mode is kept in the model but reported unresolved (its peak is not in the data)
        self.f_max = max(self.f_hi, F_MAX_NYQUIST * 0.5 / dt)
        self._last = None
        self._pool: ThreadPoolExecutor | None = None

    def split(self, alpha: np.ndarray, M: int):
        return np.exp(alpha[:M]), np.exp(alpha[M:2 * M]), np.exp(alpha[2 * M:])

    def n_params(self, M: int, R: int) -> int:
        nb = [1 + nI + 2 * M + R for nI in self.nI]
        return 2 * M + R + sum(b * self.m for b in nb) + len(self.data) * sum(nb)

    def solve(self, alpha: np.ndarray, M: int) -> list[_OutputSolve]:
        """Per output: the projected least squares at the poles ``alpha`` (:class:`_OutputSolve`).
        The last is kept: the optimiser asks for the Jacobian where it has just asked for the residual."""
        key = (M, alpha.tobytes())
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        f, zeta, rates = self.split(alpha, M)
        bases = [[modal_basis(d.z, f, zeta, rates, self.dt, nI) for d in self.data] for nI in sorted(set(self.nI))]
        by_nI = dict(zip(sorted(set(self.nI)), bases))
        out = self._map(lambda o: _OutputSolve(self.data, by_nI[self.nI[o]], o), range(self.p))
        self._last = (key, out)
        return out

    def residual(self, alpha: np.ndarray, M: int) -> np.ndarray:
        return np.concatenate([s.r for s in self.solve(alpha, M)])

    def jac(self, alpha: np.ndarray, M: int) -> np.ndarray:
        """Kaufman's variable-projection Jacobian, −(I − P) (∂M/∂α) θ, per output stacked
        (the derivatives of ``refine.ModalProblem.jac``)."""
        sol = self.solve(alpha, M)
        f, zeta, rates = self.split(alpha, M)
        dt = self.dt
        a1, a2, da1_f, da1_z, da2, pr = pole_derivatives(f, zeta, rates, dt)
        def block(o: int) -> np.ndarray:
            nI, so = self.nI[o], sol[o]
            c = so.theta.reshape(-1, self.m)
            c0 = 1 + nI
            Vs = []
            for d, t in zip(self.data, so.ts):
                z, w = d.z[:, None], 1.0 / d.sigma[:, o][:, None]
                inv_d2 = 1 / (z * z + a1 * z + a2) ** 2
                b1 = d.U @ c[c0:c0 + 2 * M:2].T + t[c0:c0 + 2 * M:2]
                b0 = d.U @ c[c0 + 1:c0 + 2 * M:2].T + t[c0 + 1:c0 + 2 * M:2]
                num = -(b1 * z + b0) * inv_d2
                cr = d.U @ c[c0 + 2 * M:].T + t[c0 + 2 * M:]
                Vs.append(np.concatenate([num * (z * da1_f + da2), num * (z * da1_z + da2),
                                          cr * (-rates * dt * pr) / (z - pr) ** 2], axis=1) * w)
            return -so.project(Vs)

        return np.vstack(self._map(block, range(self.p)))

    def _map(self, fn, items) -> list:
        """fn over the outputs, on both cores when there are several (numpy's BLAS and LAPACK
        release the GIL; each output's solve is independent of the others')."""
        items = list(items)
        if len(items) < 2:
            return [fn(x) for x in items]
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=OUTPUT_THREADS)
        return list(self._pool.map(fn, items))

    def close(self) -> None:
        """Stop the threads of :meth:`_map`."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def lines_residual_power(self, alpha: np.ndarray, M: int) -> tuple[np.ndarray, np.ndarray]:
        """(f, power): each line's squared weighted residual summed over the outputs, by frequency."""
        sol = self.solve(alpha, M)
        fs, pw, start = [], [], 0
        for d in self.data:
            n = len(d.z)
            pw.append(sum(s.r[start:start + n] ** 2 + s.r[start + n:start + 2 * n] ** 2 for s in sol))
            fs.append(d.f)
            start += 2 * n
        f, p = np.concatenate(fs), np.concatenate(pw)
        order = np.argsort(f, kind="stable")
        return f[order], p[order]


@dataclass
class _State:
    f: np.ndarray
    z: np.ndarray
    a: np.ndarray
    cost: float
    bic: float
    jac: np.ndarray | None = None


def _fit(prob: MimoProblem, f0, z0, a0, max_nfev: int, ftol: float, beat: float | None = None,
         sigma0: float = 1.0) -> _State:
    """The poles fitted from (f0, z0, a0). With ``beat``, a trial that only counts if its BIC
    (σ₀ ``sigma0``) falls below ``beat``: given up, from its first evaluation on, once even
    TRIAL_HOPELESS × the reduction its Gauss–Newton step predicts would leave it above (as
    ``refine.fit_poles``' give_up_above): a trial can then only be refused wrongly, never accepted."""
    f0, z0, a0 = (np.atleast_1d(np.asarray(v, float)) for v in (f0, z0, a0))
    M = len(f0)
    x0 = np.concatenate([np.log(f0), np.log(np.clip(z0, 1e-4, 0.9)), np.log(a0)])
    lo = np.concatenate([np.full(M, np.log(prob.f_lo)), np.full(M, np.log(ZETA_MIN)),
                         np.full(len(a0), np.log(RATE_MIN))])
    hi = np.concatenate([np.full(M, np.log(prob.f_max)), np.full(M, np.log(0.95)),
                         np.full(len(a0), np.log(RATE_MAX_DT / prob.dt))])
    x0 = np.clip(x0, lo, hi)
    hopeless = None
    if beat is not None:
        above = bic_cost(beat, sigma0, prob.n_params(M, len(a0)), prob.L)
        hopeless = lambda F, gain, _nfev: F - TRIAL_HOPELESS * gain > above   # noqa: E731
    res = levenberg_marquardt(lambda a: prob.residual(a, M), lambda a: prob.jac(a, M), x0, lo, hi,
                              max_nfev=max_nfev, ftol=ftol, hopeless=hopeless)
    f, z, a = prob.split(res.x, M)
    return _State(f, z, a, float(res.cost), np.nan, res.jac)


def _bic(prob: MimoProblem, st: _State, sigma0: float) -> float:
    return bic(st.cost, sigma0, prob.n_params(len(st.f), len(st.a)), prob.L)


def refine_mimo(data: list[MimoLines], dt: float, freq0: Sequence[float], damp0: Sequence[float],
                rates0: Sequence[float], integrators: Sequence[int], *, select: bool = True,
                n_modes: int | None = None, progress: Progress | None = None) -> MimoFit:
    """The BIC-selected m × p modal model of the lines (module docstring).

    Parameters
    ----------
    data : list of MimoLines
        Each record's lines in the band.
    dt : float
        Sample time, s.
    freq0, damp0 : sequence of float
        Candidate modes (Hz, ζ).
    rates0 : sequence of float
        Candidate real poles' rates (1/s).
    integrators : sequence of int
        n_I,o per output.
    select : bool
        Prune and add modes by BIC; False fits the candidates as they are.
    n_modes : int, optional
        Force this many modes (prune the weakest, by BIC, down to it).
    progress : callable, optional
        ``progress(fraction, stage)``.

    Returns
    -------
    MimoFit

    Raises
    ------
    IdentificationError
        No lines in the band.

    Examples
    --------
    >>> import numpy as np
    >>> from antid.identification.mimofit import MimoLines, refine_mimo
    >>> dt, N = 0.01, 8192
    >>> rng = np.random.default_rng(0)
    >>> f = np.fft.rfftfreq(N, dt)[1:1500]; z = np.exp(2j * np.pi * f * dt)
    >>> lam = np.exp((-0.02 * 2 * np.pi * 4 + 2j * np.pi * 4 * np.sqrt(1 - 0.02 ** 2)) * dt)   # 4 Hz, ζ 0.02
    >>> psi, L = np.array([1.0, -0.5]), np.array([0.3, 0.1])
    >>> R = np.outer(psi, L)
    >>> G = (R[None] / (z - lam)[:, None, None] + R.conj()[None] / (z - lam.conj())[:, None, None])
    >>> U = rng.standard_normal((len(z), 2)) + 1j * rng.standard_normal((len(z), 2))
    >>> Y = np.einsum("kpm,km->kp", G, U)
    >>> lines = [MimoLines(z, f, U, Y + 1e-4 * rng.standard_normal(Y.shape), np.full(Y.shape, 1e-4))]
    >>> fit = refine_mimo(lines, dt, [4.1], [0.03], [], [0, 0], select=False)
    >>> round(float(fit.freq_hz[0]), 4), round(float(fit.damping[0]), 4)
    (4.0, 0.02)
    """
    with one_blas_thread():
        prob = MimoProblem(data, dt, integrators)
        try:
            return _refine(prob, freq0, damp0, rates0, select=select, n_modes=n_modes, progress=progress)
        finally:
            prob.close()


def _refine(prob: MimoProblem, freq0, damp0, rates0, *, select: bool, n_modes: int | None,
            progress: Progress | None) -> MimoFit:
    """The selection and polish of :func:`refine_mimo` on its problem."""
    keep = [(f, z) for f, z in zip(freq0, damp0) if prob.f_lo < f < prob.f_max]
    keep.sort()
    f0 = [f for f, _ in keep]
    z0 = [z for _, z in keep]
    a0 = list(rates0)
    report(progress, 0.0, "refine: all candidates")
    st = _fit(prob, f0, z0, a0, 40, SELECT_FTOL)
    P = prob.n_params(len(st.f), len(st.a))
    sigma0 = max(st.cost / max(2 * prob.L - P, 1), 1e-300)
    st.bic = _bic(prob, st, sigma0)
    history = [f"start: {len(st.f)} modes, {len(st.a)} real poles, cost {st.cost:.4g}, BIC {st.bic:.6g}"]
    if select or n_modes is not None:
        st = _prune(prob, st, sigma0, history, n_modes, progress)
        if select and n_modes is None:
            st, sigma0 = _add(prob, st, sigma0, history, progress)
            st = _split_modes(prob, st, sigma0, history)
    report(progress, 0.95, "refine: polish")
    st = _polish(prob, st, history)
    return _result(prob, st, history)


def _pinned(prob: MimoProblem, st: _State) -> tuple[np.ndarray, np.ndarray]:
    """Modes at the band's edge and real poles at a rate bound: not identified (``refine._polish``)."""
    edge = (st.f > prob.f_max * 0.98) | (st.f < prob.f_lo * 1.02) | (st.z < ZETA_MIN * 1.05)
    pinned = (st.a < RATE_MIN * 1.05) | (st.a > RATE_MAX_DT / prob.dt / 1.05)
    return edge, pinned


def _polish(prob: MimoProblem, st: _State, history: list[str]) -> _State:
    """The fit to FTOL; modes pinned at the band edge and real poles at a rate bound dropped and
    the rest refitted (three attempts)."""
    for attempt in range(3):
        st = _fit(prob, st.f, st.z, st.a, 60, FTOL)
        edge, pinned = _pinned(prob, st)
        if not (edge.any() or pinned.any()) or attempt == 2:
            return st
        if edge.any():
            history.append("dropped mode(s) at the band edge: " + ", ".join(f"{x:.4g} Hz" for x in st.f[edge]))
        if pinned.any():
            history.append("dropped real pole(s) at a rate bound: " + ", ".join(f"{x:.3g}/s" for x in st.a[pinned]))
        st = _State(st.f[~edge], st.z[~edge], st.a[~pinned], st.cost, st.bic)
    return st


def _removed(st: _State, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    M = len(st.f)
    if k < M:
        return np.delete(st.f, k), np.delete(st.z, k), st.a
    return st.f, st.z, np.delete(st.a, k - M)


def _prune(prob: MimoProblem, st: _State, sigma0: float, history: list[str], n_modes: int | None,
           progress: Progress | None) -> _State:
    """Remove the pole whose removal lowers BIC most, while one does (or down to ``n_modes``).

    Each pole's removal is ranked by the cost at the other poles held (one solve, an upper
    bound of the refitted cost); the PRUNE_TRIALS best are refitted (TRIAL_NFEV evaluations,
    again an upper bound: a removal can only be refused wrongly, never accepted wrongly)."""
    while len(st.f) + len(st.a) > 0:
        M = len(st.f)
        ks = [k for k in range(M + len(st.a)) if not (k < M and n_modes is not None and M <= n_modes)]
        if not ks:
            break
        held = []
        for k in ks:
            f, z, a = _removed(st, k)
            alpha = np.concatenate([np.log(f), np.log(z), np.log(a)])
            held.append((float(np.sum(prob.residual(alpha, len(f)) ** 2)), k))
        # a forced removal takes the best trial whatever its BIC: none is given up then
        forcing = n_modes is not None and M > n_modes
        trials, best = [], st.bic
        for _, k in sorted(held)[:PRUNE_TRIALS]:
            t = _fit(prob, *_removed(st, k), TRIAL_NFEV, FTOL, beat=None if forcing else best, sigma0=sigma0)
            t.bic = _bic(prob, t, sigma0)
            best = min(best, t.bic)
            trials.append((t.bic, k, t))
        best_bic, k, t = min(trials, key=lambda x: x[0])
        forced = forcing and k < M
        if best_bic >= st.bic and not forced:
            break
        what = f"mode {st.f[k]:.4g} Hz" if k < M else f"real pole {st.a[k - M]:.3g}/s"
        st = _fit(prob, t.f, t.z, t.a, 20, SELECT_FTOL)
        st.bic = _bic(prob, st, sigma0)
        history.append(f"removed {what}: BIC {st.bic:.6g}")
        report(progress, 0.5, f"refine: {len(st.f)} modes")
    return st


def _add(prob: MimoProblem, st: _State, sigma0: float, history: list[str], progress: Progress | None
         ) -> tuple[_State, float]:
    """Add a mode at the largest excess of smoothed residual power while that lowers BIC and the
    data resolve it: the rule of ``refine._add_modes``, σ₀ lowered to the current model's cost
    per degree of freedom once that is less (returned with the model, for the splits)."""
    for _ in range(MAX_ADD):
        alpha = np.concatenate([np.log(st.f), np.log(st.z), np.log(st.a)])
        f, pw = prob.lines_residual_power(alpha, len(st.f))
        sm = uniform_filter1d(pw, size=max(5, len(pw) // 200))
        k = int(np.argmax(sm))
        if not sm[k] > EXCESS * np.median(sm):
            break
        s0 = min(sigma0, st.cost / max(2 * prob.L - prob.n_params(len(st.f), len(st.a)), 1))
        now = _bic(prob, st, s0)
        # not given up early: the new mode starts at a guess and moves far (the CD player arm's
        # Gauss–Newton steps predict a fifth of the fall its trial makes)
        t = _fit(prob, np.append(st.f, f[k]), np.append(st.z, 0.02), st.a, 30, SELECT_FTOL)
        t.bic = _bic(prob, t, s0)
        if t.bic >= now or _pinned(prob, t)[0].any():
            break
        ci_f, ci_z = wald_intervals(t.f, t.z, t.cost, t.jac, 2 * prob.L - prob.n_params(len(t.f), len(t.a)))
        if not mode_resolved(t.f[-1], t.z[-1], ci_f[-1], ci_z[-1], prob.f_max):
            break
        history.append(f"added mode at {f[k]:.4g} Hz → {t.f[-1]:.4g} Hz: BIC {t.bic:.6g}")
        st, sigma0 = t, s0
        report(progress, 0.8, f"refine: {len(st.f)} modes")
    return st, sigma0


def _split_modes(prob: MimoProblem, st: _State, sigma0: float, history: list[str]) -> _State:
    """A mode whose residue needs more than rank one (:meth:`MimoFit.mode_parts`) is two modes
    close together (the two drives of two axes, a mode pair the band cannot separate by
    frequency alone): it is split into two poles, 0.5 % apart, kept when that lowers BIC (the
    selection's criterion), so that each mode is one pole with one shape."""
    for _ in range(MAX_ADD):
        fit = _result(prob, st, [])
        wide = [j for j, parts in enumerate(fit.mode_parts()) if len(parts) > 1]
        if not wide:
            break
        j = max(wide, key=lambda j: np.linalg.svd(fit.residues()[j], compute_uv=False)[1])
        f, z = fit.freq_hz[j], fit.damping[j]
        t = _fit(prob, np.append(fit.freq_hz, f * 1.005), np.append(fit.damping, z), st.a, 30, SELECT_FTOL,
                 beat=st.bic, sigma0=sigma0)
        t.bic = _bic(prob, t, sigma0)
        if t.bic >= st.bic or _pinned(prob, t)[0].any():
            break
        history.append(f"split mode {f:.4g} Hz (residue of rank {len(fit.mode_parts()[j])}): BIC {t.bic:.6g}")
        st = t
    return st


def _result(prob: MimoProblem, st: _State, history: list[str]) -> MimoFit:
    M = len(st.f)
    alpha = np.concatenate([np.log(st.f), np.log(st.z), np.log(st.a)])
    sol = prob.solve(alpha, M)
    J = prob.jac(alpha, M)
    P = prob.n_params(M, len(st.a))
    s2 = st.cost / max(2 * prob.L - P, 1)
    try:
        # numpy's inverse: an ill-conditioned JᵀJ is news the intervals tell (a direction the
        # data do not pin gets a wide one), where scipy's prints a LinAlgWarning; silencing that
        # with warnings.catch_warnings would race the validation running on the other thread
        cov = s2 * np.linalg.inv(J.T @ J)
        sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    except linalg.LinAlgError:
        sd = np.full(len(alpha), np.inf)
    order = np.argsort(st.f)
    ci_f, ci_z = (ci[order] for ci in mode_intervals(st.f, st.z, sd[:M], sd[M:2 * M]))
    # coefficients reordered with the modes
    thetas = []
    lam = _discrete_poles(st.f[order], st.z[order], prob.dt)
    var = np.empty((M, prob.p, prob.m))
    rvar = np.empty((len(st.a), prob.p, prob.m))
    gvar = []
    for o, nI in enumerate(prob.nI):
        c = sol[o].theta.reshape(-1, prob.m)
        c0 = 1 + nI
        modes = c[c0:c0 + 2 * M].reshape(M, 2, prob.m)[order].reshape(2 * M, prob.m)
        thetas.append(np.vstack([c[:c0], modes, c[c0 + 2 * M:]]).ravel())
        # var R = a C aᴴ / |λ − λ̄|², a = [λ, 1] on (b₁, b₀), C their covariance (σ̂² E⁻¹)
        cov = s2 * sol[o].covariance()
        for jj, j in enumerate(order):
            for i in range(prob.m):
                ix = [(c0 + 2 * j) * prob.m + i, (c0 + 2 * j + 1) * prob.m + i]
                a = np.array([lam[jj], 1.0])
                var[jj, o, i] = float((a @ cov[np.ix_(ix, ix)] @ a.conj()).real) / abs(lam[jj] - lam[jj].conj()) ** 2
        for r in range(len(st.a)):
            ix = [(c0 + 2 * M + r) * prob.m + i for i in range(prob.m)]
            rvar[r, o] = np.diag(cov)[ix]
        gvar.append(np.array([np.diag(cov)[[lev * prob.m + i for i in range(prob.m)]] for lev in range(1, nI + 1)]))
    return MimoFit(prob.dt, st.f[order], st.z[order], st.a, list(prob.nI), thetas, ci_f, ci_z, st.cost,
                   prob.L, P, prob.m, history, var, rvar, gvar, prob.data, s2)
