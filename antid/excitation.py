"""Field-test excitation signals: band-limited white noise, chirp, multisine, PRBS.

Each generator is a pure function returning ``n`` float64 samples at rate ``fs``,
deterministic for its ``numpy.random.Generator``. The :class:`Excitation` dataclass
names one test signal (what a field-test plan or the ``antid.test`` metadata says)
and generates it.

Amplitude convention: ``amplitude`` is the RMS value for the random-like signals
(white noise, multisine), whose peak depends on the realisation, and the peak value
for the constant-envelope ones (chirp: ``A cos φ(t)``, PRBS: ``±A``).

Written by hand here: the FFT noise shaping, the multisine line grid and its phases,
and the PRBS hold/tiling; ``scipy.signal.chirp`` and ``scipy.signal.max_len_seq``
do the rest.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.signal

from antid.errors import AntidError
from antid.fieldtest import KINDS


def _check_common(n: int, fs: float, amplitude: float) -> None:
    if not (isinstance(n, (int, np.integer)) and n >= 2):
        raise AntidError(f"excitation needs at least 2 samples, got n={n}")
    if not (math.isfinite(fs) and fs > 0):
        raise AntidError(f"excitation sample rate must be positive, got {fs} Hz")
    if not (math.isfinite(amplitude) and amplitude > 0):
        raise AntidError(f"excitation amplitude must be positive, got {amplitude}")


def _check_band(fs: float, f_lo: float, f_hi: float) -> None:
    if not (0 <= f_lo < f_hi <= fs / 2):
        raise AntidError(f"excitation band [{f_lo}, {f_hi}] Hz must satisfy 0 <= lo < hi <= fs/2 = {fs / 2} Hz")


def shaped_noise(n: int, fs: float, *, amplitude: float, gain: Callable[[np.ndarray], np.ndarray],
                 rng: np.random.Generator) -> np.ndarray:
    """Gaussian noise with amplitude spectrum ``gain(f)``, scaled to RMS ``amplitude``.

    The DFT coefficients X_k of white Gaussian noise are multiplied by gain(k fs / n),
    then u = IDFT(X) · amplitude / rms(IDFT(X)): zero-phase shaping, exact in the band
    (no filter transient, the process is stationary from the first sample), at the
    price of being circular over the n samples. Written by hand: scipy's filters shape
    noise only through rational transfer functions, with a start-up transient.
    """
    _check_common(n, fs, amplitude)
    spectrum = np.fft.rfft(rng.standard_normal(n))
    spectrum *= gain(np.fft.rfftfreq(n, 1.0 / fs))
    u = np.fft.irfft(spectrum, n)
    rms = np.sqrt(np.mean(u**2))
    if rms == 0.0:
        raise AntidError(f"noise shaping leaves no DFT line of {n} samples at {fs} Hz")
    return u * (amplitude / rms)


def white_noise(n: int, fs: float, *, amplitude: float, f_lo: float, f_hi: float,
                rng: np.random.Generator) -> np.ndarray:
    """Gaussian noise band-limited to ``[f_lo, f_hi]`` Hz, scaled to RMS ``amplitude``.

    An ideal (brick-wall) band-pass on the DFT lines (:func:`shaped_noise`): flat power
    amplitude² / (f_hi - f_lo) inside the band, none outside.
    """
    _check_band(fs, f_lo, f_hi)
    return shaped_noise(n, fs, amplitude=amplitude, rng=rng,
                        gain=lambda f: ((f >= f_lo) & (f <= f_hi)).astype(float))


def chirp(n: int, fs: float, *, amplitude: float, f0: float, f1: float,
          method: str = "linear") -> np.ndarray:
    """Swept sine ``amplitude · cos(phi(t))`` from ``f0`` at t = 0 to ``f1`` at the last sample.

    ``method`` is ``"linear"`` (f(t) = f0 + (f1 - f0) t / T) or ``"logarithmic"``
    (f(t) = f0 (f1 / f0)^(t / T)), T = (n - 1) / fs; phase by ``scipy.signal.chirp``.
    """
    _check_common(n, fs, amplitude)
    if method not in ("linear", "logarithmic"):
        raise AntidError(f"chirp method must be linear or logarithmic, got {method!r}")
    if not (0 <= f0 <= fs / 2 and 0 <= f1 <= fs / 2) or (method == "logarithmic" and min(f0, f1) <= 0):
        raise AntidError(f"chirp frequencies {f0} -> {f1} Hz must lie in (0, fs/2 = {fs / 2}] Hz")
    t = np.arange(n) / fs
    return amplitude * scipy.signal.chirp(t, f0=f0, t1=t[-1], f1=f1, method=method)


class Multisine(NamedTuple):
    """A periodic multisine: the samples, its period in samples, and the excited DFT lines."""

    u: np.ndarray
    period: int
    lines: np.ndarray  # line k sits at k · fs / period Hz


def default_period(n: int, fs: float, f_lo: float) -> int:
    """Smallest divisor P of ``n`` with fs / P <= ``f_lo``: the period grid resolves the band's low edge
    and ``n`` holds a whole number of periods."""
    target = math.ceil(fs / f_lo - 1e-9) if f_lo > 0 else n
    for p in range(max(1, target), n + 1):
        if n % p == 0:
            return p
    return n


def multisine(n: int, fs: float, *, amplitude: float, f_lo: float, f_hi: float,
              period: int | None = None, phases: str = "random",
              rng: np.random.Generator | None = None) -> Multisine:
    """Flat-amplitude multisine on every line of the period grid in ``[f_lo, f_hi]``, RMS ``amplitude``.

    One period of P samples is u_p[m] = Σ_k cos(2π k m / P + φ_k) over the lines
    k with f_lo <= k fs / P <= f_hi, built as an inverse real DFT; the signal is n / P
    exact repetitions, so it is exactly periodic and its DFT over any whole number of
    periods is zero off the excited lines. Phases: ``"random"`` draws φ_k uniformly in
    [0, 2π) from ``rng``; ``"schroeder"`` uses φ_k = -π i (i + 1) / K for the i-th of K
    lines (i = 0..K-1), which keeps the crest factor low.

    ``period`` defaults to :func:`default_period`; ``n`` must be a multiple of it.
    """
    _check_common(n, fs, amplitude)
    _check_band(fs, f_lo, f_hi)
    p = default_period(n, fs, f_lo) if period is None else int(period)
    if p < 2 or n % p:
        raise AntidError(f"multisine: {n} samples are not a whole number of periods of {p} samples")
    k = np.arange(p // 2 + 1)
    f_line = k * fs / p
    lines = k[(f_line >= f_lo) & (f_line <= f_hi) & (k > 0)]
    # The Nyquist line (k = P/2) of a real signal carries only a cosine; leave it out.
    lines = lines[2 * lines != p]
    if lines.size == 0:
        raise AntidError(f"multisine: no line of the {fs / p:g} Hz grid lies in [{f_lo}, {f_hi}] Hz")
    if phases == "random":
        if rng is None:
            raise AntidError("multisine with random phases needs a random generator")
        phi = rng.uniform(0.0, 2.0 * np.pi, lines.size)
    elif phases == "schroeder":
        i = np.arange(lines.size)
        phi = -np.pi * i * (i + 1) / lines.size
    else:
        raise AntidError(f"multisine phases must be random or schroeder, got {phases!r}")
    spectrum = np.zeros(p // 2 + 1, dtype=complex)
    spectrum[lines] = np.exp(1j * phi)
    one = np.fft.irfft(spectrum, p)
    one *= amplitude / np.sqrt(np.mean(one**2))
    return Multisine(np.tile(one, n // p), p, lines)


def prbs_hold(fs: float, f_hi: float) -> int:
    """Samples per PRBS bit so that ``f_hi`` lies below the held spectrum's -3 dB point.

    A bit held k samples has the spectrum sinc²(f k / fs), -3 dB at about 0.443 fs / k;
    k = floor(0.443 fs / f_hi) keeps f_hi inside.
    """
    return max(1, int(0.443 * fs / f_hi))


def prbs_plan(fs: float, f_lo: float, f_hi: float, hold: int | None = None,
              nbits: int | None = None) -> tuple[int, int]:
    """Samples per bit and register length of a PRBS for the band ``[f_lo, f_hi]``.

    ``hold`` defaults to :func:`prbs_hold` (``f_hi``); ``nbits`` to the shortest register
    (at least 2, at most 32) whose period (2^nbits - 1) · hold / fs is at least 1 / ``f_lo``,
    so the period's line spacing resolves the band's low edge.
    """
    k = prbs_hold(fs, f_hi) if hold is None else int(hold)
    if k < 1:
        raise AntidError(f"PRBS hold must be at least 1 sample, got {hold}")
    if nbits is None:
        nbits = min(32, max(2, math.ceil(math.log2(fs / (k * f_lo) + 1)))) if f_lo > 0 else 16
    if not 2 <= nbits <= 32:
        raise AntidError(f"PRBS register length must be 2..32 bits, got {nbits}")
    return k, nbits


def prbs(n: int, fs: float, *, amplitude: float, f_lo: float, f_hi: float,
         rng: np.random.Generator | None = None, hold: int | None = None,
         nbits: int | None = None) -> np.ndarray:
    """Maximum-length binary sequence, ``±amplitude``, each bit held ``hold`` samples.

    Hold and register length from :func:`prbs_plan`. The register's initial state comes
    from ``rng`` (any nonzero state gives a cyclic shift of the same sequence). The
    sequence repeats to fill ``n`` samples; its periodic autocorrelation per bit is the
    MLS one: L at lag 0 and -1 at every other lag, L = 2^nbits - 1. Sequence by
    ``scipy.signal.max_len_seq``.
    """
    _check_common(n, fs, amplitude)
    _check_band(fs, f_lo, f_hi)
    k, nbits = prbs_plan(fs, f_lo, f_hi, hold, nbits)
    state = None
    if rng is not None:
        state = rng.integers(0, 2, nbits)
        if not state.any():
            state[0] = 1
    length = min(2**nbits - 1, -(-n // k))
    seq, _ = scipy.signal.max_len_seq(nbits, state=state, length=length)
    return np.resize(np.repeat(amplitude * (2.0 * seq - 1.0), k), n)


class ExcitationSignal(NamedTuple):
    """Generated samples; ``period`` (samples) and ``lines`` where the signal is periodic."""

    u: np.ndarray
    period: int | None
    lines: np.ndarray | None


@dataclass(frozen=True)
class Excitation:
    """One test signal: kind, amplitude (RMS or peak, see the module doc), band in Hz.

    ``period`` (samples) fixes the multisine period grid (default :func:`default_period`);
    ``phases`` is the multisine phase rule; ``chirp_method`` the sweep law (the chirp runs
    f_lo -> f_hi over the test); ``hold`` the samples per PRBS bit.
    """

    kind: str = "white_noise"
    amplitude: float = 1.0
    f_lo: float = 0.05
    f_hi: float = 20.0
    period: int | None = None
    phases: str = "random"
    chirp_method: str = "linear"
    hold: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise AntidError(f"unknown excitation {self.kind!r}; choose one of {', '.join(KINDS)}")

    def generate(self, n: int, fs: float, rng: np.random.Generator) -> ExcitationSignal:
        """``n`` samples at ``fs`` Hz; periodic kinds also report period and lines."""
        common = dict(amplitude=self.amplitude, f_lo=self.f_lo, f_hi=self.f_hi)
        if self.kind == "white_noise":
            return ExcitationSignal(white_noise(n, fs, rng=rng, **common), None, None)
        if self.kind == "chirp":
            _check_band(fs, self.f_lo, self.f_hi)
            return ExcitationSignal(chirp(n, fs, amplitude=self.amplitude, f0=self.f_lo, f1=self.f_hi,
                                          method=self.chirp_method), None, None)
        if self.kind == "multisine":
            return ExcitationSignal(*multisine(n, fs, period=self.period, phases=self.phases, rng=rng, **common))
        k, nbits = prbs_plan(fs, self.f_lo, self.f_hi, self.hold)
        period = k * (2**nbits - 1)
        u = prbs(n, fs, rng=rng, hold=k, nbits=nbits, **common)
        return ExcitationSignal(u, period if period <= n else None, None)
