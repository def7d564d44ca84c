"""Inverse dynamic identification model (IDIM-LS) of a single-axis drive.

The drive's force (or torque) is linear in its physical parameters::

    tau = M q'' + Fv q' + Fc sign(q') + offset                      (IDM)

so with the position ``q`` measured, the regressors ``[q'', q', sign(q'), 1]`` are built
from ``q`` and the parameters follow by ordinary least squares. This is the procedure of
the EMPS benchmark (Janot, Gautier, Brunot, "Data Set and Reference Models of EMPS",
2019): ``q`` is low-passed by a zero-phase Butterworth filter (order 4, cutoff 100 Hz
at 1 kHz), differentiated twice by central differences, the samples near the ends
(edge effects of the filter and the differences) are dropped, and the columns of the
observation matrix and the force are decimated with the same anti-alias filter
("parallel decimation", factor 10), which
removes the high-frequency part where the model does not hold (unmodelled dynamics,
noise amplified by the differences).

Only the orchestration is written here: the filter is ``scipy.signal.butter`` +
``filtfilt``, the differences ``numpy.gradient``, the decimation
``scipy.signal.decimate`` (8th-order Chebyshev I, zero phase), the solve
``numpy.linalg.lstsq``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

from antid.errors import IdentificationError

PARAMETERS = ("M", "Fv", "Fc", "offset")
UNITS = {"M": "kg", "Fv": "N*s/m", "Fc": "N", "offset": "N"}


@dataclass(frozen=True)
class Preprocessing:
    """How the regressors are made from the position (the benchmark's choices by default).

    Attributes
    ----------
    cutoff_hz : float
        Butterworth low-pass on the position, Hz.
    order : int
        Its order.
    border : int
        Samples dropped at each end (edge effects of the filters and differences; the
        benchmark drops them at the start only).
    decimate : int
        Factor of the parallel decimation (1: none).
    """

    cutoff_hz: float = 100.0
    order: int = 4
    border: int = 49
    decimate: int = 10


@dataclass
class InverseDynamicsFit:
    """Least-squares estimate θ = (XᵀX)⁻¹Xᵀτ of the IDM parameters.

    Attributes
    ----------
    values : dict of str to float
        Estimate per parameter (``PARAMETERS``).
    std : dict of str to float
        Its standard deviation ``sigma * sqrt(diag((X^T X)^-1))``, sigma the residual
        standard deviation (the benchmark's statistic).
    relative_error : float
        ``||tau - X theta|| / ||tau||`` on the (filtered, decimated) estimation data.
    fs : float
        Sample rate of the data, Hz.
    preprocessing : Preprocessing
        How the regressors were made.
    """

    values: dict[str, float]
    std: dict[str, float]
    relative_error: float
    fs: float
    preprocessing: Preprocessing

    @property
    def theta(self) -> np.ndarray:
        """The estimates in ``PARAMETERS`` order."""
        return np.array([self.values[k] for k in PARAMETERS])

    def ci95(self, name: str) -> tuple[float, float]:
        """θ ± 1.96 σ of one parameter.

        Parameters
        ----------
        name : str
            One of ``PARAMETERS``.

        Returns
        -------
        (float, float)
        """
        half = 1.959964 * self.std[name]
        return self.values[name] - half, self.values[name] + half

    def relative_error_on(self, q: np.ndarray, tau: np.ndarray) -> float:
        """``||tau - X theta|| / ||tau||`` on other data (validation), same preprocessing.

        Parameters
        ----------
        q, tau : numpy.ndarray
            Position and force at ``fs``.

        Returns
        -------
        float
        """
        X, y = regressors(q, tau, self.fs, self.preprocessing)
        return float(np.linalg.norm(y - X @ self.theta) / np.linalg.norm(y))


def regressors(q: np.ndarray, tau: np.ndarray, fs: float,
               pre: Preprocessing = Preprocessing()) -> tuple[np.ndarray, np.ndarray]:
    """Observation matrix ``X = [q'', q', sign(q'), 1]`` and force vector of (IDM).

    Parameters
    ----------
    q : numpy.ndarray
        Position, uniformly sampled at ``fs``.
    tau : numpy.ndarray
        Force (or torque), same samples.
    fs : float
        Sample rate, Hz.
    pre : Preprocessing
        Filtering, border and decimation.

    Returns
    -------
    X : numpy.ndarray
        Filtered and decimated observation matrix, samples × 4.
    y : numpy.ndarray
        The force on the same samples.

    Raises
    ------
    IdentificationError
        On data too short, of different lengths or not finite, or a cutoff at or above Nyquist.
    """
    q = np.asarray(q, dtype=float).ravel()
    tau = np.asarray(tau, dtype=float).ravel()
    if q.shape != tau.shape:
        raise IdentificationError(f"position and force differ in length ({q.size} vs {tau.size} samples)")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(tau))):
        raise IdentificationError("position or force holds NaN/inf samples")
    if not 0 < pre.cutoff_hz < fs / 2:
        raise IdentificationError(f"cutoff {pre.cutoff_hz} Hz is not below the Nyquist frequency {fs / 2} Hz")
    # filtfilt pads 3*max(len(a), len(b)); the decimation filter (order 8) needs as much again
    need = pre.border + 30 * max(pre.decimate, 1) + 60
    if q.size < need:
        raise IdentificationError(f"{q.size} samples are too few for the inverse dynamic model (need {need})")
    b, a = scipy.signal.butter(pre.order, pre.cutoff_hz / (fs / 2))
    qf = scipy.signal.filtfilt(b, a, q)
    dq = np.gradient(qf, 1.0 / fs)
    ddq = np.gradient(dq, 1.0 / fs)
    keep = slice(pre.border, q.size - pre.border)
    X = np.column_stack([ddq, dq, np.sign(dq), np.ones_like(dq)])[keep]
    y = tau[keep]
    if pre.decimate > 1:
        X = scipy.signal.decimate(X, pre.decimate, ftype="iir", axis=0, zero_phase=True)
        y = scipy.signal.decimate(y, pre.decimate, ftype="iir", zero_phase=True)
    return X, y


def fit_inverse_dynamics(q: np.ndarray, tau: np.ndarray, fs: float,
                         pre: Preprocessing = Preprocessing()) -> InverseDynamicsFit:
    """Fit ``M, Fv, Fc, offset`` of tau = M q'' + Fv q' + Fc sign(q') + offset (IDM) by ordinary least squares.

    Parameters
    ----------
    q : numpy.ndarray
        Position [m] (or rad), uniformly sampled at ``fs`` Hz.
    tau : numpy.ndarray
        Force [N] (or torque) applied by the drive, same samples.
    fs : float
        Sampling rate [Hz].
    pre : Preprocessing
        Filtering / decimation of the regressors.

    Returns
    -------
    InverseDynamicsFit

    Raises
    ------
    IdentificationError
        From :func:`regressors`, or when the motion leaves the observation matrix rank deficient.

    References
    ----------
    A. Janot, M. Gautier, M. Brunot, "Data Set and Reference Models of EMPS", 2019.
    """
    X, y = regressors(q, tau, fs, pre)
    theta, _, rank, _ = np.linalg.lstsq(X, y, rcond=None)
    if rank < X.shape[1]:
        raise IdentificationError("the motion does not excite all of M, Fv, Fc, offset "
                                  "(observation matrix is rank deficient)")
    resid = y - X @ theta
    # MATLAB's std (n-1), as the benchmark computes it
    sigma = float(np.std(resid, ddof=1))
    std = sigma * np.sqrt(np.diag(np.linalg.inv(X.T @ X)))
    return InverseDynamicsFit(
        values=dict(zip(PARAMETERS, map(float, theta))),
        std=dict(zip(PARAMETERS, map(float, std))),
        relative_error=float(np.linalg.norm(resid) / np.linalg.norm(y)),
        fs=float(fs),
        preprocessing=pre,
    )
