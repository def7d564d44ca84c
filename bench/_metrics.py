"""Figures of merit of a multichannel (m inputs × p outputs) model against the truth or the data.

Pure functions on numpy arrays, shared by ``bench_mimo.py`` and checked against closed forms in
tests/test_bench_metrics.py: the modes of A in a band and their shapes C v (antenna-model.md
2.32–2.33), their match to a list of true modes, the modal assurance criterion, the p × m
frequency response of a model and the H1 estimate of the data's, the FRF error in dB, and the
variance accounted for on held-out data with the initial state by least squares.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from antid.lti import continuous_poles, pole_frequency_damping, simulate_discrete

__all__ = ["Modes", "ModeScore", "model_modes", "match_modes", "mac", "score_modes", "frf_matrix",
           "MimoFRF", "h1_matrix", "frf_error_db", "vaf"]


@dataclass(frozen=True)
class Modes:
    """Oscillatory modes: frequency (Hz), damping ratio and complex shape over the p outputs.

    Attributes
    ----------
    f : numpy.ndarray
        (k,) undamped natural frequencies, Hz.
    zeta : numpy.ndarray
        (k,) damping ratios.
    shapes : numpy.ndarray
        (k, p) complex shapes (any scale; None when unknown).
    """

    f: np.ndarray
    zeta: np.ndarray
    shapes: np.ndarray | None = None


def model_modes(A: np.ndarray, C: np.ndarray, dt: float | None, band: tuple[float, float],
                max_damping: float = 0.3) -> Modes:
    r"""The oscillatory modes of x[k+1] = A x[k], y = C x in a band, with their shapes C v.

    Each eigenpair A v = z v with Im z > 0 is the continuous pole s = log(z)/Δt (2.33) of
    frequency f = |s|/2π and damping ζ = −Re s/|s| (2.32); its shape over the outputs is
    ψ = C v, the output the mode alone produces (a model's A and C in any state basis give
    the same ψ up to a complex scale, which :func:`mac` ignores).

    Parameters
    ----------
    A, C : array_like
        n × n and p × n (discrete, or continuous with ``dt`` None).
    dt : float or None
        Sample time (s); None for a continuous A.
    band : (float, float)
        Frequencies kept, Hz (inclusive).
    max_damping : float
        Poles more damped than this are not modes (noise and fit poles).

    Returns
    -------
    Modes
        Sorted by frequency.

    Examples
    --------
    >>> import numpy as np
    >>> w, z = 2 * np.pi * 2.0, 0.05
    >>> A = np.array([[0.0, 1.0], [-w * w, -2 * z * w]])
    >>> m = model_modes(A, np.eye(2), None, (1.0, 3.0))
    >>> [round(float(m.f[0]), 9), round(float(m.zeta[0]), 9)], m.shapes.shape
    ([2.0, 0.05], (1, 2))
    """
    A, C = np.atleast_2d(np.asarray(A, float)), np.atleast_2d(np.asarray(C, float))
    ev, V = np.linalg.eig(A)
    s = continuous_poles(ev, dt)
    f, zeta = pole_frequency_damping(s)
    keep = (s.imag > 0) & (f >= band[0]) & (f <= band[1]) & (zeta <= max_damping)
    order = np.argsort(f[keep])
    return Modes(f[keep][order], zeta[keep][order], (C @ V[:, keep]).T[order])


def match_modes(f: np.ndarray, f_true: np.ndarray, tol: float = 0.05) -> list[int | None]:
    """For each true mode, the index of the identified mode nearest in frequency within ``tol`` (relative).

    One to one: the pairs are taken in increasing |f − f_true|/f_true, each identified mode
    used once; a true mode left without one within ``tol`` gets None (not found).

    Parameters
    ----------
    f : array_like
        Identified frequencies.
    f_true : array_like
        True frequencies.
    tol : float
        Largest relative frequency error of a match.

    Returns
    -------
    list of int or None
        One entry per true mode.

    Examples
    --------
    >>> match_modes([2.02, 3.5, 1.0], [1.0, 2.0, 3.0])       # 3.0: 3.5 is 17 % off
    [2, 0, None]
    """
    f, f_true = np.asarray(f, float), np.asarray(f_true, float)
    err = np.abs(f[None, :] - f_true[:, None]) / f_true[:, None]
    out: list[int | None] = [None] * len(f_true)
    used: set[int] = set()
    for flat in np.argsort(err, axis=None):
        i, j = np.unravel_index(flat, err.shape)
        if err[i, j] > tol:
            break
        if out[i] is None and j not in used:
            out[i] = int(j)
            used.add(int(j))
    return out


def mac(a: np.ndarray, b: np.ndarray) -> float:
    r"""Modal assurance criterion MAC(a, b) = |aᴴb|² / (aᴴa · bᴴb), 0..1, blind to complex scale.

    Parameters
    ----------
    a, b : array_like
        Complex shapes of equal length.

    Returns
    -------
    float

    Examples
    --------
    >>> round(mac([1.0, 0.0], [1.0, 1.0]), 12), round(mac([1.0, 2j], [2j, -4.0]), 12)
    (0.5, 1.0)
    """
    a, b = np.asarray(a, complex).ravel(), np.asarray(b, complex).ravel()
    return float(np.abs(np.vdot(a, b)) ** 2 / (np.vdot(a, a).real * np.vdot(b, b).real))


@dataclass(frozen=True)
class ModeScore:
    """How an identified mode set matches the truth (:func:`score_modes`).

    Attributes
    ----------
    found, expected : int
        True modes matched, and their number.
    worst_df_pct, worst_dz_pct : float
        Largest |f − f₀|/f₀ and |ζ − ζ₀|/ζ₀ over the matched modes, % (nan: none matched).
    min_mac : float
        Smallest shape MAC over the matched modes (nan: none matched or no shapes).
    df_pct, dz_pct : numpy.ndarray
        Per true mode, its errors (nan where not found).
    """

    found: int
    expected: int
    worst_df_pct: float
    worst_dz_pct: float
    min_mac: float
    df_pct: np.ndarray
    dz_pct: np.ndarray

    def within(self, df_pct: float, dz_pct: float) -> int:
        """The true modes found within ``df_pct`` % in frequency and ``dz_pct`` % in damping.

        Parameters
        ----------
        df_pct, dz_pct : float
            Largest relative errors, %.

        Returns
        -------
        int
        """
        return int(np.sum((self.df_pct <= df_pct) & (self.dz_pct <= dz_pct)))


def score_modes(found: Modes, truth: Modes, tol: float = 0.05) -> ModeScore:
    """Match ``found`` to ``truth`` (:func:`match_modes`) and take the worst errors over the matches.

    Parameters
    ----------
    found, truth : Modes
        Identified and true modes (shapes optional).
    tol : float
        Relative frequency tolerance of a match.

    Returns
    -------
    ModeScore

    Examples
    --------
    >>> import numpy as np
    >>> truth = Modes(np.array([1.0, 2.0]), np.array([0.02, 0.01]), np.array([[1, 0], [0, 1]]))
    >>> got = Modes(np.array([1.01, 2.5]), np.array([0.025, 0.01]), np.array([[1, 0.1], [1, 1]]))
    >>> s = score_modes(got, truth)
    >>> s.found, s.expected, round(s.worst_df_pct, 6), round(s.worst_dz_pct, 6), round(s.min_mac, 6)
    (1, 2, 1.0, 25.0, 0.990099)
    >>> s.within(1.5, 30.0), s.within(1.5, 20.0)
    (1, 0)
    """
    pairs = [(i, j) for i, j in enumerate(match_modes(found.f, truth.f, tol)) if j is not None]
    df, dz = np.full(len(truth.f), np.nan), np.full(len(truth.f), np.nan)
    if not pairs:
        return ModeScore(0, len(truth.f), np.nan, np.nan, np.nan, df, dz)
    t, k = (np.array(x) for x in zip(*pairs))
    df[t] = 100 * np.abs(found.f[k] - truth.f[t]) / truth.f[t]
    dz[t] = 100 * np.abs(found.zeta[k] - truth.zeta[t]) / truth.zeta[t]
    macs = ([mac(found.shapes[j], truth.shapes[i]) for i, j in pairs]
            if found.shapes is not None and truth.shapes is not None else [np.nan])
    return ModeScore(len(pairs), len(truth.f), float(np.nanmax(df)), float(np.nanmax(dz)), float(np.min(macs)),
                     df, dz)


def frf_matrix(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, f_hz: np.ndarray,
               dt: float | None) -> np.ndarray:
    r"""The p × m frequency response H(λ) = C (λI − A)⁻¹ B + D on a grid.

    λ = e^{j2πfΔt} for a discrete model, j2πf for a continuous one (``dt`` None); one batched
    solve of (λI − A) X = B per line (no eigenvectors: a double integrator's Jordan block is fine).

    Parameters
    ----------
    A, B, C, D : array_like
        n × n, n × m, p × n, p × m.
    f_hz : array_like
        Frequencies, Hz.
    dt : float or None
        Sample time (s), None for continuous.

    Returns
    -------
    numpy.ndarray
        (len(f), p, m) complex.

    Examples
    --------
    >>> H = frf_matrix([[0.5]], [[1.0, 2.0]], [[1.0]], [[0.0, 0.0]], [0.0], 1.0)
    >>> H.shape, H[0].tolist()                  # DC: 1 / (1 - 0.5) and 2 / (1 - 0.5)
    ((1, 1, 2), [[(2+0j), (4+0j)]])
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D))
    f = np.atleast_1d(np.asarray(f_hz, float))
    w = 2j * np.pi * f
    lam = w if dt is None else np.exp(w * dt)
    n = A.shape[0]
    X = np.linalg.solve(lam[:, None, None] * np.eye(n) - A, np.broadcast_to(B.astype(complex), (len(f),) + B.shape))
    return C @ X + D


@dataclass(frozen=True)
class MimoFRF:
    """The H1 estimate of a p × m frequency response matrix (:func:`h1_matrix`).

    Attributes
    ----------
    f : numpy.ndarray
        Lines, Hz (DC excluded).
    H : numpy.ndarray
        (len(f), p, m) complex.
    coherence : numpy.ndarray
        (len(f), p) multiple coherence of each output with all the inputs, 0..1.
    """

    f: np.ndarray
    H: np.ndarray
    coherence: np.ndarray


def h1_matrix(records: Sequence[tuple[np.ndarray, np.ndarray]], fs: float, nperseg: int = 1024) -> MimoFRF:
    r"""H1 = S_yu S_uu⁻¹ and the multiple coherence γ²ᵢ = S_yᵢu S_uu⁻¹ S_uyᵢ / S_yᵢyᵢ, Welch-averaged.

    S_uu (m × m) and S_yu (p × m) are averaged over the Hann-windowed, half-overlapping,
    mean-removed segments of every record (u N × m, y N × p) at once: inputs excited together
    are separated by the input cross-spectrum, and records exciting one input each add up to
    a full-rank S_uu with no segment straddling two records.

    Parameters
    ----------
    records : sequence of (numpy.ndarray, numpy.ndarray)
        (u, y) records, N × m and N × p.
    fs : float
        Sample rate, Hz.
    nperseg : int
        Segment length (records shorter are skipped).

    Returns
    -------
    MimoFRF

    Examples
    --------
    >>> import numpy as np
    >>> u = np.random.default_rng(0).standard_normal((4096, 2))
    >>> frf = h1_matrix([(u, u @ np.array([[1.0, 0.5], [0.0, 2.0]]).T)], 1.0, 256)
    >>> bool(np.allclose(frf.H, [[1.0, 0.5], [0.0, 2.0]])), bool(np.allclose(frf.coherence, 1.0))
    (True, True)
    """
    win = np.hanning(nperseg + 1)[:-1]
    step = nperseg // 2

    def segments(x: np.ndarray) -> np.ndarray:
        s = np.lib.stride_tricks.sliding_window_view(x, nperseg, axis=0)[::step]   # (S, channels, nperseg)
        return np.fft.rfft(win * (s - s.mean(axis=-1, keepdims=True)), axis=-1)[..., 1:]

    used = [(np.atleast_2d(np.asarray(u, float).T).T, np.atleast_2d(np.asarray(y, float).T).T)
            for u, y in records if len(u) >= nperseg]
    U = np.concatenate([segments(u) for u, _ in used])      # (S, m, F)
    Y = np.concatenate([segments(y) for _, y in used])      # (S, p, F)
    Suu = np.einsum("sif,sjf->fij", U, U.conj())            # Σ u uᴴ
    Syu = np.einsum("sif,sjf->fij", Y, U.conj())
    Syy = np.einsum("sif,sif->fi", Y, Y.conj()).real
    H = Syu @ np.linalg.inv(Suu)
    coh = np.einsum("fij,fij->fi", H, Syu.conj()).real / Syy
    return MimoFRF(np.fft.rfftfreq(nperseg, 1 / fs)[1:], H, np.clip(coh, 0.0, 1.0))


def frf_error_db(H_model: np.ndarray, H_ref: np.ndarray, lines: np.ndarray | None = None
                 ) -> tuple[float, np.ndarray]:
    r"""median |20 log₁₀ |H_model / H_ref|| in dB, over the lines and elements, and per element.

    Parameters
    ----------
    H_model, H_ref : numpy.ndarray
        (F, p, m) complex responses on the same lines.
    lines : numpy.ndarray, optional
        Mask of the lines used: (F,) for every element, or (F, p) per output (e.g. where the
        output's multiple coherence is high); default all.

    Returns
    -------
    median : float
        Over every (line, element) used.
    per_element : numpy.ndarray
        (p, m) medians (nan where no line is used).

    Examples
    --------
    >>> import numpy as np
    >>> ref = np.ones((3, 1, 2), complex)
    >>> model = ref * np.array([1.0, 10 ** (-6 / 20)])      # element (0, 1) 6 dB low
    >>> med, per = frf_error_db(model, ref)
    >>> round(med, 9), np.round(per, 9).tolist()
    (3.0, [[0.0, 6.0]])
    """
    err = np.abs(20 * np.log10(np.abs(H_model) / np.abs(H_ref)))
    F, p, m = err.shape
    use = np.ones((F, p), bool) if lines is None else np.asarray(lines, bool)
    use = np.broadcast_to(use[:, None] if use.ndim == 1 else use, (F, p))
    mask = np.broadcast_to(use[:, :, None], err.shape)
    per = np.array([[np.median(err[mask[:, i, j], i, j]) if mask[:, i, j].any() else np.nan for j in range(m)]
                    for i in range(p)])
    return float(np.median(err[mask])), per


def vaf(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
        records: Sequence[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    r"""Variance accounted for per output, VAF = 100 (1 − var(y − ŷ)/var(y)), x₀ by least squares.

    Each record's response ŷ = 𝒪 x₀ + 𝒯 u is the model's forced response plus its free response
    from the initial state x₀ that best fits that record's y (least squares over the stacked
    outputs: the protocol of ../shared/realdata/README.md); the variances run over every
    record's samples together.

    Parameters
    ----------
    A, B, C, D : array_like
        Discrete model.
    records : sequence of (numpy.ndarray, numpy.ndarray)
        (u, y) held-out records, N × m and N × p.

    Returns
    -------
    numpy.ndarray
        (p,) VAF, % (−inf for a model whose response overflows).

    Examples
    --------
    >>> import numpy as np
    >>> u = np.random.default_rng(0).standard_normal((500, 1))
    >>> x, y = 3.0, []                              # x[k+1] = 0.9 x[k] + u[k], y = x, from x0 = 3
    >>> for uk in u[:, 0]:
    ...     y.append(x)
    ...     x = 0.9 * x + uk
    >>> np.round(vaf([[0.9]], [[1.0]], [[1.0]], [[0.0]], [(u, np.array(y)[:, None])]), 9).tolist()
    [100.0]
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D))
    n = A.shape[0]
    errs, ys = [], []
    with np.errstate(all="ignore"):
        for u, y in records:
            u = np.asarray(u, float).reshape(len(u), -1)
            y = np.asarray(y, float).reshape(len(y), -1)
            forced = simulate_discrete(A, B, C, D, u)
            # the free response from each unit initial state: columns of 𝒪 (N p × n)
            free = simulate_discrete(A, B, C, D, np.zeros((n, len(u), u.shape[1])), np.eye(n))
            obs = free.transpose(1, 2, 0).reshape(-1, n)
            r = (y - forced).ravel()
            if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(r))):
                return np.full(y.shape[1], -np.inf)
            x0 = np.linalg.lstsq(obs, r, rcond=None)[0]
            errs.append((r - obs @ x0).reshape(y.shape))
            ys.append(y)
    e, y = np.concatenate(errs), np.concatenate(ys)
    return 100 * (1 - e.var(axis=0) / y.var(axis=0))
