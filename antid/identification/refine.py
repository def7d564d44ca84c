"""Frequency-domain maximum-likelihood refinement of a discrete modal model.

Model (exact for a ZOH-sampled modal system, antenna-model.md 2.33–2.42; the partial
fraction of each mode has a first-order numerator after ZOH):

    G(z) = D + Σ_{l=1}^{n_I} k_l/(z − 1)^l
             + Σ_i (b_i1 z + b_i0)/(z² − 2 e^{−ζ_iω_iΔt} cos(ω_d,iΔt) z + e^{−2ζ_iω_iΔt})
             + Σ_j r_j/(z − e^{−a_jΔt}),        ω_d,i = ω_i √(1 − ζ_i²)

The k_l terms are the rigid-body mode, exact (poles fixed at z = 1): n_I = 1 for a single
integrator (rate → angle), 2 for a double one (torque/current → angle; ZOH of 1/s² is
Δt²(z + 1)/(2(z − 1)²), which these two terms span), 0 for none. The data relation
on the full-record DFT lines z_k = e^{j2πk/N} of each record s is exact, with no leakage
(Pintelon & Schoukens, System Identification, 2nd ed., 6.3):

    Y_s(k) = G(z_k) U_s(k) + T_s(z_k) + V_s(k),

where the transient T_s(z) = z C (zI − A)⁻¹ (x_0 − x_N) has the same poles, so it is the
same basis with its own real coefficients (plus a constant). Given the poles (f_i, ζ_i,
a_j) everything else is linear: variable projection solves it by least squares inside
the residual, and a Levenberg–Marquardt (``antid.identification.levmar``) moves only the
poles (log f, log ζ, log a, so they stay positive). Residuals are weighted by the noise
standard deviation per line, estimated from each record's own DFT lines by the local
polynomial method (``antid.identification.frf.lpm_noise_var``: measured from the data,
independent of the model, so that residual power above 1 means model error); records with
the same lines (the blocks of a split) pool their estimates into one shape at each record's
own level (``_pool_noise``).
Welch's S_vv = S_yy max(1 − γ², 1/n_avg) is no substitute: where γ² ≈ 1 its floor makes σ
proportional to the signal, and the lines at the top of the excitation band, where the
output is small, then outweigh the rest and get a spurious lightly damped "mode" fitted to
them.

Uncertainty: cov(α) = σ̂² (JᵀJ)⁻¹ with J the Jacobian of the weighted projected residual
at the optimum and σ̂² = ‖r‖² / (2L − p) (L complex lines, p all real parameters);
95 % intervals exp(ln f ± 1.96 σ_ln f), exp(ln ζ ± 1.96 σ_ln ζ): Wald intervals in the
parameters fitted, so never below zero (where σ is small, f ± 1.96 f σ_ln f, the delta method).

Order: modes and real poles are chosen by the Bayesian information criterion,
BIC = ‖r‖²/σ̂₀² + p ln(2L): candidates from subspace are pruned one at a time while BIC
falls, and a mode is added at the frequency of the largest excess of smoothed residual
power (over 3× its median) while that lowers BIC (σ̂₀ lowered to the current model's cost per
degree of freedom once that is less) and the data resolve the mode added. Written by hand
here (no library does variable projection on this basis); so is the optimiser
(``antid.identification.levmar``); scipy does the linear algebra.

References
----------
R. Pintelon, J. Schoukens, System Identification: A Frequency Domain Approach, 2nd ed.,
Wiley 2012. G. H. Golub, V. Pereyra, "Separable nonlinear least squares: the variable
projection method and its applications", Inverse Problems 19 (2003) R1-R26. L. Kaufman,
"A variable projection method for solving separable nonlinear least squares problems",
BIT 15 (1975) 49-57.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg
from scipy.ndimage import uniform_filter1d

from antid.errors import IdentificationError
from antid.identification.frf import lpm_noise_var
from antid.identification.greybox import Z95
from antid.identification.levmar import LMResult, levenberg_marquardt
from antid.lti import simulate_discrete
from antid.records import by_length
from antid.threads import one_blas_thread

# evaluations for a trial fit of one pole fewer or more: the BIC decision needs the cost to
# fall below the penalty, not the optimum (a capped fit's cost is an upper bound of it, so a
# trial can only be rejected wrongly, never accepted wrongly); the chosen model is polished
TRIAL_NFEV = 12
# a trial is given up, from its first evaluation on, once even TRIAL_HOPELESS × the reduction its
# Gauss–Newton step predicts would leave its BIC above the current one (``fit_poles``'s give_up_above):
# the first evaluation's prediction already tells a hopeless trial, a second one only costs solves
TRIAL_HOPELESS = 2.0
# the start of a selection, the parent of its removal trials, is fitted to this many BIC units
# (``_refine``): its last evaluations move the poles a removal drops (a spurious mode's damping,
# the spare real pole's rate) along a flat cost
START_UNITS = 10.0
# relative cost change that ends a fit: the cost is χ²-scaled (residuals over the noise σ), a
# parameter's 1-σ interval is a cost change of 1, and 10⁻⁶ of a cost of ~10⁴ lines is 0.01
FTOL = 1e-6
RATE_MIN, RATE_MAX_DT = 1e-3, 20.0   # bounds of a real pole's rate a: 1/s, and × 1/Δt
ZETA_MIN = 1e-5                      # damping bound: a mode pinned at it is undamped ringing, not identified
CHOLQR_MAX_DRIFT = 0.1               # ``_qr``: largest |Q₁ᵀQ₁ − I| entry for which CholeskyQR2 is kept
NORMAL_MAX_COND = 1e5                # ``_Projection``: largest bound of a scaled design's cond for the normal equations
# ``ModalProblem.removal_costs``: most records for which it forms a pole's held covariance (its
# columns in θ_G and in every record's transient coefficients: cubic in their number, where a
# solve per pole stays linear)
REMOVAL_MAX_RECORDS = 300


@dataclass
class LineData:
    """Full-record DFT lines z_k = e^{jω_kΔt}, U(k), Y(k) of one record in the fitting band (:func:`line_data`).

    Attributes
    ----------
    z : numpy.ndarray
        e^{jω_kΔt}.
    f : numpy.ndarray
        Hz.
    U, Y : numpy.ndarray
        Input and output DFT lines.
    sigma : numpy.ndarray
        Noise standard deviation of Y per line.
    """

    z: np.ndarray
    f: np.ndarray
    U: np.ndarray
    Y: np.ndarray
    sigma: np.ndarray


@dataclass
class ModalFit:
    """The refined G(z) of the module docstring: poles, linear coefficients, their uncertainty and the fit.

    Attributes
    ----------
    dt : float
        Sample time, s.
    freq_hz, damping : numpy.ndarray
        The m modes, by frequency.
    real_rates : numpy.ndarray
        a_j, 1/s (real poles e^{−a_jΔt}).
    theta : numpy.ndarray
        [D, k_1..k_nI, (b_i1, b_i0)..., r_j...].
    ci_freq, ci_damping : numpy.ndarray
        (m, 2): 95 % Wald intervals in ln f and ln ζ.
    cost : float
        Weighted ‖r‖².
    n_lines : int
        L, complex lines fitted.
    n_params : int
        p, all real parameters (poles, G's and every record's transient coefficients).
    history : list of str
        The selection's steps.
    integrators : int
        n_I, z = 1 poles (module docstring).
    """

    dt: float
    freq_hz: np.ndarray
    damping: np.ndarray
    real_rates: np.ndarray
    theta: np.ndarray
    ci_freq: np.ndarray
    ci_damping: np.ndarray
    cost: float
    n_lines: int
    n_params: int
    history: list[str] = field(default_factory=list)
    integrators: int = 1

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Discrete (A, B, C, D) at dt: integrator chain, modes (companion 2 × 2 blocks), real poles.

        The chain x_1⁺ = x_1 + u, x_l⁺ = x_l + x_{l−1} has x_l = u/(z − 1)^l, so C = k_l there.

        Returns
        -------
        (A, B, C, D) : tuple of numpy.ndarray
            n_I + 2m + r states, one input, one output.
        """
        m, r, nI = len(self.freq_hz), len(self.real_rates), self.integrators
        n = nI + 2 * m + r
        A, B, C = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
        for j in range(nI):
            A[j, j], C[0, j] = 1.0, self.theta[1 + j]
            if j:
                A[j, j - 1] = 1.0
        if nI:
            B[0, 0] = 1.0
        for i, (a1, a2) in enumerate(_den(self.freq_hz, self.damping, self.dt)):
            k = nI + 2 * i
            A[k:k + 2, k:k + 2] = [[0.0, 1.0], [-a2, -a1]]
            B[k + 1, 0] = 1.0
            C[0, k:k + 2] = [self.theta[2 + nI + 2 * i], self.theta[1 + nI + 2 * i]]   # b0, b1
        for j, a in enumerate(self.real_rates):
            k = nI + 2 * m + j
            A[k, k], B[k, 0], C[0, k] = np.exp(-a * self.dt), 1.0, self.theta[1 + nI + 2 * m + j]
        return A, B, C, np.array([[self.theta[0]]])

    def response(self, f_hz: np.ndarray) -> np.ndarray:
        """G(e^{j2πf dt}): the complex response of the fitted model.

        Parameters
        ----------
        f_hz : array_like
            Frequencies, Hz.

        Returns
        -------
        numpy.ndarray
            Complex, one per frequency.
        """
        z = np.exp(2j * np.pi * np.asarray(f_hz) * self.dt)
        return modal_basis(z, self.freq_hz, self.damping, self.real_rates, self.dt, self.integrators) @ self.theta


def _den(f: np.ndarray, zeta: np.ndarray, dt: float) -> np.ndarray:
    """(a1, a2) of z² + a1 z + a2 for each mode (2.35–2.36 poles)."""
    w = 2 * np.pi * np.asarray(f)
    zeta = np.asarray(zeta)
    rho = np.exp(-zeta * w * dt)
    wd = w * np.sqrt(np.clip(1 - zeta ** 2, 0, None))
    return np.column_stack([-2 * rho * np.cos(wd * dt), rho ** 2]) if len(w) else np.zeros((0, 2))


def modal_basis(z: np.ndarray, f, zeta, rates, dt: float, integrators: int = 1) -> np.ndarray:
    """Columns [1, 1/(z−1)^l (l = 1..n_I), z/den_i, 1/den_i ..., 1/(z−p_j) ...] at the lines z.

    den_i = z² − 2 e^{−ζ_iω_iΔt} cos(ω_d,iΔt) z + e^{−2ζ_iω_iΔt} and p_j = e^{−a_jΔt}: G(z) of
    the module docstring is this matrix times θ = [D, k_1..k_nI, (b_i1, b_i0)..., r_j...].

    Parameters
    ----------
    z : numpy.ndarray
        The lines e^{jωΔt}.
    f, zeta : array_like
        The m modes' frequencies (Hz) and damping ratios.
    rates : array_like
        The real poles' rates a_j, 1/s.
    dt : float
        Sample time Δt, s.
    integrators : int
        n_I, poles at z = 1.

    Returns
    -------
    numpy.ndarray
        (len(z), 1 + n_I + 2m + len(rates)), complex.
    """
    m, r = len(np.atleast_1d(f)), len(np.atleast_1d(rates))
    c0 = 1 + integrators
    out = np.empty((len(z), c0 + 2 * m + r), complex)
    out[:, 0] = 1.0
    for k in range(1, integrators + 1):
        out[:, k] = (z - 1.0) ** -k
    a1, a2 = _den(np.atleast_1d(f), np.atleast_1d(zeta), dt).T
    zc = z[:, None]
    inv = 1.0 / (zc * zc + a1 * zc + a2)
    out[:, c0:c0 + 2 * m:2] = zc * inv
    out[:, c0 + 1:c0 + 2 * m:2] = inv
    out[:, c0 + 2 * m:] = 1.0 / (zc - np.exp(-np.asarray(rates, float) * dt))
    return out


def line_data(pieces: Sequence[tuple[np.ndarray, np.ndarray]], fs: float, band: tuple[float, float],
              noise_psd: Callable[[np.ndarray], np.ndarray] | None = None) -> list[LineData]:
    """U(k), Y(k) = Σ_n x[n] e^{−j2πkn/N}: the DFT lines of each full record in ``band``, and their noise σ.

    σ from ``noise_psd`` (an output-noise PSD, |DFT|² = N fs S/2) when given; by default from
    the record's own lines by the local polynomial method
    (``antid.identification.frf.lpm_noise_var``, on the band widened by its half-width so that
    the band's edge lines have centred neighbourhoods). Records of one length (the blocks of a
    split) are transformed and estimated together.

    Parameters
    ----------
    pieces : sequence of (numpy.ndarray, numpy.ndarray)
        (u, y) records.
    fs : float
        Sample rate, Hz.
    band : (float, float)
        Hz, the lines kept.
    noise_psd : callable, optional
        f (Hz) -> the output noise's one-sided PSD.

    Returns
    -------
    list of LineData
        One per record, in order.
    """
    out: list[LineData | None] = [None] * len(pieces)
    for which in by_length(len(u) for u, _ in pieces):
        N = len(pieces[which[0]][0])
        f = np.fft.rfftfreq(N, 1 / fs)
        k = np.flatnonzero((f >= band[0]) & (f <= band[1]))
        U = np.fft.rfft(np.array([pieces[s][0] for s in which], float), axis=-1)
        Y = np.fft.rfft(np.array([pieces[s][1] for s in which], float), axis=-1)
        if not len(k):
            var = np.zeros((len(which), 0))
        elif noise_psd is not None:
            var = np.broadcast_to(noise_psd(f[k]) * N * fs / 2, (len(which), len(k)))
        else:
            a, b = max(k[0] - 5, 1), min(k[-1] + 6, len(f))
            var = lpm_noise_var(U[:, a:b], Y[:, a:b], half_width=5)[:, k - a]
        sig = np.sqrt(np.maximum(var, 1e-300))
        z = np.exp(2j * np.pi * f[k] / fs)
        for row, s in enumerate(which):
            out[s] = LineData(z, f[k], U[row, k], Y[row, k], sig[row])
    return out


def thin_lines(data: Sequence, max_lines: int, max_spacing_hz: float) -> list:
    """Every k-th line of each record: the smallest stride k leaving at most ``max_lines`` in
    all, but no larger than keeps the line spacing k/T within ``max_spacing_hz``.

    Each full-record DFT line obeys Y = G U + T exactly (module docstring), so a subset is a
    valid data set with the same per-line noise: the ML cost and its BIC are the same
    criterion on fewer lines, as long as every mode still spans a few lines, i.e. its
    half-power half-width ζ f is above the spacing (a mode narrower than that would fall
    between the lines and be pruned). Not the excited lines only: the other lines of a block
    of a chirp test hold the free decay of the modes the sweep has passed (T has the same
    poles), and without them the BIC dropped one of the dsn34 close pair.

    Parameters
    ----------
    data : sequence of LineData
        The records' lines.
    max_lines : int
        Lines wanted in all.
    max_spacing_hz : float
        Largest spacing k/T allowed.

    Returns
    -------
    list of LineData
    """
    df = max((d.f[1] - d.f[0] for d in data if len(d.f) > 1), default=max_spacing_hz)
    k = min(-(-sum(len(d.z) for d in data) // max_lines), int(max_spacing_hz / df + 1e-9))
    k = max(k, 1)
    # any record type with these fields (``mimofit.MimoLines``: U, Y, σ with a channel axis)
    return [type(d)(d.z[::k], d.f[::k], d.U[::k], d.Y[::k], d.sigma[::k]) for d in data]


@dataclass
class _Solution:
    """The linear least squares at fixed poles (``ModalProblem.solve``)."""

    residual: np.ndarray      # weighted, the [Re; Im] rows of every record in turn
    theta: np.ndarray         # [θ_G, t_1, ..., t_S]: the shared G coefficients, then each record's transient ones
    n_shared: int             # len(θ_G)
    projection: _Projection   # its factors, for the Jacobian and the removal costs


class ModalProblem:
    """The variable-projection problem of :func:`refine_modal`: min over the log-poles α of ‖r(α)‖²,
    r the weighted residual of the linear least squares Y_s ≈ G(z) U_s + T_s(z) at those poles.

    α = [ln f_1..ln f_m, ln ζ_1..ln ζ_m, ln a_1..]: every method takes α with m, the number of
    modes. Records with the same lines pool their noise estimates (one shape at each record's
    own level), and share one factorisation of their transient design; the last solve is kept,
    so the Jacobian at the point whose residual was just computed costs no second solve.

    Parameters
    ----------
    data : list of LineData
        Each record's lines (:func:`line_data`).
    dt : float
        Sample time, s.
    integrators : int
        n_I, poles at z = 1 held fixed.

    Attributes
    ----------
    data : list of LineData
        The records, σ pooled as described.
    dt : float
    nI : int
        n_I.
    L : int
        Complex lines in all.
    f_lo, f_hi : float
        Hz, the band a mode can be identified in (the fitted lines').
    """

    def __init__(self, data: list[LineData], dt: float, integrators: int = 1):
        self.dt, self.nI = dt, integrators
        self.L = sum(len(d.z) for d in data)
        # modes are only identifiable inside the fitted lines
        self.f_lo = min(d.f[0] for d in data if len(d.f)) if self.L else 1e-3
        self.f_hi = max(d.f[-1] for d in data if len(d.f)) if self.L else 0.5 / dt
        self._last = None
        self.data, self._groups, self._sbar, self._c = _pool_noise(data)
        # per group: the members' weights 1/(c_s σ̄), and U, Y weighted, (members, lines)
        self._W = [1.0 / np.outer(self._c[g], self._sbar[g[0]]) for g in self._groups]
        self._UW = [np.array([self.data[s].U for s in g]) * W for g, W in zip(self._groups, self._W)]
        self._YW = [np.array([self.data[s].Y for s in g]) * W for g, W in zip(self._groups, self._W)]
        self._y = [_ri(YW[:, :, None]) for YW in self._YW]      # (members, [Re; Im] lines, 1)

    def split(self, alpha: np.ndarray, m: int):
        """(f Hz, ζ, a 1/s): the poles of the log-parameters α of m modes."""
        return np.exp(alpha[:m]), np.exp(alpha[m:2 * m]), np.exp(alpha[2 * m:])

    def solve(self, alpha: np.ndarray, m: int) -> _Solution:
        """The least-squares coefficients at the poles ``alpha``, the residual and the projection.

        θ = [θ_G, t_1, ..., t_S]: the shared G coefficients and each record's transient ones.
        Record s's weighted lines b_s ≈ G_s θ_G + Φ_s t_s (``_Projection``, which solves it).
        The optimiser asks for the Jacobian at the point whose residual it has just computed,
        so the last projection is kept for ``jac``."""
        key = (m, alpha.tobytes())
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        f, zeta, rates = self.split(alpha, m)
        Phis, Gs = [], []
        for g, UW in zip(self._groups, self._UW):
            basis = modal_basis(self.data[g[0]].z, f, zeta, rates, self.dt, self.nI)
            Phis.append(_ri(basis / self._sbar[g[0]][:, None]))
            Gs.append(_ri(basis[None] * UW[:, :, None]))
        proj = _Projection(self._groups, Phis, Gs)
        r, thG, taus = proj.solve(self._y)
        # Φ_s = (Φ/σ̄)/c_s: record s's transient coefficients are c_s × those on the group's Φ
        ts = np.empty((len(self.data), len(thG)))
        for g, tau in zip(self._groups, taus):
            ts[g] = tau[:, :, 0] * self._c[g][:, None]
        th = np.concatenate([thG[:, 0], ts.ravel()])
        out = _Solution(residual=r[:, 0], theta=th, n_shared=len(thG), projection=proj)
        self._last = (key, out)
        return out

    def residual(self, alpha: np.ndarray, m: int) -> np.ndarray:
        """r(α): the weighted residual of ``solve``, [Re; Im] of each record's lines in turn."""
        return self.solve(alpha, m).residual

    def removal_costs(self, alpha: np.ndarray, m: int, which) -> np.ndarray | None:
        """Rise of the cost when pole k (k < m: mode k, else real pole k − m) of each k in ``which``
        is removed and the other poles are held, from the factors ``solve`` has already made.

        The least squares with the columns K of pole k deleted (its G columns and each record's
        transient ones) costs θ_Kᵀ (C_KK)⁻¹ θ_K more, θ the full solution and C = (AᵀA)⁻¹ over
        all columns of the joint design A = [G_s | T_s] (record s's rows: its G and its own
        transient columns; the column-deletion identity of least squares, the numerator of the
        partial F statistic). The transient blocks are each record's own, so C's blocks follow
        from the projection's normal factors (``_Projection``: with T_s = Φ/c_s, D_s = T_sᵀT_s =
        c_s⁻² ΦᵀΦ, E = (Σ_s G_sᵀG_s − K_sᵀK_s)⁻¹ and Z_s = D_s⁻¹T_sᵀG_s = c_s (ΦᵀΦ)⁻¹ΦᵀG_s)::

            C_GG = E,   C_{T_s G} = −Z_s E,   C_{T_s T_t} = δ_st D_s⁻¹ + Z_s E Z_tᵀ

        (block inversion by the Schur complement), of which only pole k's rows and columns are
        formed: 2 (1 + records) of them, where the joint normal matrix has p (1 + records).
        None when ``solve`` took the QR path (no normal factors), or past REMOVAL_MAX_RECORDS
        records (``cheapest_removal`` then solves)."""
        sol = self.solve(alpha, m)
        th, p, proj = sol.theta, sol.n_shared, sol.projection
        S = len(self.data)
        if proj.normal is None or S > REMOVAL_MAX_RECORDS:
            return None
        Ws, Ks, WN = proj.normal
        E = WN.T @ WN
        Z, Dinv = np.empty((S, p, p)), np.empty((S, p, p))
        for g, W, K in zip(self._groups, Ws, Ks):
            Z[g] = self._c[g][:, None, None] * (W.T @ K)
            Dinv[g] = self._c[g][:, None, None] ** 2 * (W.T @ W)
        c0, out = 1 + self.nI, []
        for k in which:
            cols = np.arange(c0 + 2 * k, c0 + 2 * k + 2) if k < m else np.array([c0 + m + k])
            X = np.concatenate([np.eye(p)[cols], -Z[:, cols].reshape(-1, p)])   # K's rows of C = X E Xᵀ + D⁻¹
            C = X @ E @ X.T
            n, rec = len(cols), np.arange(1, S + 1)
            C.reshape(1 + S, n, 1 + S, n)[rec, :, rec, :] += Dinv[:, cols][:, :, cols]   # each record's D_s⁻¹ block
            K = (cols[None, :] + p * np.arange(1 + S)[:, None]).ravel()
            out.append(float(th[K] @ linalg.solve(C, th[K], assume_a="pos", check_finite=False)))
        return np.array(out)

    def jac(self, alpha: np.ndarray, m: int) -> np.ndarray:
        """Kaufman's variable-projection Jacobian: J_k = −(I − P)(∂M/∂α_k) θ, P the projector on
        the design's range (``_Projection.project``, factorised by ``solve``).

        Analytic: a mode's columns z/d, 1/d (d = z² + a₁z + a₂) carry (b₁z + b₀)/d, whose
        derivative is −(b₁z + b₀)(z ∂a₁ + ∂a₂)/d², with (2.35–2.36 poles, x = ζωΔt,
        ρ = e^{−x}, ω_d = ω√(1 − ζ²))
            ω ∂a₁/∂ω = 2ρ(x cos ω_dΔt + ω_dΔt sin ω_dΔt),
            ζ ∂a₁/∂ζ = 2ρ(x cos ω_dΔt − ωΔt ζ²/√(1 − ζ²) sin ω_dΔt),
            ω ∂a₂/∂ω = ζ ∂a₂/∂ζ = −2xρ²;
        a real pole's column r/(z − p), p = e^{−aΔt}, gives r (a ∂p/∂a)/(z − p)², a ∂p/∂a = −aΔt p.
        """
        sol = self.solve(alpha, m)
        th, p, proj = sol.theta, sol.n_shared, sol.projection
        f, zeta, rates = self.split(alpha, m)
        dt = self.dt
        a1, a2, da1_f, da1_z, da2, pr = pole_derivatives(f, zeta, rates, dt)
        c0 = 1 + self.nI          # first pole column
        Vs = []
        thT = th[p:].reshape(len(self.data), p)       # each record's transient coefficients
        for g, UW, W in zip(self._groups, self._UW, self._W):
            z = self.data[g[0]].z[:, None]
            # what depends on the lines and poles only
            inv_d2, dd_f, dd_z = 1 / (z * z + a1 * z + a2) ** 2, z * da1_f + da2, z * da1_z + da2
            dreal = (-rates * dt * pr) / (z - pr) ** 2
            # every member at once, (members, lines, ·), weighted: U W and W for the transient terms
            U, Wc, t = UW[:, :, None], W[:, :, None], thT[g][:, None, :]
            b1 = th[c0:c0 + 2 * m:2] * U + t[:, :, c0:c0 + 2 * m:2] * Wc
            b0 = th[c0 + 1:c0 + 2 * m:2] * U + t[:, :, c0 + 1:c0 + 2 * m:2] * Wc
            num = -(b1 * z + b0) * inv_d2
            rr = th[c0 + 2 * m:p] * U + t[:, :, c0 + 2 * m:p] * Wc
            Vs.append(_ri(np.concatenate([num * dd_f, num * dd_z, rr * dreal], axis=2)))
        return -proj.project(Vs)


def pole_derivatives(f: np.ndarray, zeta: np.ndarray, rates: np.ndarray, dt: float) -> tuple[np.ndarray, ...]:
    """(a₁, a₂, ω ∂a₁/∂ω, ζ ∂a₁/∂ζ, ω ∂a₂/∂ω = ζ ∂a₂/∂ζ, p) of each mode's denominator
    z² + a₁z + a₂ and each real pole p = e^{−aΔt}: the derivatives of ``ModalProblem.jac``'s
    docstring, which ``mimofit.MimoProblem.jac`` shares.

    Parameters
    ----------
    f, zeta : numpy.ndarray
        Modes, Hz and damping.
    rates : numpy.ndarray
        Real poles' rates, 1/s.
    dt : float
        Sample time, s.

    Returns
    -------
    tuple of numpy.ndarray
    """
    w = 2 * np.pi * f
    x, sq = zeta * w * dt, np.sqrt(1 - zeta ** 2)
    rho, ph = np.exp(-x), w * sq * dt
    a1, a2 = _den(f, zeta, dt).T
    da1_f = 2 * rho * (x * np.cos(ph) + ph * np.sin(ph))
    da1_z = 2 * rho * (x * np.cos(ph) - w * dt * zeta ** 2 / sq * np.sin(ph))
    da2 = -2 * x * rho ** 2
    return a1, a2, da1_f, da1_z, da2, np.exp(-rates * dt)


def _pool_noise(data: list[LineData]):
    """(data with pooled σ, groups of records with the same lines, σ̄ and c per record).

    Records with the same lines (equal lengths: the blocks of a split) share one noise
    shape, σ_s = c_s σ̄ with c_s² = mean_k σ_s²(k) / mean over the group, σ̄² the group's
    mean of σ_s²/c_s²: stationary noise has one spectrum, and the per-record local
    polynomial estimates (a few degrees of freedom per line) average to a better weighting
    that keeps each record's level. Proportional weights give each group one transient range,
    so ``ModalProblem.solve`` factorises once per group instead of once per record."""
    groups: list[list[int]] = []
    for s, d in enumerate(data):
        g = next((g for g in groups if np.array_equal(data[g[0]].z, d.z)), None)
        if g is None:
            groups.append([s])
        else:
            g.append(s)
    sbar, c, out = [None] * len(data), np.ones(len(data)), list(data)
    for g in groups:
        v = np.array([data[s].sigma ** 2 for s in g])
        lev = v.mean(axis=1) if v.shape[1] else np.ones(len(g))
        lev = np.where(lev > 0, lev / max(lev.mean(), 1e-300), 1.0)
        shape = np.sqrt(np.mean(v / lev[:, None], axis=0))
        for s, ls in zip(g, lev):
            d = data[s]
            sbar[s], c[s] = shape, np.sqrt(ls)
            out[s] = LineData(d.z, d.f, d.U, d.Y, c[s] * shape)
    return out, groups, sbar, c


def _inverse_factor(gram: np.ndarray, max_cond: float) -> np.ndarray | None:
    """W = L⁻¹D⁻¹ for a Gram matrix AᵀA = D L Lᵀ D (D its diagonal's root, L Cholesky), so that
    (AᵀA)⁻¹ = WᵀW; None when it is not positive definite or cond(A) may exceed ``max_cond``
    (bounded by ‖L‖_F ‖L⁻¹‖_F, ‖L‖_F = √p for the unit diagonal of the scaled matrix)."""
    d = np.sqrt(np.diag(gram))
    if not np.all(d > 0):
        return None
    try:
        L = linalg.cholesky(gram / np.outer(d, d), lower=True, check_finite=False)
    except linalg.LinAlgError:
        return None
    Li = linalg.solve_triangular(L, np.eye(len(d)), lower=True, check_finite=False)
    if np.sqrt(len(d)) * np.linalg.norm(Li) > max_cond:
        return None
    return Li / d


def _ri(x: np.ndarray) -> np.ndarray:
    """Complex rows as real ones: [Re x; Im x] along the rows (the second-last axis; the
    coefficients are real)."""
    return np.concatenate([x.real, x.imag], axis=-2)


class _Projection:
    """The linear least squares at fixed poles, and the projection its residual and Kaufman's
    Jacobian need.

    Record s of group g (records with the same lines) has the weighted lines b_s (real
    [Re; Im] rows) and the design [G_s | Φ_g]: G_s its basis times its weighted input (the
    shared coefficients θ_G), Φ_g the basis over the group's σ̄ (its own transient
    coefficients τ_s: records with the same lines have proportional weights, ``_pool_noise``,
    so one Φ serves the group). ``project`` maps columns V_s of every record to the residual
    V − A (AᵀA)⁻¹AᵀV of the joint design A, and gives the coefficients.

    Normal equations, eliminated record by record: the transient block is each record's own,
    so with ΦᵀΦ = D L LᵀD (D its column norms) and K_s = L⁻¹D⁻¹ΦᵀG_s, θ_G solves
    Σ_s (G_sᵀG_s − K_sᵀK_s) θ_G = Σ_s (G_sᵀV_s − K_sᵀ L⁻¹D⁻¹ΦᵀV_s) (the Schur complement:
    G's part orthogonal to Φ) and τ_s = (ΦᵀΦ)⁻¹Φᵀ(V_s − G_sθ_G). One Gram product per matrix
    where a QR (``_qr``: CholeskyQR2) makes four passes. Their error is ε cond², so they are
    used only while both scaled factors bound cond by NORMAL_MAX_COND (cond² ε ≤ 1e-6; the
    bench's logs stay one to two decades below it), and ``solve`` refines its
    solution once from its own residual (the corrected semi-normal equations, Björck,
    Numerical Methods for Least Squares Problems, 1996, 6.6.5), which brings it to QR accuracy.
    Otherwise (a pole driven to a rate bound, near collinear columns) by QR: each group's Φ
    by ``_qr``, then the stacked projected G's, the basic solution where rank is lost.
    """

    def __init__(self, groups: list[list[int]], Phis: list[np.ndarray], Gs: list[np.ndarray]):
        self.groups, self.Phis, self.Gs = groups, Phis, Gs      # Φ (rows, p); G (members, rows, p)
        self.normal = self._normal_factors()
        if self.normal is None:
            self._qr_factors()

    def _normal_factors(self):
        """(W per group, K_s per group (members, p, p), W_N) of the class docstring, or None."""
        Ws, Ks = [], []
        N = 0.0
        if any(len(Phi) < Phi.shape[1] for Phi in self.Phis):
            return None
        for Phi, G in zip(self.Phis, self.Gs):
            PtG, GtG = Phi.T @ G, np.swapaxes(G, 1, 2) @ G
            W = _inverse_factor(Phi.T @ Phi, NORMAL_MAX_COND)
            if W is None:
                return None
            K = W @ PtG
            N = N + np.sum(GtG - np.swapaxes(K, 1, 2) @ K, axis=0)
            Ws.append(W)
            Ks.append(K)
        WN = _inverse_factor(N, NORMAL_MAX_COND)
        return None if WN is None else (Ws, Ks, WN)

    def _qr_factors(self) -> None:
        self.facs = [_qr(Phi) for Phi in self.Phis]
        self.facG = _qr(self._stacked([G - fac.Q @ (fac.Q.T @ G) for fac, G in zip(self.facs, self.Gs)]))

    def _stacked(self, per_group: list[np.ndarray]) -> np.ndarray:
        """Per-group (members, rows, k) blocks as one (rows, k) array in record order."""
        blocks = [None] * sum(len(g) for g in self.groups)
        for g, X in zip(self.groups, per_group):
            for k, s in enumerate(g):
                blocks[s] = X[k]
        return np.concatenate(blocks)

    def _normal_project(self, Vs: list[np.ndarray]):
        """(residual blocks per group, c_G, c_τ per group) by the normal equations."""
        Ws, Ks, WN = self.normal
        KVs = [W @ (Phi.T @ V) for W, Phi, V in zip(Ws, self.Phis, Vs)]
        rhs = sum(np.sum(np.swapaxes(G, 1, 2) @ V - np.swapaxes(K, 1, 2) @ KV, axis=0)
                  for G, K, V, KV in zip(self.Gs, Ks, Vs, KVs))
        cG = WN.T @ (WN @ rhs)
        taus = [W.T @ (KV - K @ cG) for W, K, KV in zip(Ws, Ks, KVs)]
        return [V - G @ cG - Phi @ tau for V, G, Phi, tau in zip(Vs, self.Gs, self.Phis, taus)], cG, taus

    def project(self, Vs: list[np.ndarray], coefficients: bool = False):
        """(I − P)V stacked in record order, for V given per group (members, rows, k); with
        ``coefficients`` also (c_G (p, k), [c_τ per group (members, p, k)]), V ≈ A c."""
        if self.normal is not None:
            Rg, cG, taus = self._normal_project(Vs)
            R = self._stacked(Rg)
            return (R, cG, taus) if coefficients else R
        Vb = self._stacked([V - fac.Q @ (fac.Q.T @ V) for fac, V in zip(self.facs, Vs)])
        QG = self.facG.Q
        R = Vb - QG @ (QG.T @ Vb)
        if not coefficients:
            return R
        cG = _qr_solve(self.facG, Vb)
        taus = [np.stack([_qr_solve(fac, V[k] - G[k] @ cG) for k in range(len(V))])
                for fac, V, G in zip(self.facs, Vs, self.Gs)]
        return R, cG, taus

    def solve(self, Vs: list[np.ndarray]):
        """``project`` with coefficients; the normal equations' solution refined once from its
        own residual, V − A(c + δ) = R − Aδ with δ the least squares of R (class docstring)."""
        if self.normal is None:
            return self.project(Vs, coefficients=True)
        Rg, cG, taus = self._normal_project(Vs)
        Rg, dG, dtaus = self._normal_project(Rg)
        return self._stacked(Rg), cG + dG, [t + d for t, d in zip(taus, dtaus)]


@dataclass
class _QR:
    """Column-scaled QR of M (``_qr``): M/scale = Q R[:, pivots] on the first ``rank`` columns."""

    Q: np.ndarray
    R: np.ndarray
    pivots: np.ndarray
    rank: int
    scale: np.ndarray


def _qr(M: np.ndarray) -> _QR:
    """Column-scaled QR of M (rows ≥ columns), M/scale = Q R[:, pivots].

    By CholeskyQR2 (R₁ from the Cholesky factor of the Gram matrix, Q₁ = M R₁⁻¹, and the same
    again on Q₁: Gram products and two small triangular inverses, faster than pivoted
    Householder at these shapes), accepted when Q₁ᵀQ₁ is within CHOLQR_MAX_DRIFT of I, which makes the
    second pass orthogonal to rounding (Fukaya, Nakatsukasa et al., SIAM J. Sci. Comput.
    2014/2020). Otherwise, near rank deficiency, column-pivoted Householder truncated at the
    numerical rank, as LAPACK's gelsy."""
    n = M.shape[1]
    G = M.T @ M
    scale = np.sqrt(np.diag(G))
    scale[scale == 0] = 1.0
    if 0 < n <= M.shape[0]:
        try:
            # the scaled Gram (M/scale)ᵀ(M/scale) from M's, and M/scale R⁻¹ as one product with the
            # small S⁻¹R⁻¹: no scaled copy of M, and no triangular solve with thousands of
            # right-hand sides (BLAS-2 bound)
            eye = np.eye(n)
            R1 = linalg.cholesky(G / np.outer(scale, scale), check_finite=False)
            Q1 = M @ (linalg.solve_triangular(R1, eye, check_finite=False) / scale[:, None])
            G1 = Q1.T @ Q1
            if np.max(np.abs(G1 - eye)) < CHOLQR_MAX_DRIFT:
                R2 = linalg.cholesky(G1, check_finite=False)
                return _QR(Q1 @ linalg.solve_triangular(R2, eye, check_finite=False), R2 @ R1, np.arange(n), n, scale)
        except linalg.LinAlgError:
            pass
    Q, R, piv = linalg.qr(M / scale, mode="economic", pivoting=True, check_finite=False)
    d = np.abs(np.diag(R))
    rank = int(np.sum(d > d[0] * max(M.shape) * np.finfo(float).eps)) if len(d) else 0
    return _QR(Q[:, :rank], R[:rank, :rank], piv, rank, scale)


def _qr_solve(fac: _QR, b: np.ndarray) -> np.ndarray:
    """A basic least-squares solution x of M x ≈ b (a vector or columns) from ``_qr(M)``."""
    x = np.zeros((len(fac.scale),) + b.shape[1:])
    x[fac.pivots[:fac.rank]] = linalg.solve_triangular(fac.R, fac.Q.T @ b, check_finite=False)
    return x / (fac.scale[:, None] if b.ndim == 2 else fac.scale)


def fit_poles(prob: ModalProblem, f0, z0, a0, max_nfev: int = 60, give_up_above: float | None = None,
              ftol: float = FTOL) -> LMResult:
    """min_α ‖r(α)‖² of ``prob`` by ``levmar.levenberg_marquardt`` from the poles (f0 Hz, z0, a0 1/s).

    α their log-parameters, bounded: frequencies within the fitted band, 10⁻⁵ ≤ ζ ≤ 0.95,
    RATE_MIN ≤ a ≤ RATE_MAX_DT/Δt (the start clipped inside).

    The result's ``x`` is α, ``cost`` the weighted ‖r‖², ``jac`` the Jacobian at α and ``gain``
    the Gauss–Newton predicted reduction left at α. ``converged`` is False when it stopped at
    ``max_nfev``, or gave up: with ``give_up_above``, at any accepted point (the first included)
    where F − TRIAL_HOPELESS × its Gauss–Newton predicted reduction is above it (the cost will not
    get below it in the evaluations a trial has).

    Parameters
    ----------
    prob : ModalProblem
    f0, z0, a0 : array_like
        Start modes (Hz, damping) and real rates (1/s).
    max_nfev : int
        Residual evaluations at most.
    give_up_above : float, optional
        Cost a trial must be able to reach.
    ftol : float
        Relative cost change that ends the fit.

    Returns
    -------
    LMResult
    """
    m = len(f0)
    alpha0 = np.log(np.concatenate([f0, np.clip(z0, 1e-4, 0.9), a0]))
    lo = np.concatenate([np.full(m, np.log(prob.f_lo)), np.full(m, np.log(ZETA_MIN)),
                         np.full(len(a0), np.log(RATE_MIN))])
    hi = np.concatenate([np.full(m, np.log(prob.f_hi)), np.full(m, np.log(0.95)),
                         np.full(len(a0), np.log(RATE_MAX_DT / prob.dt))])
    alpha0 = np.clip(alpha0, lo + 1e-9, hi - 1e-9)
    if len(alpha0) == 0:
        r = prob.residual(alpha0, 0)
        return LMResult(x=alpha0, cost=float(np.sum(r ** 2)), jac=np.zeros((len(r), 0)), converged=True,
                        nfev=1, gain=0.0)
    hopeless = None if give_up_above is None else (
        lambda F, gain, _nfev: F - TRIAL_HOPELESS * gain > give_up_above)
    return levenberg_marquardt(lambda x: prob.residual(x, m), lambda x: prob.jac(x, m), alpha0, lo, hi,
                               max_nfev=max_nfev, ftol=ftol, hopeless=hopeless)


def bic(cost: float, sigma0: float, p: int, L: int) -> float:
    """BIC = cost/σ₀ + p ln(2L) of a model of p parameters on L complex lines (module docstring).

    Parameters
    ----------
    cost : float
        ‖r‖², weighted.
    sigma0 : float
        The noise level the cost is compared at (a cost per degree of freedom).
    p : int
        Real parameters of the model.
    L : int
        Complex lines fitted (2L real residuals).

    Returns
    -------
    float
    """
    return cost / sigma0 + p * np.log(2 * L)


def bic_cost(value: float, sigma0: float, p: int, L: int) -> float:
    """The cost at which a model of p parameters on L lines has BIC ``value``: :func:`bic`
    solved for the cost.

    Parameters
    ----------
    value : float
        The BIC.
    sigma0 : float
        The noise level, as for :func:`bic`.
    p : int
        Real parameters of the model.
    L : int
        Complex lines fitted.

    Returns
    -------
    float
    """
    return (value - p * np.log(2 * L)) * sigma0


def mode_intervals(f_hz: np.ndarray, damping: np.ndarray, sd_ln_f: np.ndarray, sd_ln_zeta: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """95 % Wald intervals of the modes' f and ζ, (modes, 2) each, from the standard errors of
    ln f and ln ζ, the parameters fitted: positive, asymmetric where σ is not small, ζ's cut
    at 1 (a pole pair has ζ ≤ 1). A σ of hundreds gives an unbounded interval, inf, said by
    the value rather than by an overflow warning.
    """
    with np.errstate(over="ignore"):
        ci_f = np.asarray(f_hz, float)[:, None] * np.exp(np.outer(sd_ln_f, [-Z95, Z95]))
        ci_z = np.minimum(np.asarray(damping, float)[:, None] * np.exp(np.outer(sd_ln_zeta, [-Z95, Z95])), 1.0)
    return ci_f, ci_z


def mode_resolved(f_hz: float, damping: float, ci_freq: Sequence[float], ci_damping: Sequence[float],
                  f_top: float) -> bool:
    """Whether the data pin a mode: inside the fitted band (up to ``f_top``, Hz), its 95 %
    frequency interval ``ci_freq`` within its own half-power bandwidth 2ζf, and its damping
    interval ``ci_damping`` within a factor of 2 of ζ either way.

    A pair the fit put on noise (undamped ringing at ZETA_MIN, a filler at the band's edge, the
    surplus of a forced order: on a 10-mode structure fitted with 16 or 24, ζ intervals 6-7 times
    wide or more) fails it: it is then reported ``resolved: false``, not as a mode.
    """
    (f_lo, f_hi), (z_lo, z_hi) = ci_freq, ci_damping
    finite = bool(np.all(np.isfinite([f_lo, f_hi, z_lo, z_hi])))
    return bool(finite and f_hz <= f_top and f_hi - f_lo <= 2 * damping * f_hz
                and z_lo >= damping / 2 and z_hi <= 2 * damping)


def _n_params(prob: ModalProblem, m: int, r: int) -> int:
    """Real parameters of a model of m modes and r real poles: the poles, and the linear
    coefficients of G and of every record's transient."""
    return 2 * m + r + (1 + prob.nI + 2 * m + r) * (1 + len(prob.data))


def refine_modal(data: list[LineData], dt: float, freq0: Sequence[float], damp0: Sequence[float],
                 rates0: Sequence[float] = (), *, select: bool = True, max_add: int = 4,
                 n_modes: int | None = None, integrators: int = 1, polish: bool = True,
                 progress: Callable[[float, str], None] | None = None) -> ModalFit:
    """Minimise Σ_s Σ_k |Y_s(k) − G(z_k) U_s(k) − T_s(z_k)|² / σ_s(k)² over the poles of G, starting
    from poles (Hz, damping, real rates 1/s), by variable projection (module docstring).

    Parameters
    ----------
    data : list of LineData
        Each record's lines (:func:`line_data`, :func:`thin_lines`).
    dt : float
        Sample time, s.
    freq0, damp0 : sequence of float
        Start modes, Hz and damping ratio.
    rates0 : sequence of float
        Start real poles' rates a_j, 1/s.
    select : bool
        Run the BIC pruning/adding described in the module docstring; otherwise the given
        poles are kept.
    max_add : int
        Modes the BIC may add at most, or as many as the model holds after the removals when
        that is more (a start from a subspace stage that merged close pairs misses modes in
        proportion to how many it has).
    n_modes : int, optional
        Force the number of modes (the BIC then chooses the real poles only): missing ones are
        added at the largest residual excess, surplus ones dropped (each time the one whose
        removal raises the cost least).
    integrators : int
        n_I, the number of z = 1 poles held fixed (module docstring).
    polish : bool
        False leaves a selected model at the selection's tolerance (one unit of the BIC): for
        a model that only picks the structure, refitted on other data after.
    progress : callable, optional
        ``(fraction, message)`` callback.

    Returns
    -------
    ModalFit

    Raises
    ------
    IdentificationError
        With fewer than 10 lines in all.
    """
    f0, z0 = np.asarray(freq0, float), np.asarray(damp0, float)
    # thousands of small least-squares solves: BLAS threads only add contention
    with one_blas_thread():
        return _refine(ModalProblem(data, dt, integrators), f0, z0, rates0, select=select, max_add=max_add,
                       n_modes=n_modes, polish=polish, progress=progress)


@dataclass
class _Selection:
    """What the steps of ``_refine`` hand on: the current model, its last fit and the BIC's reference.

    ``done``: ``alpha`` is a converged fit of the current structure (a polish would not move it).
    ``loose``: ``alpha`` is still the start fitted to START_UNITS units of the BIC only (``_start``)."""

    prob: ModalProblem
    alpha: np.ndarray               # log poles: m frequencies (Hz), m dampings, the real rates (1/s)
    m: int                          # modes
    cost: float                     # weighted ‖r‖² at alpha
    jac: np.ndarray                 # Jacobian of the weighted residual at alpha
    done: bool
    ftol: float                     # relative tolerance of the selection's fits
    polish: bool                    # the selected model is fitted on to FTOL
    start: tuple[np.ndarray, np.ndarray, np.ndarray]   # the start poles (f, ζ, a), modes sorted
    loose: bool = False
    left: float = 0.0               # the start fit's Gauss–Newton predicted reduction left (cost units)
    sigma0: float = 1.0             # the BIC's noise level: the start's cost per dof, or less (_add_modes)
    bic: float = 0.0                # BIC of the current model
    history: list[str] = field(default_factory=list)

    @property
    def poles(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(f Hz, ζ, a 1/s) of the current model."""
        return self.prob.split(self.alpha, self.m)

    @property
    def n_real(self) -> int:
        return len(self.alpha) - 2 * self.m

    def accept(self, fit: LMResult, m: int, done: bool) -> None:
        """Make ``fit`` (of m modes) the current model."""
        self.alpha, self.cost, self.jac, self.m, self.done = fit.x, fit.cost, fit.jac, m, done

    def set_reference(self) -> None:
        """σ₀ and the BIC from the current model, the start of the selection."""
        p = _n_params(self.prob, self.m, self.n_real)
        self.sigma0 = self.cost / max(2 * self.prob.L - p, 1)
        self.bic = bic(self.cost, self.sigma0, p, self.prob.L)

    def start_entry(self) -> str:
        return f"start: {self.m} modes, {self.n_real} real poles, BIC {self.bic:.1f}"


def _refine(prob: ModalProblem, freq0, damp0, rates0, *, select: bool, max_add: int, n_modes: int | None,
            polish: bool = True, progress: Callable[[float, str], None] | None = None) -> ModalFit:
    """``refine_modal`` on its problem: the start fit, then with a selection the BIC's removals
    (``_remove_poles``), additions (``_add_modes``) or the forced number of modes (``_force_modes``)
    and the polish (``_polish``); the intervals of the result (``_modal_fit``)."""
    if prob.L < 10:
        raise IdentificationError(f"only {prob.L} frequency lines in the fitting band: record too short")
    selecting = select or n_modes is not None
    sel = _start(prob, freq0, damp0, rates0, select=select, selecting=selecting, polish=polish)
    if selecting:
        if select:
            # with a forced number of modes the BIC chooses the real poles only: the forcing below
            # sets the modes, and would have to undo a mode the BIC removed or added
            _remove_poles(sel, first=0 if n_modes is None else sel.m)
            if n_modes is None:
                _add_modes(sel, max(max_add, sel.m))
        if n_modes is not None:
            _force_modes(sel, n_modes)
        _polish(sel, ftol=FTOL if polish else sel.ftol, drop=n_modes is None)
    if progress:
        progress(0.9, "refine: uncertainty")
    return _modal_fit(sel)


def _start(prob: ModalProblem, freq0, damp0, rates0, *, select: bool, selecting: bool, polish: bool) -> _Selection:
    """The fit of the start poles (modes sorted by frequency), and with ``selecting`` the BIC's reference.

    A fit that feeds a BIC decision needs its cost to one unit of the BIC's cost/σ₀, a relative
    1/dof (σ₀ = cost/dof), not to FTOL: the fits of the selection stop there (``ftol``), and are
    not ``done`` unless ``polish`` is off. With ``select`` the start, only the parent of the
    removals' trials, is fitted to START_UNITS units of the BIC (``loose``; ``left``, its
    predicted gain left, in cost): ``_remove_poles`` fits it to one unit when no trial beats it."""
    f, z, a = (np.asarray(x, float) for x in (freq0, damp0, rates0))
    order = np.argsort(f)
    f, z = f[order], z[order]
    m = len(f)
    ftol = max(FTOL, 1.0 / max(2 * prob.L - _n_params(prob, m, len(a)), 1)) if selecting else FTOL
    fit = fit_poles(prob, f, z, a, max_nfev=25, ftol=START_UNITS * ftol if select else ftol)
    loose = select and fit.gain > ftol * fit.cost
    done = fit.converged and not loose and (not selecting or not polish)
    sel = _Selection(prob, fit.x, m, fit.cost, fit.jac, done=done, ftol=ftol, polish=polish, start=(f, z, a),
                     loose=loose, left=fit.gain)
    if selecting:
        sel.set_reference()
        sel.history.append(sel.start_entry())
    return sel


def _remove_poles(sel: _Selection, *, first: int) -> None:
    """Remove poles (modes, then real poles, from index ``first`` on) one at a time while the BIC falls.

    The removals are ranked by the cost with the other poles held (``cheapest_removal``, from
    the projection's factors) and only the most dispensable one is refitted, as a trial of
    TRIAL_NFEV evaluations. A trial from a ``loose`` parent must beat it by TRIAL_HOPELESS × the
    parent's predicted gain left (the most its polish could still gain); if none does, the parent
    is fitted again from the start poles to one unit, the fit the selection would have had (a
    polish from where it stopped takes another path, and on the two-mass bench to another
    minimum), and the removals are ranked again from it."""
    prob = sel.prob
    while sel.m + sel.n_real > first or sel.loose:
        accepted = None
        if sel.m + sel.n_real > first:
            k, keep, mm = cheapest_removal(prob, sel.alpha, sel.m, sel.sigma0, range(first, sel.m + sel.n_real))
            p_trial = _n_params(prob, mm, len(keep) - 2 * mm)
            target = sel.bic - (TRIAL_HOPELESS * sel.left / sel.sigma0 if sel.loose else 0.0)
            trial = fit_poles(prob, *prob.split(sel.alpha[keep], mm), max_nfev=TRIAL_NFEV,
                         give_up_above=bic_cost(target, sel.sigma0, p_trial, prob.L), ftol=sel.ftol)
            b = bic(trial.cost, sel.sigma0, p_trial, prob.L)
            if b < target:
                accepted = trial
        if accepted is None:
            if not sel.loose:
                return
            fit = fit_poles(prob, *sel.start, max_nfev=25, ftol=sel.ftol)
            sel.accept(fit, sel.m, done=fit.converged and not sel.polish)
            sel.loose = False
            sel.set_reference()
            sel.history[-1] = sel.start_entry()
            continue
        f, _, a = sel.poles
        what = f"mode at {f[k]:.3f} Hz" if k < sel.m else f"real pole at {a[k - sel.m] / (2 * np.pi):.3f} Hz"
        sel.accept(accepted, mm, done=accepted.converged and not sel.polish)
        sel.bic, sel.loose = b, False
        sel.history.append(f"removed {what}: BIC {sel.bic:.1f}")


def _add_modes(sel: _Selection, max_add: int) -> None:
    """Add up to ``max_add`` modes, each at the frequency of the largest excess of smoothed residual
    power (``_largest_excess``), while a trial of TRIAL_NFEV evaluations lowers the BIC and the
    data resolve its new mode (``mode_resolved``).

    The BIC's noise level σ₀ is the start's cost per degree of freedom, or the current model's
    where that is less, as for Mallows' C_p the richest model's: the start's overstates the noise
    when the start misses modes (a close pair merged into one), and at that level the BIC refuses
    the mode that would separate them, leaving the merged model's other modes biased too. A mode
    the data do not pin is not added: at a richer model's noise level the residual structure
    around a close pair would otherwise take a third mode. Only the new mode is judged: the
    start's fillers (ζ 0.95 at the band's edge, which the polish drops) are unresolved whatever
    is added."""
    prob = sel.prob
    for _ in range(max_add):
        fa = _largest_excess(prob, sel.alpha, sel.m)
        if fa is None:
            return
        f, z, a = sel.poles
        p_now, p_trial = _n_params(prob, sel.m, len(a)), _n_params(prob, sel.m + 1, len(a))
        sigma0 = min(sel.sigma0, sel.cost / max(2 * prob.L - p_now, 1))
        now = bic(sel.cost, sigma0, p_now, prob.L)
        trial = fit_poles(prob, np.append(f, fa), np.append(z, 0.02), a, max_nfev=TRIAL_NFEV,
                          give_up_above=bic_cost(now, sigma0, p_trial, prob.L), ftol=sel.ftol)
        b = bic(trial.cost, sigma0, p_trial, prob.L)
        if b >= now:
            return
        ft, zt, _ = prob.split(trial.x, sel.m + 1)
        ci_f, ci_z = wald_intervals(ft, zt, trial.cost, trial.jac, 2 * prob.L - p_trial)
        if not mode_resolved(ft[-1], zt[-1], ci_f[-1], ci_z[-1], prob.f_hi):
            return
        sel.accept(trial, sel.m + 1, done=trial.converged and not sel.polish)
        sel.sigma0, sel.bic = sigma0, b
        sel.history.append(f"added mode near {fa:.3f} Hz: BIC {sel.bic:.1f}")


def wald_intervals(f_hz: np.ndarray, damping: np.ndarray, cost: float, jac: np.ndarray, dof: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The modes' 95 % intervals (:func:`mode_intervals`) of a fit in its log-poles (ln f of the
    modes, ln ζ, then the real poles' ln a).

    cov = σ̂² (JᵀJ)⁺ with σ̂² = cost/dof: the covariance of the poles at the fit's point, the
    linear coefficients projected out (variable projection's Jacobian).

    Parameters
    ----------
    f_hz, damping : numpy.ndarray
        The modes, in the order of the log-poles.
    cost : float
        ‖r‖², weighted.
    jac : numpy.ndarray
        ∂r/∂(log-poles) at the fit's point, (residuals, log-poles).
    dof : int
        Degrees of freedom of the residual, 2L − p.

    Returns
    -------
    ci_freq, ci_damping : numpy.ndarray
        (modes, 2) each.
    """
    m = len(f_hz)
    cov = cost / max(dof, 1) * linalg.pinv(jac.T @ jac) if jac.size else np.zeros((0, 0))
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    return mode_intervals(f_hz, damping, sd[:m], sd[m:2 * m])


def _force_modes(sel: _Selection, n_modes: int) -> None:
    """Remove the most dispensable mode (``cheapest_removal``) or add one at the largest residual
    excess until there are ``n_modes``, refitting after each."""
    prob = sel.prob
    while sel.m != n_modes:
        f, z, a = sel.poles
        if sel.m > n_modes:
            k, keep, m = cheapest_removal(prob, sel.alpha, sel.m, sel.sigma0, range(sel.m))
            sel.history.append(f"forced order: removed mode at {f[k]:.3f} Hz")
            fit = fit_poles(prob, *prob.split(sel.alpha[keep], m), max_nfev=30, ftol=sel.ftol)
        else:
            fa = _largest_excess(prob, sel.alpha, sel.m, threshold=0.0)
            sel.history.append(f"forced order: added mode near {fa:.3f} Hz")
            fit = fit_poles(prob, np.append(f, fa), np.append(z, 0.02), a, ftol=sel.ftol)
            m = sel.m + 1
        sel.accept(fit, m, done=fit.converged and not sel.polish)


def _polish(sel: _Selection, *, ftol: float, drop: bool) -> None:
    """Fit the selected model to convergence (to ``ftol``), and with ``drop`` remove what it cannot
    identify and fit again, at most twice.

    A mode pinned at the band edge is not identified, nor one pinned at ZETA_MIN (undamped
    ringing: a line in the data, such as the EMPS's 19.4 Hz, whose ζ interval spans a hundred
    decades), nor a real pole pinned at a rate bound: at RATE_MIN it is a third integrator in
    disguise, 1/(z − p) − 1/(z − 1) ≈ (p − 1)/(z − 1)² (the two-mass bench's friction below its
    10 Hz band), which leaves a pole at z = 1 the output barely sees. The last attempt's model
    is kept as fitted: a drop needs a refit."""
    prob = sel.prob
    for attempt in range(3):
        if not sel.done:
            fit = fit_poles(prob, *sel.poles, max_nfev=200, ftol=ftol)
            sel.accept(fit, sel.m, done=fit.converged)
        f, z, a = sel.poles
        ringing = z < ZETA_MIN * 1.05
        edge = (f > prob.f_hi * 0.98) | (f < prob.f_lo * 1.02) | ringing
        pinned = (a < RATE_MIN * 1.05) | (a > RATE_MAX_DT / prob.dt / 1.05)
        if not (np.any(edge) or np.any(pinned)) or not drop or attempt == 2:
            return
        for what, which in (("mode(s) at the band edge", edge & ~ringing),
                            ("undamped ringing (ζ at its bound)", ringing)):
            if np.any(which):
                sel.history.append(f"dropped {what}: " + ", ".join(f"{x:.3f} Hz" for x in f[which]))
        if np.any(pinned):
            sel.history.append("dropped real pole(s) at a rate bound: " + ", ".join(f"{x:.3g}/s" for x in a[pinned]))
        kept = np.flatnonzero(~edge)
        sel.alpha = sel.alpha[np.concatenate([kept, sel.m + kept, 2 * sel.m + np.flatnonzero(~pinned)])]
        sel.m, sel.done = len(kept), False


def _modal_fit(sel: _Selection) -> ModalFit:
    """The ``ModalFit`` of the current model: modes sorted by frequency, θ in that order, and the
    Wald intervals in ln f and ln ζ from σ̂² (JᵀJ)⁺ (module docstring)."""
    prob, m = sel.prob, sel.m
    f, z, a = sel.poles
    sol = prob.solve(sel.alpha, m)
    r = sol.residual
    n_par = _n_params(prob, m, len(a))
    idx = np.argsort(f)
    # the last fit's Jacobian is at alpha (levmar returns it at its x)
    ci_f, ci_z = (ci[idx] for ci in wald_intervals(f, z, float(r @ r), sel.jac, 2 * prob.L - n_par))
    # θ for a sorted modal order
    c0 = 1 + prob.nI
    perm = np.concatenate([np.arange(c0), np.ravel([[c0 + 2 * i, c0 + 1 + 2 * i] for i in idx]).astype(int),
                           c0 + 2 * m + np.arange(len(a))]).astype(int)
    return ModalFit(prob.dt, f[idx], z[idx], a, sol.theta[:sol.n_shared][perm], ci_f, ci_z, float(r @ r), prob.L,
                    n_par, sel.history, prob.nI)


def cheapest_removal(prob: ModalProblem, alpha: np.ndarray, m: int, sigma0: float,
                     which: Iterable[int]) -> tuple[int, np.ndarray, int]:
    """argmin_k ‖r_k‖² + p_k ln(2L) σ₀: the pole whose removal raises the penalised cost least.

    ‖r_k‖² is the cost without pole k, the other poles held (:meth:`ModalProblem.removal_costs`,
    else one linear solve each), p_k the parameters left (the BIC of the module docstring, in
    cost units).

    Parameters
    ----------
    prob : ModalProblem
    alpha : numpy.ndarray
        Log-poles of the current model.
    m : int
        Its modes.
    sigma0 : float
        The BIC's noise level σ₀ (cost per degree of freedom).
    which : iterable of int
        Candidates k: k < m mode k, else real pole k − m.

    Returns
    -------
    k : int
        The pole to remove.
    keep : numpy.ndarray
        Indices into ``alpha`` of the parameters left.
    m_left : int
        Modes left.
    """
    which = list(which)
    rise = prob.removal_costs(alpha, m, which)
    r = prob.residual(alpha, m)
    cost = float(r @ r)
    best = None
    for i, k in enumerate(which):
        keep = np.delete(np.arange(len(alpha)), [k, m + k] if k < m else [m + k])
        mm = m - (k < m)
        held = cost + rise[i] if rise is not None else float(np.sum(prob.residual(alpha[keep], mm) ** 2))
        c = held + _n_params(prob, mm, len(keep) - 2 * mm) * np.log(2 * prob.L) * sigma0
        if best is None or c < best[0]:
            best = (c, k, keep, mm)
    return best[1:]


def _smoothed_power(prob: ModalProblem, alpha: np.ndarray, m: int) -> list[np.ndarray]:
    r = prob.residual(alpha, m)
    out, i = [], 0
    for d in prob.data:          # each record's rows: [Re; Im] of its lines (``ModalProblem.solve``)
        n = len(d.z)
        e = r[i:i + n] ** 2 + r[i + n:i + 2 * n] ** 2
        out.append(uniform_filter1d(e, size=max(5, n // 400), mode="nearest") / 2)
        i += 2 * n
    return out


def _largest_excess(prob: ModalProblem, alpha: np.ndarray, m: int, threshold: float = 3.0) -> float | None:
    """Frequency where the smoothed weighted residual power is largest, if above ``threshold`` times
    its median (relative, so a uniformly mis-scaled noise estimate does not matter)."""
    best = (threshold, None)
    for d, pw in zip(prob.data, _smoothed_power(prob, alpha, m)):
        k = int(np.argmax(pw))
        rel = pw[k] / np.median(pw)
        if rel > best[0]:
            best = (rel, float(d.f[k]))
    return best[1]


@dataclass
class OutputErrorFit:
    """The model of :func:`output_error_fit` and, for one output, its modes' 95 % intervals.

    Attributes
    ----------
    matrices : tuple of numpy.ndarray
        (A, B, C, D) in modal form.
    freq_hz, damping : numpy.ndarray
        The pole pairs' f and ζ (of s = ln z/Δt), in the order of A's blocks.
    ci_freq, ci_damping : numpy.ndarray
        (pairs, 2): 95 % Wald intervals in ln f and ln ζ; empty without intervals, or when the
        fit stopped at max_nfev short of its optimum.
    """

    matrices: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    freq_hz: np.ndarray
    damping: np.ndarray
    ci_freq: np.ndarray
    ci_damping: np.ndarray


def output_error(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                 pieces: Sequence[tuple[np.ndarray, np.ndarray]], dt: float, *,
                 max_nfev: int = 300, ftol: float = 1e-8) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of :func:`output_error_fit`, without intervals.

    Parameters
    ----------
    A, B, C, D : numpy.ndarray
        The start model at ``dt``.
    pieces : sequence of (numpy.ndarray, numpy.ndarray)
        (u, y) records at ``dt``.
    dt : float
        Sample time, s.
    max_nfev : int
        ``least_squares``'s residual evaluations at most.
    ftol : float
        ``least_squares``'s relative cost change that ends the fit.

    Returns
    -------
    (A, B, C, D) : tuple of numpy.ndarray
        The refined model, in modal form.
    """
    return output_error_fit(A, B, C, D, pieces, dt, max_nfev=max_nfev, ftol=ftol).matrices


def output_error_fit(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                     pieces: Sequence[tuple[np.ndarray, np.ndarray]], dt: float, *,
                     max_nfev: int = 300, ftol: float = 1e-8, intervals: bool = False) -> OutputErrorFit:
    """Minimise Σ_s Σ_k (y_s[k] − ŷ_s[k])² over a discrete model: output-error (PEM) refinement.

    ŷ_s is the simulation of the model from the input u_s alone (x[k+1] = A x[k] + B u[k],
    ŷ = C x + D u, its own initial state x_s,0 per record), by ``scipy.optimize.least_squares``
    (trf, the Jacobian of :class:`OutputErrorProblem`). The model is parametrised in the real
    modal form of ``antid.identification.modalform`` (2.23–2.32): each pole pair as
    r·[[cos θ, sin θ], [−sin θ, cos θ]] with 0 < r < 1, each real pole λ with |λ| < 1, so every
    iterate is stable; rigid blocks (z = 1) stay fixed; B, C, D and the x_s,0 are free.
    This is what MATLAB's ``oe``/``pem`` refine after ``n4sid``: subspace estimates are not
    the minimum of the simulation error, this is. Meant for records of up to ~10⁴ samples
    (the Jacobian holds a simulation per pole parameter, entry of B and state).

    Intervals (``intervals``, one output): the time-domain residual is not white — wind
    through the structure colours it, with the modes' own resonances — so σ̂² (JᵀJ)⁻¹ is
    not its covariance. To first order θ̂ − θ = −(JᵀJ)⁻¹Jᵀv for the output noise v, and for
    stationary v its covariance is diagonal on the full-record DFT lines, E|V(k)|² = σ²(k):

        cov θ̂ = (JᵀJ)⁻¹ [Σ_s N_s⁻² Σ_k σ_s²(k) Re(J̃_s(k)ᴴ J̃_s(k))] (JᵀJ)⁻¹,

    J̃_s(k) the DFT over time of record s's rows of J (k over all N_s lines), σ_s²(k) by the
    local polynomial method on the record's own lines (``frf.lpm_noise_var``, the noise
    model of :func:`line_data`). Each pair's (ln f, ln ζ) by the delta method from its
    (r, θ): with a = ln r, s = (a ± jθ)/Δt, f = √(a² + θ²)/(2πΔt), ζ = −a/√(a² + θ²).

    Parameters
    ----------
    A, B, C, D : numpy.ndarray
        The start model at ``dt`` (m inputs, p outputs).
    pieces : sequence of (numpy.ndarray, numpy.ndarray)
        (u, y) records at ``dt``: u (N,) or (N, m), y (N,) or (N, p).
    dt : float
        Sample time, s.
    max_nfev : int
        Residual evaluations at most (``least_squares``'s).
    ftol : float
        ``least_squares``'s relative cost change that ends the fit.
    intervals : bool
        Also the pairs' 95 % intervals (one output only).

    Returns
    -------
    OutputErrorFit
    """
    from scipy import optimize  # here, not at import: a fifth of a second of start-up

    prob = OutputErrorProblem(A, B, C, D, pieces, dt)
    res = optimize.least_squares(prob.residual, prob.theta0, jac=prob.jacobian, bounds=(prob.lo, prob.hi),
                                 x_scale="jac", max_nfev=max_nfev, method="trf", ftol=ftol)
    Am, Bm, Cm, Dm, _ = prob.unpack(res.x)
    cols = _pair_columns(prob.blocks)   # each pair's r; its θ follows
    a, th = np.log(res.x[cols]), np.abs(res.x[cols + 1])
    rho = np.hypot(a, th)
    freq, zeta = rho / (2 * np.pi * dt), -a / rho
    ci_f = ci_z = np.zeros((0, 2))
    # a Wald interval is about the optimum: none where the fit stopped at max_nfev (status 0)
    if intervals and len(cols) and res.status > 0:
        if prob.p != 1:
            raise IdentificationError("output-error intervals are for one output")
        # a pair the data do not pin (one at |z| → 1, say) has σ of many units: its interval is
        # every ζ a pair can have, (0, 1), not an overflow
        sd = np.minimum(_oe_log_sd(res.jac, pieces, a, res.x[cols + 1], cols), 100.0)
        ci_f, ci_z = mode_intervals(freq, zeta, sd[:, 0], sd[:, 1])
    return OutputErrorFit((Am, Bm, Cm, Dm), freq, zeta, ci_f, ci_z)


class OutputErrorProblem:
    r"""The residual and Jacobian of :func:`output_error` in its parameters θ = [poles, B, C, D, x_s,0].

    Every derivative of the simulated output is itself a response of the model's (A, C):
    with x[k] the simulated state and E[l] a sequence driving the state,

    .. math::

        \partial\hat y[k] = \sum_{l<k} C A^{k-1-l} E[l] \;(+\, C A^k \partial x_0),

    E = (∂A/∂a) x for a pole parameter a, E = e_i u_j for B_ij, and ∂x_0 = e_i for an initial
    state (its own record only); ∂ŷ/∂C_oj = x_j and ∂ŷ/∂D_oj = u_j on output o. So one batched
    :func:`antid.lti.simulate_discrete` of (A, I, C, 0) per record gives them all: exact where
    finite differences are not, and one simulation's overhead instead of one per parameter.

    Parameters
    ----------
    A, B, C, D : numpy.ndarray
        The start model.
    pieces : sequence of (numpy.ndarray, numpy.ndarray)
        (u, y) records.
    dt : float
        Sample time, s.
    """

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                 pieces: Sequence[tuple[np.ndarray, np.ndarray]], dt: float):
        from antid.identification.modalform import modal_form

        mf = modal_form(A, B, C, D, dt=dt)
        rigid = len(mf.modes) and mf.modes[0].kind == "rigid"
        self.blocks = [(sl, "fixed" if (rigid and k == 0) else ("pair" if sl.stop - sl.start == 2 else "real"))
                       for k, sl in enumerate(mf.blocks)]
        self.A0 = mf.A
        n = mf.A.shape[0]
        p0, lo, hi = [], [], []
        for sl, kind in self.blocks:
            if kind == "pair":
                s_, w_ = mf.A[sl.start, sl.start], mf.A[sl.start, sl.start + 1]
                p0 += [min(np.hypot(s_, w_), 1 - 1e-6), np.arctan2(w_, s_)]
                lo += [0.0, -np.pi]
                hi += [1 - 1e-7, np.pi]
            elif kind == "real":
                p0.append(float(np.clip(mf.A[sl.start, sl.start], -1 + 1e-6, 1 - 1e-6)))
                lo.append(-1 + 1e-7)
                hi.append(1 - 1e-7)
        self.na = len(p0)
        self.n, self.m, self.p = n, mf.B.shape[1], mf.C.shape[0]
        self.pieces = [(np.asarray(u, float).reshape(len(u), -1), np.asarray(y, float)) for u, y in pieces]
        theta0 = np.concatenate([p0, mf.B.ravel(), mf.C.ravel(), mf.D.ravel(), np.zeros(len(pieces) * n)])
        self.lo = np.concatenate([lo, np.full(len(theta0) - self.na, -np.inf)])
        self.hi = np.concatenate([hi, np.full(len(theta0) - self.na, np.inf)])
        self.theta0 = np.clip(theta0, self.lo, self.hi)

    def unpack(self, th: np.ndarray):
        """(A, B, C, D, X0 (records × n)) of θ."""
        n, m, p, na = self.n, self.m, self.p, self.na
        Am = self.A0.copy()
        i = 0
        for sl, kind in self.blocks:
            if kind == "pair":
                r, t = th[i:i + 2]
                Am[sl, sl] = r * np.array([[np.cos(t), np.sin(t)], [-np.sin(t), np.cos(t)]])
                i += 2
            elif kind == "real":
                Am[sl, sl] = th[i]
                i += 1
        k = na
        Bm = th[k:k + n * m].reshape(n, m)
        Cm = th[k + n * m:k + n * m + p * n].reshape(p, n)
        k += n * m + p * n
        Dm = th[k:k + p * m].reshape(p, m)
        return Am, Bm, Cm, Dm, th[k + p * m:].reshape(len(self.pieces), n)

    def residual(self, th: np.ndarray) -> np.ndarray:
        """y − ŷ of every record, each (N,) or its (N, p) raveled, concatenated."""
        Am, Bm, Cm, Dm, X0 = self.unpack(th)
        out = []
        for (u, y), x in zip(self.pieces, X0):
            ys = simulate_discrete(Am, Bm, Cm, Dm, u, x)
            out.append((y - ys[:, 0]) if np.ndim(y) == 1 else (y - ys).ravel())
        return np.concatenate(out)

    def _pole_derivatives(self, th: np.ndarray) -> list[np.ndarray]:
        """∂A/∂a for each pole parameter a, in θ's order."""
        out, i = [], 0
        for sl, kind in self.blocks:
            if kind == "fixed":
                continue
            if kind == "pair":
                r, t = th[i:i + 2]
                c, s_ = np.cos(t), np.sin(t)
                for blk in (np.array([[c, s_], [-s_, c]]), r * np.array([[-s_, c], [-c, -s_]])):
                    dA = np.zeros((self.n, self.n))
                    dA[sl, sl] = blk
                    out.append(dA)
                i += 2
            else:
                dA = np.zeros((self.n, self.n))
                dA[sl, sl] = 1.0
                out.append(dA)
                i += 1
        return out

    def jacobian(self, th: np.ndarray) -> np.ndarray:
        """∂(y − ŷ)/∂θ, the rows of :meth:`residual` (class docstring)."""
        Am, Bm, Cm, Dm, X0 = self.unpack(th)
        n, m, p, na, S = self.n, self.m, self.p, self.na, len(self.pieces)
        dAs = self._pole_derivatives(th)
        eye, cols = np.eye(n), len(th)
        rows = []
        for s, ((u, _), x0) in enumerate(zip(self.pieces, X0)):
            N = len(u)
            X = simulate_discrete(Am, Bm, eye, np.zeros((n, m)), u, x0)          # (N, n) states
            # batch: pole parameters, B's entries, then the initial states
            E = np.zeros((na + n * m + n, N, n))
            for a, dA in enumerate(dAs):
                E[a] = X @ dA.T
            for i in range(n):
                E[na + i * m:na + (i + 1) * m, :, i] = u.T
            starts = np.zeros((len(E), n))
            starts[na + n * m:] = eye
            dY = simulate_discrete(Am, eye, Cm, np.zeros((p, n)), E, starts)    # (batch, N, p)
            J = np.zeros((N, p, cols))
            J[:, :, :na + n * m] = dY[:na + n * m].transpose(1, 2, 0)
            k = na + n * m
            for o in range(p):
                J[:, o, k + o * n:k + (o + 1) * n] = X
                J[:, o, k + p * n + o * m:k + p * n + (o + 1) * m] = u
            k += p * n + p * m
            J[:, :, k + s * n:k + (s + 1) * n] = dY[na + n * m:].transpose(1, 2, 0)
            rows.append(J.reshape(N * p, cols))
        return -np.concatenate(rows) if S else np.zeros((0, cols))


def _pair_columns(blocks) -> np.ndarray:
    """Index of each pole pair's r in ``output_error_fit``'s parameters (pairs 2, real poles 1, fixed 0)."""
    out, i = [], 0
    for _, kind in blocks:
        if kind == "pair":
            out.append(i)
        i += {"pair": 2, "real": 1}.get(kind, 0)
    return np.array(out, int)


def _oe_log_sd(J: np.ndarray, pieces, a: np.ndarray, th: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(pairs, 2): σ of ln f and ln ζ of ``output_error_fit``'s pairs (a = ln r, θ signed), from the
    residual Jacobian J (rows record by record) and each record's noise σ²(k) (the covariance
    of its docstring)."""
    H = linalg.pinv(J.T @ J)
    meat, row = np.zeros_like(H), 0
    for u, y in pieces:
        n = len(y)
        U, Y = np.fft.rfft(u, axis=0), np.fft.rfft(y, axis=0)
        if U.ndim == 2:                       # several inputs: (m, lines) for the local polynomial
            U = U.T
        var = lpm_noise_var(U, Y.ravel(), half_width=5)
        Jf = np.fft.rfft(J[row:row + n], axis=0)
        # the two-sided sum over all n lines from the one-sided ones: 0 and n/2 once
        w = np.full(len(var), 2.0)
        w[0] = 1.0
        if n % 2 == 0:
            w[-1] = 1.0
        meat += ((Jf.conj().T * (w * var)) @ Jf).real / n ** 2
        row += n
    cov = H @ meat @ H
    rho2 = a ** 2 + th ** 2
    # ln f = ½ ln(a² + θ²) + const, ln ζ = ln(−a) − ½ ln(a² + θ²); a = ln r, so ∂/∂r = (1/r) ∂/∂a
    r = np.exp(a)
    g = np.zeros((2, len(cols), J.shape[1]))
    k = np.arange(len(cols))
    g[0, k, cols], g[0, k, cols + 1] = a / rho2 / r, th / rho2
    g[1, k, cols], g[1, k, cols + 1] = (1 / a - a / rho2) / r, -th / rho2
    var_lf = np.einsum("ij,jk,ik->i", g[0], cov, g[0])
    var_lz = np.einsum("ij,jk,ik->i", g[1], cov, g[1])
    return np.sqrt(np.clip(np.column_stack([var_lf, var_lz]), 0, None))
