"""The measured p × m frequency response of several inputs excited together: H1 with the input cross-spectrum.

Welch spectra over every record's windows (Hann, mean removed per window, the density scaling
of ``scipy.signal.csd``), of u[1:] and Δy as ``antid.identification.frf`` (the rigid body's
random walk stays out of the windows; Y = ΔY / (1 − e^{−jωΔt}) on every line but DC)::

    S_uu = E[U Uᴴ] (m × m),   S_yu = E[Y Uᴴ] (p × m),   S_yy,o = E[|Y_o|²]
    H = S_yu S_uu⁻¹                                  (inputs excited together are separated)
    S_vv,o = S_yy,o − S_yu,o S_uu⁻¹ S_uy,o           (output o's part no input explains)
    γ²_o:u = 1 − S_vv,o / S_yy,o                     (multiple coherence of output o)
    S_ii·r = 1 / [S_uu⁻¹]_ii                         (input i less what the other inputs explain)
    γ²_oi·r = |H_oi|² S_ii·r / (|H_oi|² S_ii·r + S_vv,o)   (partial coherence of element (o, i))

(Bendat & Piersol, *Random Data*, 4th ed., §7.3). An element is judged by its partial
coherence, not the output's multiple coherence: (1 − γ²_oi·r) / γ²_oi·r = n_d var(H_oi) / |H_oi|²
is exactly the element's relative variance, so the SISO error formulas hold for it
unchanged — std|H_oi| = |H_oi| √((1 − γ²) / (2 n γ²)) —, whereas the multiple coherence is
high on an element whose own response is buried in noise as soon as another input explains
the output. With n_d windows and the m − 1 other inputs conditioned out, γ̂²_oi·r of an
output independent of input i is Beta(1, n_d − m) (Goodman's result for conditioned
spectra: each conditioning input costs one degree of freedom), the null law of an ordinary
coherence of n_d − m + 1 windows: :meth:`FRFMatrix.element` gives the element as an
``antid.identification.frf.FRF`` with that effective window count, and for m = 1 it is the
SISO estimate. An input constant in every record (not excited) has no column: its
elements are NaN and ``excited[i]`` is False.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from antid.errors import AntidError
from antid.identification.frf import FRF, welch_window

#: A line where input i keeps less than this fraction of its power once the other inputs are
#: conditioned out (S_ii·r / S_ii) cannot separate its column: its partial coherence is set to 0.
MIN_CONDITIONED_FRACTION = 1e-9


@dataclass
class FRFMatrix:
    """p × m H1 estimate of several inputs to several outputs (this module's docstring).

    Attributes
    ----------
    f : numpy.ndarray
        Lines, Hz (DC excluded).
    H : numpy.ndarray
        F × p × m, complex; NaN in the columns of inputs not excited.
    Suu : numpy.ndarray
        F × m × m input cross-spectral matrix E[U Uᴴ] (one-sided, /Hz).
    Syy : numpy.ndarray
        F × p output auto-spectra.
    noise_var : numpy.ndarray
        F × p, S_vv,o: what no input explains.
    partial_coherence : numpy.ndarray
        F × p × m, γ²_oi·r.
    multiple_coherence : numpy.ndarray
        F × p, γ²_o:u.
    n_averages : int
        Windows averaged, over every record.
    excited : numpy.ndarray
        m booleans: the input varies in some record.
    fs : float
        Sample rate, Hz.

    Examples
    --------
    >>> import numpy as np
    >>> from antid import estimate_frf_matrix
    >>> U = np.random.default_rng(1).standard_normal((20_000, 2))
    >>> frf = estimate_frf_matrix([U], [U @ np.array([[1.0, 0.0], [0.5, 2.0]]).T], 50.0)
    >>> frf.H.shape[1:], bool(np.all(frf.multiple_coherence[frf.f > 1] > 0.99))
    ((2, 2), True)
    """

    f: np.ndarray
    H: np.ndarray
    Suu: np.ndarray
    Syy: np.ndarray
    noise_var: np.ndarray
    partial_coherence: np.ndarray
    multiple_coherence: np.ndarray
    n_averages: int
    excited: np.ndarray
    fs: float

    def element(self, output: int, input: int, band: tuple[float, float] | None = None) -> FRF:
        """Element (output, input) as a SISO ``FRF``: its partial coherence as ``coherence`` and
        n_d − m + 1 windows as ``n_averages`` (the coherence's null law, module docstring).

        Parameters
        ----------
        output, input : int
            The element.
        band : (float, float), optional
            Its excited band (Hz); default all lines.

        Returns
        -------
        antid.identification.frf.FRF
        """
        m = self.H.shape[2]
        n_eff = self.n_averages - (m - 1)
        H, coh = self.H[:, output, input], self.partial_coherence[:, output, input]
        with np.errstate(divide="ignore", invalid="ignore"):
            H_std = np.abs(H) * np.sqrt((1 - coh) / (2 * n_eff * coh))
        return FRF(f=self.f, H=H, coherence=coh, H_std=H_std, noise_var=self.noise_var[:, output],
                   Suu=np.real(self.Suu[:, input, input]), n_averages=n_eff,
                   band=band if band is not None else (float(self.f[0]), float(self.f[-1])), fs=self.fs)


def estimate_frf_matrix(u: Sequence[np.ndarray], y: Sequence[np.ndarray], fs: float, *,
                        nperseg: int | None = None, overlap: float = 0.5) -> FRFMatrix:
    """H = S_yu S_uu⁻¹ of records (u: N × m, y: N × p) by Welch averaging over all of them.

    Parameters
    ----------
    u, y : sequence of numpy.ndarray
        Records, samples × channels (1-D: one channel); those shorter than ``nperseg + 1``
        samples are skipped.
    fs : float
        Sample rate, Hz.
    nperseg : int, optional
        Window length; default the largest power of 2 ≤ N/8 (at least 256), N the longest record.
    overlap : float
        Window overlap, fraction of ``nperseg``.

    Returns
    -------
    FRFMatrix

    Raises
    ------
    AntidError
        Records of different lengths or channel counts, none long enough, or no input excited.

    Examples
    --------
    Two white inputs excited together, y = [[2, 0.5], [0, −1]] u plus a little noise: H1
    with the input cross-spectrum separates the columns.

    >>> import numpy as np
    >>> from antid.validation.frfmatrix import estimate_frf_matrix
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal((40_000, 2))
    >>> y = u @ np.array([[2.0, 0.5], [0.0, -1.0]]).T + 0.01 * rng.standard_normal((40_000, 2))
    >>> frf = estimate_frf_matrix([u], [y], 100.0)
    >>> np.round(np.median(frf.H.real, axis=0), 2) + 0.0
    array([[ 2. ,  0.5],
           [ 0. , -1. ]])

    The partial coherence is near 1 on the elements that respond (above the first lines,
    where a window's mean of Δy leaks) and near its null mean 1/(n_d − m) on the one that does not:

    >>> g2 = frf.partial_coherence[frf.f > 1.0]
    >>> bool(np.all(g2[:, 0, 0] > 0.99)), bool(np.mean(g2[:, 1, 0]) < 3 / (frf.n_averages - 2))
    (True, True)
    """
    us = [np.asarray(a, dtype=float).reshape(len(a), -1) for a in u]
    ys = [np.asarray(b, dtype=float).reshape(len(b), -1) for b in y]
    if (len(us) != len(ys) or any(len(a) != len(b) for a, b in zip(us, ys))
            or len({a.shape[1] for a in us}) != 1 or len({b.shape[1] for b in ys}) != 1):
        raise AntidError("FRF matrix: input and output records differ in number, length or channels")
    m, p = us[0].shape[1], ys[0].shape[1]
    if nperseg is None:
        nperseg = int(2 ** np.floor(np.log2(max(max(len(a) for a in us) / 8, 256))))
    used = [k for k, a in enumerate(us) if len(a) >= nperseg + 1]
    if not used:
        raise AntidError(f"records too short for the FRF: need {nperseg + 1} samples, "
                         f"longest has {max(len(a) for a in us)}")
    excited = np.array([any(np.ptp(us[k][:, i]) > 0 for k in used) for i in range(m)])
    if not excited.any():
        raise AntidError("no input is excited: every input is constant")
    step = nperseg - int(round(overlap * nperseg))
    win = welch_window("hann", nperseg)
    # one FFT of every window of every channel: u[1:] and Δy as antid.identification.frf
    U, Y = (np.fft.rfft(win * _windows(xs, nperseg, step), axis=-1)
            for xs in ([us[k][1:] for k in used], [np.diff(ys[k], axis=0) for k in used]))
    scale = np.full(U.shape[-1], 2.0 / (fs * np.sum(win ** 2)))
    scale[0] /= 2
    if nperseg % 2 == 0:
        scale[-1] /= 2
    n_avg = U.shape[0]
    Suu = np.einsum("sif,sjf->fij", U, U.conj()) * (scale / n_avg)[:, None, None]
    Syu = np.einsum("sof,sif->foi", Y, U.conj()) * (scale / n_avg)[:, None, None]
    Syy = np.einsum("sof,sof->fo", Y, Y.conj()).real * (scale / n_avg)[:, None]
    f = np.fft.rfftfreq(nperseg, 1 / fs)[1:]
    Suu, Syu, Syy = Suu[1:], Syu[1:], Syy[1:]
    diff = 1 - np.exp(-2j * np.pi * f / fs)           # Δy = (1 − z⁻¹) y
    e = np.flatnonzero(excited)
    inv = np.linalg.pinv(Suu[:, e[:, None], e], hermitian=True)
    He = Syu[:, :, e] @ inv                            # of Δy
    Svv = np.maximum(Syy - np.einsum("foi,foi->fo", He, Syu[:, :, e].conj()).real, 0.0)
    cond = 1.0 / np.real(np.einsum("fii->fi", inv))     # S_ii·r
    with np.errstate(divide="ignore", invalid="ignore"):
        explained = np.abs(He) ** 2 * cond[:, None, :]
        partial_e = np.nan_to_num(explained / (explained + Svv[:, :, None]))
        separable = cond / np.real(np.einsum("fii->fi", Suu[:, e[:, None], e])) >= MIN_CONDITIONED_FRACTION
        multiple = np.nan_to_num(np.clip(1 - Svv / Syy, 0.0, 1.0))
    H = np.full((len(f), p, m), np.nan + 0j)
    H[:, :, e] = He / diff[:, None, None]
    partial = np.zeros((len(f), p, m))
    partial[:, :, e] = np.where(separable[:, None, :], np.clip(partial_e, 0.0, 1.0), 0.0)
    # 1 − γ̂² cannot resolve below ~1/n_avg: floored there, as antid.identification.frf
    noise = Syy * np.maximum(1 - multiple, 1.0 / n_avg) / np.abs(diff)[:, None] ** 2
    return FRFMatrix(f=f, H=H, Suu=Suu, Syy=Syy / np.abs(diff)[:, None] ** 2,
                     noise_var=noise, partial_coherence=partial, multiple_coherence=multiple,
                     n_averages=n_avg, excited=excited, fs=fs)


def _windows(xs: Sequence[np.ndarray], nperseg: int, step: int) -> np.ndarray:
    """(windows, channels, nperseg): every record's overlapping windows, each less its mean."""
    segs = np.concatenate([sliding_window_view(x, nperseg, axis=0)[::step] for x in xs])
    return segs - segs.mean(axis=-1, keepdims=True)
