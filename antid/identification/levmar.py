"""Bound-constrained Levenberg–Marquardt for small nonlinear least squares with an analytic Jacobian.

Minimises F(x) = ‖r(x)‖² over lo ≤ x ≤ hi. Each iteration solves the damped normal
equations on the free parameters (those not held at a bound by the gradient),

    (JᵀJ + μ D²) δ = −Jᵀr,       D² = diag of JᵀJ, the running maximum (Moré 1978),

and takes x⁺ = clip(x + δ) when the actual reduction F(x) − F(x⁺) is a positive fraction
ρ of the reduction the linear model predicts, pred = −(2 gᵀδ + δᵀJᵀJδ); μ then shrinks by
max(1/3, 1 − (2ρ − 1)³), else it grows by ν = 2, 4, 8, … (Madsen, Nielsen & Tingleff,
"Methods for non-linear least squares problems", 2nd ed. 2004, algorithm 3.16).

Why not ``scipy.optimize.least_squares``: its trust-region reflective method spends an SVD of
J and some bookkeeping per iteration (a fifth of antid's refinement), and it can only stop
on a step already taken: a fit started at the optimum of nearly the same data (the all-data
refit of ``antid.identification.refine``) costs it three evaluations where one Jacobian shows convergence.
Here a point is converged when the Gauss–Newton step on the free parameters predicts a
relative reduction below ``ftol`` (the linear model's best gain: nothing left to take), or
an accepted step gained less than that (trf's test), or the step is below ``xtol``.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import linalg

MU_MAX = 1e12     # damping beyond which no step can reduce F (a local minimum at rounding level)


@dataclass
class LMResult:
    """The point where :func:`levenberg_marquardt` stopped, as ``scipy.optimize.OptimizeResult``.

    Attributes
    ----------
    x : numpy.ndarray
        The parameters.
    cost : float
        F(x) = ‖r(x)‖² (scipy's ``cost`` is half of it).
    jac : numpy.ndarray
        J at x, rows × len(x).
    converged : bool
        False when it stopped at ``max_nfev`` or by ``hopeless``.
    nfev : int
        Residual evaluations made.
    gain : float
        The Gauss–Newton predicted reduction of F from x: what is left to gain.
    """

    x: np.ndarray
    cost: float
    jac: np.ndarray
    converged: bool
    nfev: int
    gain: float


def _free(x: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Parameters the descent direction −g does not push through the bound they sit on."""
    return ~(((x <= lo) & (g > 0)) | ((x >= hi) & (g < 0)))


def _step(H: np.ndarray, g: np.ndarray, free: np.ndarray, scale: np.ndarray, mu: float) -> np.ndarray:
    """δ solving (H + μ diag scale²) δ = −g on the free parameters, 0 on the others: in the
    variables scaled by ``scale`` (the system's diagonal is then 1 + μ), by Cholesky."""
    d = np.zeros(len(g))
    k = np.flatnonzero(free)
    if len(k):
        s = scale[k]
        M = H[np.ix_(k, k)] / np.outer(s, s) + mu * np.eye(len(k))
        try:
            d[k] = -linalg.cho_solve(linalg.cho_factor(M, check_finite=False), g[k] / s, check_finite=False) / s
        except linalg.LinAlgError:          # singular JᵀJ at μ ≈ 0: the minimum-norm step
            d[k] = -linalg.lstsq(M, g[k] / s, check_finite=False)[0] / s
    return d


def levenberg_marquardt(fun: Callable[[np.ndarray], np.ndarray], jac: Callable[[np.ndarray], np.ndarray],
                        x0: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, max_nfev: int = 100,
                        ftol: float = 1e-6, xtol: float = 1e-10, mu0: float = 1e-3,
                        hopeless: Callable[[float, float, int], bool] | None = None) -> LMResult:
    """Minimise F(x) = ‖fun(x)‖² for lo ≤ x ≤ hi from x0 (clipped into the bounds).

    Each iteration solves (JᵀJ + μ D²) δ = −Jᵀr on the free parameters (module docstring).

    Parameters
    ----------
    fun : callable
        The residual vector r(x).
    jac : callable
        Its Jacobian ∂r/∂x (rows × len(x)), only asked at points whose residual was the last
        computed (a caller may cache the factorisation).
    x0, lo, hi : numpy.ndarray
        Start and bounds (``-inf``/``inf`` for none).
    max_nfev : int
        Residual evaluations at most (the first included); then ``converged`` is False.
    ftol : float
        Relative reduction of F below which a point is converged (module docstring).
    xtol : float
        Relative step size below which a point is converged.
    mu0 : float
        Initial damping relative to D² (small: the starts here are close, Gauss–Newton first).
    hopeless : callable, optional
        Called at each accepted point with (F, the Gauss–Newton predicted reduction,
        evaluations so far); True stops the fit there, unconverged (a caller that only needs
        to know whether F can fall below some level gives up on a fit that will not get there).

    Returns
    -------
    LMResult
        The last accepted point, its cost, Jacobian and predicted gain left.

    References
    ----------
    K. Madsen, H. B. Nielsen, O. Tingleff, "Methods for non-linear least squares problems",
    2nd ed., 2004, algorithm 3.16. J. J. Moré, "The Levenberg–Marquardt algorithm:
    implementation and theory", Lecture Notes in Mathematics 630, 1978.
    """
    x = np.clip(np.asarray(x0, float), lo, hi)
    r = fun(x)
    F, nfev = float(r @ r), 1
    J = jac(x)
    dsq = np.zeros(len(x))
    mu, nu = mu0, 2.0

    def linear_model():
        """JᵀJ, Jᵀr, the free set, the column scale and the Gauss–Newton predicted gain at x."""
        nonlocal dsq
        H, g = J.T @ J, J.T @ r
        dsq = np.maximum(dsq, np.diag(H))
        scale = np.sqrt(np.where(dsq > 0, dsq, 1.0))
        free = _free(x, g, lo, hi)
        gn = _step(H, g, free, scale, 1e-12)          # Gauss–Newton: the linear model's best gain
        return H, g, free, scale, float(-(2 * g @ gn + gn @ H @ gn))

    while True:
        H, g, free, scale, best_gain = linear_model()
        if best_gain <= ftol * F:
            return LMResult(x, F, J, True, nfev, best_gain)
        if hopeless is not None and hopeless(F, best_gain, nfev):
            return LMResult(x, F, J, False, nfev, best_gain)
        while True:
            if nfev >= max_nfev:
                return LMResult(x, F, J, False, nfev, best_gain)
            d = _step(H, g, free, scale, mu)
            xn = np.clip(x + d, lo, hi)
            d = xn - x
            if np.linalg.norm(d) <= xtol * (np.linalg.norm(x) + xtol):
                return LMResult(x, F, J, True, nfev, best_gain)
            pred = -(2 * g @ d + d @ H @ d)
            rn = fun(xn)
            nfev += 1
            Fn = float(rn @ rn)
            rho = (F - Fn) / pred if pred > 0 else -1.0
            if rho > 1e-4:
                break
            mu, nu = mu * nu, nu * 2
            if mu > MU_MAX:
                return LMResult(x, F, J, True, nfev, best_gain)
        gained = F - Fn
        x, r, F = xn, rn, Fn
        J = jac(x)
        mu, nu = mu * max(1 / 3, 1 - (2 * rho - 1) ** 3), 2.0
        if gained <= ftol * (F + gained):
            return LMResult(x, F, J, True, nfev, linear_model()[4])
