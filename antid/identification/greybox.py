"""Grey-box fit of named physical parameters to a measured frequency response.

The parameters are positive physical quantities, so the optimiser works on
``p = log(theta)``: steps are relative, positivity holds by construction, and the
Jacobian columns are already scaled (d r / d log theta = theta d r / d theta). The
residual is the weighted complex log-ratio of model and measurement,

    r_k = w_k log(H_model(f_k; theta) / H_meas(f_k)),   split into (Re, Im),

i.e. log-magnitude error [neper] and phase error [rad], each weighted by
``w_k = sqrt(2) |H_k| / sigma_k`` (``sigma_k`` the FRF's standard deviation: a complex
perturbation ``dH`` puts variance ``sigma^2 / (2 |H|^2)`` on each of ``Re``, ``Im`` of
``log H``). Resonances and anti-resonances weigh alike whatever their level, and the
fit is invariant to the units of input and output.

Covariance (delta method / Gauss-Newton): ``cov(p) = s^2 (J^T J)^+`` with ``s^2`` the
residual variance per degree of freedom (1 when the weights are right, larger under
model error, so the intervals widen honestly). A parameter is reported
``identifiable=False`` and held at its prior value when the data leave it
undetermined: a flat cost direction (singular value of the scaled Jacobian below
``rcond`` times the largest), a 95 % interval wider than the value itself
(``1.96 std(log theta) > log 2``, i.e. a factor-2 interval), or a correlation with an
identifiable parameter of ``|rho| > max_corr``; the rest are then fitted again. Exactly
flat directions are already screened out at the start (central-difference Jacobian at
the prior), so the optimiser never wanders along them.

The optimiser is ``scipy.optimize.least_squares`` (trust-region reflective, 2-point
Jacobian); only the residual, the covariance and the identifiability test are written
here.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from antid.errors import IdentificationError

Z95 = 1.959963984540054   # the 97.5 % point of the standard normal: two-sided 95 % intervals


@dataclass
class GreyBoxFit:
    """Result of :func:`fit_log_parameters`: cov(log θ) = s² (JᵀJ)⁺ over the identifiable names.

    Attributes
    ----------
    values : dict of str to float
        Fitted value per name (the prior value where not identifiable).
    ci95 : dict of str to (float, float) or None
        95 % interval exp(log θ ± 1.96 σ), None where not identifiable.
    identifiable : dict of str to bool
        Whether the data determine the parameter (module docstring).
    free : list of str
        The identifiable names, the order of ``cov_log``.
    cov_log : numpy.ndarray
        Covariance of ``log(theta)`` over ``free``.
    cost : float
        ``0.5 sum r^2`` at the solution.
    s2 : float
        Residual variance per degree of freedom (1 when the weights are right).
    singular_values : numpy.ndarray
        Of the scaled Jacobian over all names at the start (the prior).
    n_residuals : int
        Real residuals: twice the lines.
    """

    values: dict[str, float]
    ci95: dict[str, tuple[float, float] | None]
    identifiable: dict[str, bool]
    free: list[str]
    cov_log: np.ndarray
    cost: float
    s2: float
    singular_values: np.ndarray
    n_residuals: int


def log_ratio_residual(H_model: np.ndarray, H_meas: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """r_k = w_k log(H_model,k / H_meas,k), stacked as (Re, Im): log-magnitude and phase errors.

    Parameters
    ----------
    H_model, H_meas : numpy.ndarray
        Complex responses at the same lines.
    weight : numpy.ndarray
        w_k per line (:func:`frf_weight`).

    Returns
    -------
    numpy.ndarray
        2 × lines real residuals; the phase wraps to (-pi, pi].
    """
    r = weight * np.log(H_model / H_meas)
    return np.concatenate([r.real, r.imag])


def frf_weight(H: np.ndarray, H_std: np.ndarray | None) -> np.ndarray:
    """w_k = √2 |H_k| / std(H_k): each of Re, Im of log H then has unit variance (module docstring).

    Parameters
    ----------
    H : numpy.ndarray
        Measured complex response.
    H_std : numpy.ndarray or None
        Its standard deviation per line (``antid.identification.frf.FRF.H_std``), floored at
        10⁻⁶ max |H| so that a noise-free line gets no infinite weight; None weighs every line 1.

    Returns
    -------
    numpy.ndarray
        The weight per line.
    """
    if H_std is None:
        return np.ones(np.shape(H))
    sd = np.asarray(H_std, dtype=float)
    floor = 1e-6 * np.max(np.abs(H))  # a noise-free line must not get infinite weight
    return np.sqrt(2.0) * np.abs(H) / np.maximum(sd, floor)


def fit_log_parameters(model: Callable[[Mapping[str, float]], np.ndarray], H: np.ndarray,
                       weight: np.ndarray, prior: Mapping[str, float], names: Sequence[str], *,
                       rcond: float = 1e-6, max_corr: float = 0.995,
                       bounds_factor: float = 1e3) -> GreyBoxFit:
    """Minimise Σ_k |w_k log(H_model(f_k; θ) / H_k)|² over log θ of ``names`` (a subset of ``prior``'s keys).

    Parameters
    ----------
    model : callable
        theta (all of ``prior``'s names -> value) -> complex response at the measured lines,
        same shape as ``H``.
    H, weight : numpy.ndarray
        Measured response and per-line weight (:func:`frf_weight`).
    prior : mapping of str to float
        Starting (analytical) values, also the values held for parameters the data cannot
        identify; all must be > 0.
    names : sequence of str
        Parameters to fit.
    rcond, max_corr : float
        Identifiability thresholds (module docstring).
    bounds_factor : float
        Each parameter is searched within prior/factor .. prior*factor.

    Returns
    -------
    GreyBoxFit
        Values, 95 % intervals, identifiability and covariance.

    Raises
    ------
    IdentificationError
        For a name not in ``prior``, a prior value ≤ 0, fewer lines than parameters, or a
        model response that is not finite at the start.
    """
    names = list(names)
    bad = [n for n in names if n not in prior]
    if bad:
        raise IdentificationError(f"unknown parameter(s) {', '.join(bad)}; known: {', '.join(prior)}")
    nonpos = [n for n in names if not prior[n] > 0]
    if nonpos:
        raise IdentificationError(f"parameter(s) {', '.join(nonpos)} must start > 0 for a log-parametrised fit")
    H = np.asarray(H)
    weight = np.asarray(weight, dtype=float)
    m = 2 * H.size
    if m <= len(names):
        raise IdentificationError(f"{H.size} frequency lines cannot determine {len(names)} parameters")

    theta = dict(prior)
    # exactly flat directions at the start (a parameter the response does not depend on)
    # would only make the optimiser wander: leave them out before the first fit
    J0 = _central_jacobian(_residual(model, H, weight, theta, list(names)), np.log([prior[n] for n in names]))
    first_sv = np.linalg.svd(J0, compute_uv=False)
    flat0 = _flat(J0, list(names), rcond)
    free = [n for n in names if n not in flat0]
    while free:
        res = _solve(model, H, weight, theta, free, bounds_factor)
        theta.update(zip(free, np.exp(res.x)))
        J = res.jac
        dof = max(m - len(free), 1)
        s2 = float(2 * res.cost / dof)
        cov = s2 * np.linalg.pinv(J.T @ J, rcond=rcond ** 2)
        drop = _unidentifiable(J, cov, free, rcond, max_corr)
        if not drop:
            break
        for n in drop:  # back to the analytical value: the data do not say otherwise
            theta[n] = prior[n]
        free = [n for n in free if n not in drop]
    if not free:
        cov = np.zeros((0, 0))
        s2 = float(2 * _cost(model, H, weight, theta) / m)
    cost = _cost(model, H, weight, theta)
    std = np.sqrt(np.diag(cov))
    ci: dict[str, tuple[float, float] | None] = {n: None for n in names}
    for n, s in zip(free, std):
        ci[n] = (theta[n] * np.exp(-Z95 * s), theta[n] * np.exp(Z95 * s))
    return GreyBoxFit(values={n: float(theta[n]) for n in names}, ci95=ci,
                      identifiable={n: n in free for n in names}, free=free, cov_log=cov,
                      cost=cost, s2=s2, singular_values=first_sv, n_residuals=m)


def _residual(model, H, weight, theta, free):
    def fun(p: np.ndarray) -> np.ndarray:
        t = dict(theta)
        t.update(zip(free, np.exp(p)))
        return log_ratio_residual(model(t), H, weight)
    return fun


def _cost(model, H, weight, theta) -> float:
    r = log_ratio_residual(model(theta), H, weight)
    return float(0.5 * r @ r)


def _solve(model, H, weight, theta, free, bounds_factor):
    import scipy.optimize  # here, not at import: start-up

    p0 = np.log([theta[n] for n in free])
    span = np.log(bounds_factor)
    fun = _residual(model, H, weight, theta, free)
    r0 = fun(p0)
    if not np.all(np.isfinite(r0)):
        raise IdentificationError("the model response is not finite at the starting parameters")
    return scipy.optimize.least_squares(fun, p0, bounds=(p0 - span, p0 + span), x_scale=1.0,
                                        method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12)


def _central_jacobian(fun, p: np.ndarray, h: float = 1e-4) -> np.ndarray:
    # central, not forward: a flat combination must come out flat to O(h^2), well below rcond
    return np.column_stack([(fun(p + h * e) - fun(p - h * e)) / (2 * h) for e in np.eye(p.size)])


def _flat(J: np.ndarray, free: list[str], rcond: float) -> set[str]:
    """Parameters that load most on right-singular vectors with singular value < rcond * max."""
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    if not s.size or s[0] == 0:
        return set(free)
    return {free[int(np.argmax(np.abs(v)))] for sv, v in zip(s, Vt) if sv < rcond * s[0]}


def _unidentifiable(J: np.ndarray, cov: np.ndarray, free: list[str], rcond: float,
                    max_corr: float) -> list[str]:
    """Names the data leave undetermined (at most the worst of a correlated group per pass)."""
    std = np.sqrt(np.diag(cov))
    wide = {n for n, sd in zip(free, std) if Z95 * sd > np.log(2.0)}
    drop = _flat(J, free, rcond) | wide
    if drop:
        return sorted(drop, key=free.index)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    np.fill_diagonal(corr, 0.0)
    i, j = np.unravel_index(np.argmax(np.abs(np.nan_to_num(corr))), corr.shape)
    if corr.size and abs(corr[i, j]) > max_corr:
        return [free[i] if std[i] >= std[j] else free[j]]
    return []
