"""Two-mass (two-inertia) drive: motor inertia - flexible coupling - load inertia.

The textbook model behind every antenna gearbox (motor, reducer stiffness k_g, antenna
inertia; antenna-model.md 2.43-2.47 with the structure rigid). Motor and load:

    J_M theta_m'' = k_t i - b_M theta_m' - (c s + k)(theta_m - theta_L)
    J_L theta_L'' = (c s + k)(theta_m - theta_L)

give the current -> motor angle response (TM1)

    theta_m / i = k_t (J_L s^2 + c s + k) e^{-s T_d}
                  / ( (J_M s^2 + b_M s)(J_L s^2 + c s + k) + J_L s^2 (c s + k) ),

which for b_M = 0 is the familiar
``k_t (J_L s^2 + c s + k) / (s^2 (J_M J_L s^2 + c (J_M + J_L) s + k (J_M + J_L)))``.
``b_M`` (viscous friction of the motor to ground) and ``T_d`` (dead time of the
current loop and sampling) are nuisance terms of a real bench; both optional.
With the current as input only the ratios to the torque constant can be known, so the
parameters are ``J_M/k_t``, ``J_L/k_t`` [A s^2/rad], ``c/k_t`` [A s/rad],
``k/k_t`` [A/rad], ``b_M/k_t`` [A s/rad]. Derived (undamped) frequencies:

    anti-resonance  w_ar = sqrt(k / J_L)                                    (TM2)
    resonance       w_r  = sqrt(k (J_M + J_L) / (J_M J_L))                  (TM3)
    so J_L / J_M = (w_r / w_ar)^2 - 1 and k = J_L w_ar^2.                  (TM4)

The fit is :func:`antid.identification.greybox.fit_log_parameters` on these log-parameters, started
from the measured FRF's dip, peak and high-frequency asymptote.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from antid.errors import IdentificationError
from antid.identification.greybox import Z95, GreyBoxFit, fit_log_parameters, frf_weight
from antid.modeldoc import Param

UNITS = {"J_M": "A*s^2/rad", "J_L": "A*s^2/rad", "c": "A*s/rad", "k": "A/rad", "b_M": "A*s/rad",
         "T_d": "s", "J_L/J_M": "1", "f_res": "Hz", "f_antires": "Hz", "zeta_res": "1", "zeta_antires": "1"}


@dataclass
class TwoMassFit:
    """Fitted two-mass drive (:func:`fit_two_mass`).

    Attributes
    ----------
    params : dict of str to Param
        The fitted parameters (relative to k_t, see module docstring) and derived quantities
        ``J_L/J_M``, ``f_res``, ``f_antires``, ``zeta_res``, ``zeta_antires``, each a
        :class:`antid.modeldoc.Param` with a 95 % interval (delta method for the derived ones).
    fit : GreyBoxFit
        The underlying :class:`antid.identification.greybox.GreyBoxFit`.
    """

    params: dict[str, Param]
    fit: GreyBoxFit

    def response(self, f_hz: np.ndarray) -> np.ndarray:
        """The fitted (TM1) (:func:`two_mass_response`).

        Parameters
        ----------
        f_hz : numpy.ndarray
            Frequencies, Hz.

        Returns
        -------
        numpy.ndarray
            Complex response, rad/A.
        """
        return two_mass_response(f_hz, {k: p.value for k, p in self.params.items()})


def two_mass_response(f_hz: np.ndarray, theta: Mapping[str, float]) -> np.ndarray:
    """θ_m/i = k_t (J_L s² + c s + k) e^{−s T_d} / ((J_M s² + b_M s)(J_L s² + c s + k) + J_L s² (c s + k)) (TM1).

    Parameters
    ----------
    f_hz : numpy.ndarray
        Frequencies, Hz (s = j 2π f).
    theta : mapping of str to float
        ``J_M``, ``J_L``, ``c``, ``k`` relative to k_t, and optionally ``b_M``, ``T_d`` (0 when missing).

    Returns
    -------
    numpy.ndarray
        Complex response, rad/A.
    """
    s = 2j * np.pi * np.asarray(f_hz, dtype=float)
    JM, JL, c, k = theta["J_M"], theta["J_L"], theta["c"], theta["k"]
    bM, Td = theta.get("b_M", 0.0), theta.get("T_d", 0.0)
    load = JL * s**2 + c * s + k
    return load * np.exp(-s * Td) / ((JM * s**2 + bM * s) * load + JL * s**2 * (c * s + k))


def initial_guess(f_hz: np.ndarray, H: np.ndarray) -> dict[str, float]:
    """Start values from the FRF: dip -> w_ar, peak above it -> w_r, top decade -> J_M.

    Above both resonances (TM1) tends to 1/(J_M s^2), so J_M ~ 1/(|H| w^2) at the
    highest lines; then (TM4) gives J_L and k, and c a damping ratio of 2 %.

    Parameters
    ----------
    f_hz, H : numpy.ndarray
        Frequency lines (Hz) and complex FRF (rad/A).

    Returns
    -------
    dict of str to float
        ``J_M``, ``J_L``, ``k``, ``c``.

    Raises
    ------
    IdentificationError
        When no line above the anti-resonance holds a resonance.
    """
    f = np.asarray(f_hz, dtype=float)
    mag = np.abs(H) * (2 * np.pi * f) ** 2  # flatten the double integrator
    i_ar = int(np.argmin(mag))
    above = np.arange(i_ar + 1, f.size)
    if above.size == 0:
        raise IdentificationError("no resonance above the anti-resonance in the measured band")
    i_r = int(above[np.argmax(mag[above])])
    w_ar, w_r = 2 * np.pi * f[i_ar], 2 * np.pi * f[i_r]
    top = f >= f[-1] * 0.8
    JM = float(np.median(1.0 / mag[top]))
    JL = JM * ((w_r / w_ar) ** 2 - 1.0)
    k = JL * w_ar**2
    return {"J_M": JM, "J_L": JL, "k": k, "c": 2 * 0.02 * JL * w_ar}


def fit_two_mass(f_hz: np.ndarray, H: np.ndarray, H_std: np.ndarray | None = None, *,
                 friction: bool = True, delay: bool = True) -> TwoMassFit:
    """Fit (TM1) to a measured current -> motor angle FRF, in log-parameters from :func:`initial_guess`.

    Parameters
    ----------
    f_hz, H : numpy.ndarray
        Frequency lines [Hz] and complex FRF [rad/A] (a double integrator at low frequency,
        the anti-resonance below the resonance).
    H_std : numpy.ndarray, optional
        Standard deviation of ``H`` per line (``antid.identification.frf.FRF.H_std``): weights
        ``|H|/std`` (:mod:`antid.identification.greybox`). None weighs every line alike in
        log-magnitude and phase, the better choice when the model error dominates the noise
        (a real bench: the fit's ``s2`` >> 1), since noise weights then pull the fit towards
        the quietest lines and away from the anti-resonance.
    friction, delay : bool
        Also fit ``b_M`` and ``T_d``.

    Returns
    -------
    TwoMassFit

    Raises
    ------
    IdentificationError
        For fewer than 8 lines, mismatched arrays, or no resonance above the anti-resonance.
    """
    f = np.asarray(f_hz, dtype=float)
    H = np.asarray(H, dtype=complex)
    if f.shape != H.shape or f.size < 8:
        raise IdentificationError(f"need matching frequency and FRF arrays of >= 8 lines (got {f.size}, {H.size})")
    prior = initial_guess(f, H)
    names = ["J_M", "J_L", "c", "k"]
    # nuisance terms start (and stay, if the data cannot see them) near zero; the
    # log-parametrisation needs them > 0
    if friction:
        prior["b_M"] = 1e-3 * prior["J_M"] * 2 * np.pi * f[0]
        names.append("b_M")
    if delay:
        prior["T_d"] = 1e-3 / f[-1]
        names.append("T_d")
    fit = fit_log_parameters(lambda t: two_mass_response(f, t), H, frf_weight(H, H_std), prior, names)
    return TwoMassFit(params=_params(fit), fit=fit)


# derived quantities (TM2-TM4 and the damping ratios of the two second-order factors of
# (TM1) without friction), each with the parameters it depends on
_DERIVED = {
    "J_L/J_M": (lambda t: t["J_L"] / t["J_M"], ("J_M", "J_L")),
    "f_antires": (lambda t: np.sqrt(t["k"] / t["J_L"]) / (2 * np.pi), ("k", "J_L")),
    "f_res": (lambda t: np.sqrt(t["k"] * (t["J_M"] + t["J_L"]) / (t["J_M"] * t["J_L"])) / (2 * np.pi),
              ("k", "J_M", "J_L")),
    "zeta_antires": (lambda t: t["c"] / (2 * np.sqrt(t["k"] * t["J_L"])), ("c", "k", "J_L")),
    "zeta_res": (lambda t: t["c"] * np.sqrt((t["J_M"] + t["J_L"]) / (t["J_M"] * t["J_L"] * t["k"])) / 2,
                 ("c", "k", "J_M", "J_L")),
}


def _params(fit: GreyBoxFit) -> dict[str, Param]:
    v = fit.values
    out = {n: Param(v[n], [float(x) for x in fit.ci95[n]] if fit.ci95[n] else None, None,
                    fit.identifiable[n], UNITS[n]) for n in v}
    for name, (g, deps) in _DERIVED.items():
        out[name] = _derived(g, v, fit, all(fit.identifiable[d] for d in deps), UNITS[name])
    return out


def _derived(g, values: dict[str, float], fit: GreyBoxFit, identifiable: bool, unit: str) -> Param:
    """Value and 95 % CI of ``g(theta)``: gradient in log-parameters by central differences
    (delta method on ``fit.cov_log``); no CI when a parameter it depends on is not identifiable."""
    g0 = float(g(values))
    if not identifiable:
        return Param(g0, None, None, False, unit)
    h = 1e-6
    grad = np.empty(len(fit.free))
    for i, n in enumerate(fit.free):
        up, dn = dict(values), dict(values)
        up[n], dn[n] = values[n] * np.exp(h), values[n] * np.exp(-h)
        grad[i] = (np.log(g(up)) - np.log(g(dn))) / (2 * h)
    sd = float(np.sqrt(grad @ fit.cov_log @ grad))
    return Param(g0, [g0 * float(np.exp(-Z95 * sd)), g0 * float(np.exp(Z95 * sd))], None, True, unit)
