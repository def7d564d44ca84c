"""Nonparametric frequency response: H1 / H2 / Hv by Welch averaging, or period-synchronous.

All estimators work on the output *difference* Δy[n] = y[n] − y[n−1] and divide by
(1 − e^{−jωΔt}) afterwards. The identity Y = Δ̂Y / (1 − z⁻¹) is exact on every line but
DC, and it removes the random-walk drift that a rigid-body integrator (rate command →
encoder angle, antenna-model.md 2.23–2.32, ω_i = 0) puts into y: without it each Welch
window of y would leak its start–end jump over all low lines.

Welch (scipy.signal.csd / welch, Hann, 50 % overlap):
    H1 = S_yu / S_uu,   H2 = S_yy / S_uy,   Hv = H1 / γ  (geometric mean of H1 and H2),
    γ² = |S_yu|² / (S_uu S_yy),   S_vv = S_yy max(1 − γ², 1/n_avg)  (output noise PSD),
    std(H) ≈ |H| √((1 − γ²) / (2 n_avg γ²))  (Bendat & Piersol, 9.90).
Spectra of several logs or segments are averaged weighted by their window counts.

Period-synchronous (``period`` samples, a multisine): drop the first period as transient,
DFT each remaining period p = 1..P, H = Ȳ/Ū at the excited lines (no leakage),
std(H) = std_p(Y_p/U_p)/√P from the period-to-period variation,
γ² = |Ȳ|² / mean_p |Y_p|² (coherent over total output power).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.ndimage import median_filter

from antid.errors import IdentificationError

ArrayOrList = np.ndarray | Sequence[np.ndarray]
#: Lines whose mean input PSD an excited line must share (``excited_lines``).
EXCITED_SPAN = 9


def welch_window(name: str, n: int) -> np.ndarray:
    """The periodic window ``scipy.signal.get_window(name, n)`` of Welch's segments.

    Hann, the default, is its closed form w[k] = ½ − ½ cos(2πk/n), k = 0..n−1, so the FRF
    does not import ``scipy.signal`` (half a second of start-up); any other name is scipy's.
    """
    if name == "hann":
        return 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / n)
    import scipy.signal

    return scipy.signal.get_window(name, n)


@dataclass
class FRF:
    """A measured frequency response H(f) = Y/U of one input to one output (:func:`estimate_frf`).

    Attributes
    ----------
    f : numpy.ndarray
        Lines, Hz (DC excluded).
    H : numpy.ndarray
        Complex response y/u.
    coherence : numpy.ndarray
        γ², 0..1.
    H_std : numpy.ndarray
        Standard deviation of H per line.
    noise_var : numpy.ndarray
        Output noise PSD S_vv per line (units of y² / Hz).
    Suu : numpy.ndarray
        Input PSD (one-sided, /Hz).
    n_averages : int
        Welch windows or periods averaged.
    band : (float, float)
        Excited band (Hz): input PSD above the floor.
    poor_coherence : list of (float, float)
        Ranges in the band where γ² is below the threshold.
    fs : float
        Sample rate of the data, Hz.
    method : str
        ``"H1"``, ``"H2"`` or ``"Hv"``.

    Examples
    --------
    >>> import numpy as np
    >>> from antid import estimate_frf
    >>> u = np.random.default_rng(0).standard_normal(20_000)
    >>> frf = estimate_frf(u, 2.0 * u, 100.0)              # a pure gain of 2
    >>> round(float(np.median(np.abs(frf.H))), 3), frf.method, frf.band[0] < 1.0
    (2.0, 'H1', True)
    """

    f: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    H_std: np.ndarray
    noise_var: np.ndarray
    Suu: np.ndarray
    n_averages: int
    band: tuple[float, float]
    poor_coherence: list[tuple[float, float]] = field(default_factory=list)
    fs: float = 1.0
    method: str = "H1"

    def in_band(self) -> np.ndarray:
        """Mask of the lines inside the excited band, ``band[0] <= f <= band[1]``.

        Returns
        -------
        numpy.ndarray of bool
        """
        return (self.f >= self.band[0]) & (self.f <= self.band[1])


def _as_list(x: ArrayOrList) -> list[np.ndarray]:
    if isinstance(x, np.ndarray) and x.ndim == 1:
        return [x]
    return [np.asarray(a, dtype=float).ravel() for a in x]


def _pieces(u: ArrayOrList, y: ArrayOrList, segments: Sequence[tuple[int, int]] | None
            ) -> list[tuple[np.ndarray, np.ndarray]]:
    us, ys = _as_list(u), _as_list(y)
    if len(us) != len(ys) or any(len(a) != len(b) for a, b in zip(us, ys)):
        raise IdentificationError("input and output records differ in length")
    if segments is not None:
        if len(us) != 1:
            raise IdentificationError("segments= applies to one record, not a list of records")
        us = [us[0][a:b] for a, b in segments]
        ys = [ys[0][a:b] for a, b in segments]
    return [(np.asarray(a, float), np.asarray(b, float)) for a, b in zip(us, ys)]


def _check_signal(u: np.ndarray, y: np.ndarray) -> None:
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
        raise IdentificationError("input or output holds NaN or infinite samples")
    if np.ptp(u) == 0:
        raise IdentificationError("the input is constant: no excitation")
    if np.ptp(y) == 0:
        raise IdentificationError("the output is constant")


def _band(f: np.ndarray, Suu: np.ndarray, floor_db: float) -> tuple[float, float]:
    """Excited band: lines whose input PSD is within ``floor_db`` of the typical excited level."""
    level = np.percentile(Suu, 95)
    on = excited_lines(Suu, level, floor_db)
    if not np.any(on) or level <= 0:
        raise IdentificationError("no excitation: the input has no power at any frequency")
    return float(f[on][0]), float(f[on][-1])


def excited_lines(Suu: np.ndarray, level: float, floor_db: float) -> np.ndarray:
    """The lines an excitation of input PSD ``level`` excites: within ``floor_db`` of it, the
    line itself and the mean of the ``EXCITED_SPAN`` lines around it.

    The mean sets apart lines that stand above the floor alone — a multisine's leakage, the
    input a feedback loop adds beyond the excitation (the two-mass bench's current above its
    11–250 Hz multisine: lines at −18 dB among lines at −23 to −27 dB) — while a multisine
    exciting one line in k keeps its lines (their mean is 10 log k dB down); the line's own
    test keeps the band's edges where the excited lines end. An excitation too narrow for any
    mean to reach the floor (a few lines) is the lines within it alone.

    Parameters
    ----------
    Suu : numpy.ndarray
        Input PSD per line.
    level : float
        The excitation's level (same units).
    floor_db : float
        How far below ``level`` a line still counts as excited.

    Returns
    -------
    numpy.ndarray
        True on the excited lines.
    """
    thr = level * 10 ** (-floor_db / 10)
    k = min(EXCITED_SPAN, len(Suu))
    mean = np.convolve(Suu, np.ones(k) / k, mode="same") if k > 1 else Suu
    alone = Suu >= thr
    on = alone & (mean >= thr)
    return on if on.any() else alone


def _ranges_below(f: np.ndarray, x: np.ndarray, thr: float, band: tuple[float, float]) -> list[tuple[float, float]]:
    """Contiguous frequency ranges inside ``band`` where x < thr."""
    m = (x < thr) & (f >= band[0]) & (f <= band[1])
    edges = np.flatnonzero(np.diff(np.r_[0, m.astype(int), 0]))
    return [(float(f[a]), float(f[b - 1])) for a, b in zip(edges[::2], edges[1::2])]


@dataclass
class WelchSpectra:
    """Welch auto- and cross-spectra of u and Δy (:func:`welch_spectra`), one-sided, per Hz.

    Attributes
    ----------
    f : numpy.ndarray
        Hz, DC to Nyquist.
    Suu, Syy : numpy.ndarray
        S_uu and S_ΔyΔy.
    Syu : numpy.ndarray
        S_uy in the y/u sense: mean conj(U) Y.
    n_averages : int
        Windows averaged, over every record.
    """

    f: np.ndarray
    Suu: np.ndarray
    Syy: np.ndarray
    Syu: np.ndarray
    n_averages: int


def welch_spectra(pieces: Sequence[tuple[np.ndarray, np.ndarray]], fs: float, nperseg: int | None = None,
                  window: str = "hann", overlap: float = 0.5) -> WelchSpectra:
    """S_uu, S_ΔyΔy, S_uΔy = (2 / (fs Σw²)) mean_s conj(U_s) Y_s over every record's windows s.

    U_s, Y_s are the DFTs of the windowed, mean-removed segments of u[1:] and Δy (module
    docstring); the mean runs over the segments of all records at once, so each record weighs
    by its window count, as ``scipy.signal.welch``/``csd`` averaged record by record would
    (their "density" scaling: DC and an even length's Nyquist line not doubled).

    Parameters
    ----------
    pieces : sequence of (numpy.ndarray, numpy.ndarray)
        (u, y) records; those shorter than ``nperseg + 1`` samples are skipped.
    fs : float
        Sample rate, Hz.
    nperseg : int, optional
        Window length; default the largest power of 2 ≤ N/8 (at least 256), N the longest record.
    window : str
        ``scipy.signal.get_window`` name.
    overlap : float
        Window overlap, fraction of ``nperseg``.

    Returns
    -------
    WelchSpectra

    Raises
    ------
    IdentificationError
        When no record is longer than ``nperseg``.
    """
    if nperseg is None:
        n = max(len(u) for u, _ in pieces)
        nperseg = int(2 ** np.floor(np.log2(max(n / 8, 256))))
    used = [(u, y) for u, y in pieces if len(u) >= nperseg + 1]
    if not used:
        raise IdentificationError(f"records too short for the FRF: need {nperseg + 1} samples, "
                                  f"longest has {max(len(u) for u, _ in pieces)}")
    step = nperseg - int(round(overlap * nperseg))
    win = welch_window(window, nperseg)
    # every record's segments in one batch, one FFT of u and one of Δy (scipy's welch and csd
    # would take one each per spectrum and record): scipy's "density" scaling, mean detrend
    U, Y = (np.fft.rfft(win * _detrended_segments(x, nperseg, step), axis=1)
            for x in ([u[1:] for u, _ in used], [np.diff(y) for _, y in used]))
    scale = np.full(U.shape[1], 2.0 / (fs * np.sum(win ** 2)))
    scale[0] /= 2
    if nperseg % 2 == 0:
        scale[-1] /= 2                                # Nyquist, like DC, is not folded
    Suu = np.mean(np.abs(U) ** 2, axis=0) * scale
    Syy = np.mean(np.abs(Y) ** 2, axis=0) * scale
    Syu = np.mean(np.conj(U) * Y, axis=0) * scale     # S_uy in the y/u sense
    return WelchSpectra(np.fft.rfftfreq(nperseg, 1 / fs), Suu, Syy, Syu, U.shape[0])


def _detrended_segments(xs: list[np.ndarray], nperseg: int, step: int) -> np.ndarray:
    """(segments, nperseg): the overlapping windows of every record, each less its mean."""
    segs = np.vstack([np.lib.stride_tricks.sliding_window_view(x, nperseg)[::step] for x in xs])
    return segs - segs.mean(axis=1, keepdims=True)


def estimate_frf(u: ArrayOrList, y: ArrayOrList, fs: float, *, method: str = "H1", nperseg: int | None = None,
                 window: str = "hann", overlap: float = 0.5, period: int | None = None,
                 segments: Sequence[tuple[int, int]] | None = None, coherence_threshold: float = 0.5,
                 band_floor_db: float = 20.0) -> FRF:
    """H1 = S_yu/S_uu, H2 = S_yy/S_uy or Hv = H1/γ of y/u by Welch averaging, or Ȳ/Ū period-synchronous.

    Computed on Δy and divided by (1 − e^{−jωΔt}) (module docstring).

    Parameters
    ----------
    u, y : numpy.ndarray or sequence of numpy.ndarray
        One record, or several (logs / segments of one axis: their spectra are averaged).
    fs : float
        Sample rate, Hz.
    method : str
        ``"H1"`` (noise on y), ``"H2"`` (noise on u) or ``"Hv"`` (both).
    nperseg : int, optional
        Welch window length; default the largest power of 2 ≤ N/8 (at least 256).
    window : str
        Welch window (``scipy.signal.get_window``).
    overlap : float
        Welch window overlap, fraction.
    period : int, optional
        Samples per period of a periodic excitation: period-synchronous averaging instead of Welch.
    segments : sequence of (int, int), optional
        [start, stop) index ranges into a single (u, y) record (e.g. ``Recording.segments``).
    coherence_threshold : float
        γ² below which a range is reported in ``poor_coherence``.
    band_floor_db : float
        The excited band is where S_uu is within this many dB of its 95th percentile.

    Returns
    -------
    FRF
        Lines from the first non-DC line to Nyquist (period-synchronous: the excited lines).

    Raises
    ------
    IdentificationError
        For an unknown method, records of different lengths, NaN/inf samples, a constant
        input or output, records too short, or no excitation.

    References
    ----------
    J. S. Bendat, A. G. Piersol, Random Data, 9.90 (std(H)).

    Examples
    --------
    A first-order low-pass y[k+1] = 0.9 y[k] + 0.1 u[k] driven by white noise (fs = 100 Hz):
    H1 follows its exact response 0.1 z⁻¹ / (1 − 0.9 z⁻¹) and finds its −3 dB point near
    1.68 Hz.

    >>> import numpy as np, scipy.signal
    >>> from antid import estimate_frf
    >>> u = np.random.default_rng(0).standard_normal(100_000)
    >>> y = scipy.signal.lfilter([0.0, 0.1], [1.0, -0.9], u)
    >>> frf = estimate_frf(u, y, 100.0)
    >>> z = np.exp(2j * np.pi * frf.f / 100.0)
    >>> exact = 0.1 / z / (1 - 0.9 / z)
    >>> bool(np.median(np.abs(frf.H / exact - 1)) < 1e-3)
    True
    >>> f3 = frf.f[np.argmin(np.abs(np.abs(frf.H) - np.sqrt(0.5)))]
    >>> bool(1.5 < f3 < 1.9)
    True
    """
    if method not in ("H1", "H2", "Hv"):
        raise IdentificationError(f"unknown FRF method {method!r} (H1, H2 or Hv)")
    pieces = _pieces(u, y, segments)
    for a, b in pieces:
        _check_signal(a, b)
    if period is not None:
        return _periodic(pieces, fs, int(period), coherence_threshold)
    sp = welch_spectra(pieces, fs, nperseg, window, overlap)
    f, Suu, Syy, Syu, navg = sp.f[1:], sp.Suu[1:], sp.Syy[1:], sp.Syu[1:], sp.n_averages
    diff = 1 - np.exp(-2j * np.pi * f / fs)           # Δy = (1 − z⁻¹) y
    with np.errstate(divide="ignore", invalid="ignore"):
        coh = np.clip(np.abs(Syu) ** 2 / (Suu * Syy), 0.0, 1.0)
        H1 = Syu / Suu
        H = {"H1": H1, "H2": Syy / np.conj(Syu), "Hv": H1 / np.sqrt(coh)}[method] / diff
        # 1 − γ̂² cannot resolve below ~1/n_avg: floor it there so no line gets infinite weight
        Svv = Syy * np.maximum(1 - coh, 1.0 / navg) / np.abs(diff) ** 2
        Hstd = np.abs(H) * np.sqrt((1 - coh) / (2 * navg * coh))
    coh = np.nan_to_num(coh)
    band = _band(f, Suu, band_floor_db)
    return FRF(f=f, H=H, coherence=coh, H_std=Hstd, noise_var=Svv, Suu=Suu, n_averages=navg, band=band,
               poor_coherence=_ranges_below(f, coh, coherence_threshold, band), fs=fs, method=method)


def _periodic(pieces: list[tuple[np.ndarray, np.ndarray]], fs: float, period: int, thr: float) -> FRF:
    Us, Ys = [], []
    for u, y in pieces:
        dy = np.diff(y, prepend=y[0])
        n_per = len(u) // period - 1                  # the first period is the transient
        if n_per < 1:
            continue
        sl = slice(period, period * (n_per + 1))
        Us.append(np.fft.rfft(u[sl].reshape(n_per, period), axis=1))
        Ys.append(np.fft.rfft(dy[sl].reshape(n_per, period), axis=1))
    if not Us:
        raise IdentificationError(f"records too short for period-synchronous averaging: "
                                  f"need at least 2 periods of {period} samples")
    U, Y = np.vstack(Us)[:, 1:], np.vstack(Ys)[:, 1:]
    P = U.shape[0]
    f = np.fft.rfftfreq(period, 1 / fs)[1:]
    diff = 1 - np.exp(-2j * np.pi * f / fs)
    Ub, Yb = U.mean(0), Y.mean(0)
    scale = 2 / (fs * period)                          # |DFT|² -> one-sided PSD of one period
    Suu = np.abs(Ub) ** 2 * scale
    band = _band(f, Suu, 20.0)
    excited = Suu >= np.percentile(Suu, 95) * 1e-2
    with np.errstate(divide="ignore", invalid="ignore"):
        H = np.where(excited, Yb / Ub / diff, np.nan)
        Hp = Y / U / diff
        Hstd = np.where(excited, np.std(Hp, axis=0, ddof=1) / np.sqrt(P) if P > 1 else np.inf, np.nan)
        coh = np.where(excited, np.abs(Yb) ** 2 / np.mean(np.abs(Y) ** 2, axis=0), 0.0)
        Svv = (np.var(Y, axis=0, ddof=1) if P > 1 else np.full(len(f), np.inf)) * scale / np.abs(diff) ** 2
    keep = excited
    return FRF(f=f[keep], H=H[keep], coherence=np.clip(coh[keep], 0, 1), H_std=Hstd[keep],
               noise_var=Svv[keep], Suu=Suu[keep], n_averages=P, band=band,
               poor_coherence=_ranges_below(f[keep], coh[keep], thr, band), fs=fs, method="H1")


#: ``_local_residual_var``: an input column that Gram–Schmidt reduces below this fraction of its
#: norm depends on the others (a multisine's unexcited lines leave U zero on most of a window)
LPM_RANK_RTOL = 1e-6


def _norm2(a: np.ndarray) -> np.ndarray:
    """Σ |a|² down the first axis: per window (column)."""
    return np.einsum("nk,nk->k", a.real, a.real) + np.einsum("nk,nk->k", a.imag, a.imag)


def _local_residual_var(Uw: np.ndarray, Yw: np.ndarray, powers: np.ndarray) -> np.ndarray:
    """‖residual‖² / dof of each window's least squares Yw ≈ [powers·Uw, powers] [g; t].

    In the coordinates V orthogonal to the transient columns (``powers``, the same for every
    window: Frisch–Waugh–Lovell, the same residual as the joint fit), the d + 1 input columns
    Vᵀ diag(u) p_j of all windows are orthonormalised together by Gram–Schmidt run twice
    (reorthogonalised: "twice is enough", Kahan and Parlett, in Parlett, The Symmetric
    Eigenvalue Problem, 1980), one vector operation per step where a stacked Householder QR
    makes LAPACK calls per window (several times slower); the residual is y with its projections on
    them removed, twice. A column reduced below LPM_RANK_RTOL of its norm depends on the
    others: it is dropped, and dof = w − (d + 1) − the columns kept (the unbiased estimator;
    a QR would put a direction of rounding noise in its place)."""
    Uws = Uw if Uw.ndim == 3 else Uw[None]           # several inputs: (m, K, w), each its d + 1 columns
    K, w = Uws.shape[1:]
    d1 = powers.shape[1]
    V = np.linalg.qr(powers, mode="complete")[0][:, d1:]
    r = V.T @ Yw.T                                  # (w − d1, K): one window per column
    buf = np.empty_like(r)
    basis, kept = [], np.zeros(K)

    def remove(a: np.ndarray) -> None:
        for _ in range(2):
            for q, qc in basis:
                np.multiply(q, np.einsum("nk,nk->k", qc, a), out=buf)
                a -= buf

    for Ui in Uws:
        for j in range(d1):
            a = (V * powers[:, j, None]).T @ Ui.T
            n0 = _norm2(a)
            remove(a)
            n1 = _norm2(a)
            ok = n1 > LPM_RANK_RTOL ** 2 * n0
            a *= np.where(ok, 1 / np.sqrt(np.where(ok, n1, 1.0)), 0.0)
            kept += ok
            basis.append((a, a.conj()))
    remove(r)
    return _norm2(r) / (w - d1 - kept)


def lpm_noise_var(U: np.ndarray, Y: np.ndarray, *, half_width: int = 5, degree: int = 2,
                  smooth: int = 31) -> np.ndarray:
    """σ²(k) = E|V(k)|² of each full-record DFT line, by the local polynomial method.

    Around each line k, over the 2R + 1 lines k + r (r = −R..R, shifted inwards at the ends),

        Y(k + r) = Σ_{s=0}^{d} (g_s U(k + r) + t_s) r^s + V(k + r)

    (G and the leakage transient T smooth over a few lines; Pintelon & Schoukens, System
    Identification, 2nd ed., 7.2.2), and σ²(k) = ‖residual‖² / (2R + 1 − 2(d + 1)), which is
    unbiased where the local model holds. The estimates (5 complex degrees of freedom each) are
    then median-smoothed over ``smooth`` lines: the noise spectrum is smooth, a resonance too
    sharp for the local polynomial only lifts a few lines. Unlike Welch's S_yy (1 − γ̂²) it
    does not fall back to a signal-proportional floor where γ̂² ≈ 1 (the 1/n_avg floor of
    ``estimate_frf``), so it is a weighting by the noise, not by the signal. U, Y may hold
    several records of the same lines, one per row (the last axis is the lines): they are
    estimated together, one stacked least squares per window position. Written by hand:
    the shared transient columns projected out once, Gram–Schmidt over all windows at once
    for the rest (``_local_residual_var``).

    Parameters
    ----------
    U, Y : numpy.ndarray
        Input and output DFT lines, (lines,) or (records, lines); several inputs as U of
        shape (records, m, lines), the local model then Σ_i g_i,s U_i (each input its
        polynomial), so R must leave w − (m + 1)(d + 1) degrees of freedom.
    half_width : int
        R: each local fit spans 2R + 1 lines.
    degree : int
        d, the polynomials' degree.
    smooth : int
        Lines of the median filter over the estimates.

    Returns
    -------
    numpy.ndarray
        σ²(k), the shape of Y.

    Raises
    ------
    IdentificationError
        With fewer than 2R + 1 lines.

    References
    ----------
    R. Pintelon, J. Schoukens, System Identification: A Frequency Domain Approach, 2nd ed.,
    Wiley 2012, 7.2.2.
    """
    U, Y = np.asarray(U, complex), np.asarray(Y, complex)
    n, w = Y.shape[-1], 2 * half_width + 1
    if n < w:
        raise IdentificationError(f"only {n} lines: the local noise estimate needs {w}")
    # a shift of the polynomials' origin leaves the span of a window's columns, so its residual,
    # unchanged: each window is fitted once, and an end line takes the fit of its shifted window
    powers = ((np.arange(w) - half_width) / half_width)[:, None] ** np.arange(degree + 1)
    Yw = sliding_window_view(Y, w, axis=-1).reshape(-1, w)
    if U.ndim == Y.ndim + 1:      # several inputs: (..., m, lines), each input its own columns
        Uw = np.stack([sliding_window_view(U[..., i, :], w, axis=-1).reshape(-1, w) for i in range(U.shape[-2])])
    else:
        Uw = sliding_window_view(U, w, axis=-1).reshape(-1, w)
    var = _local_residual_var(Uw, Yw, powers).reshape(Y.shape[:-1] + (n - w + 1,))
    var = var[..., np.clip(np.arange(n) - half_width, 0, n - w)]
    return median_filter(var, size=(1,) * (Y.ndim - 1) + (min(smooth, n),), mode="nearest")
