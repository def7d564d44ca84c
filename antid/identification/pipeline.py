"""The identification pipeline: recordings -> ``antid.model/2`` document (kind "identified").

1. FRF (``antid.identification.frf``, H1 Welch over all segments of all logs): the excited band, the
   significantly coherent band (the ML weighting is not Welch's: ``refine.line_data``).
   The number k of z = 1 integrators (0, 1, 2) is given, or taken from the FRF's low-frequency
   slope and phase (``detect_integrators``; the log's ``integrators`` metadata wins).
2. Poles (``antid.identification.subspace``): PO-MOESP on u → Δ^k y, the k integrators put back exactly, at a
   ladder of decimated rates fs_d ≈ 5 f_top with f_top = f_hi, f_hi/2.5, f_hi/6.25, so that
   every mode is seen at 4–10× oversampling by at least one rung; each rung gives the stable
   modes of its stabilisation diagram and its model's poles in the band it owns
   (``pole_candidates``; duplicates within 2 % merged; the 2.88/2.99 Hz pair is 3.8 % apart).
3. Refinement (``antid.identification.refine``): frequency-domain ML on the full-record DFT lines of each
   segment (the k integrators exact, transient terms per segment), modes pruned and added by BIC on
   at most SELECT_LINES lines (every k-th line, spaced at most SELECT_SPACING_HZ:
   ``refine.thin_lines``, each a valid data set of its own): that model is the one step 4
   judges and validates; the delivered one is its structure refitted on every line (step 4);
   95 % CIs from the Jacobian covariance of that last fit (of a kept output-error model, from
   its own Jacobian and the noise spectrum: ``refine.output_error_fit``).
4. Held-out data (``holdout``, default the last 30 %; interleaved blocks for a chirp test,
   ``antid.records.split_records``): steps 2–3 run on the estimation part only; the subspace
   model and the refined one are compared on the held-out part's H1 FRF (coherence-weighted
   log-magnitude and phase error) and the better one is kept (the refined one, in practice);
   on short records (≤ OE_MAX_SAMPLES estimation samples) ``refine.output_error`` polishes of
   both join them and all are compared by the held-out simulation fit instead (``_scores``);
   that model is validated on the held-out part (``antid.validation.verdict.validate_arrays``), which
   gives the document's ``validation`` section. Then the kept refined structure (its modes
   and real poles, no re-selection) is refitted on all the data: the standard practice —
   choose and validate with the split, deliver the estimate from all data — because 30 %
   less data widens every CI by ~20 % for nothing, while the held-out figures stay those of
   a model that never saw the held-out part. A subspace model, if kept, is delivered as
   estimated on the estimation part. ``holdout=None`` estimates on everything and leaves
   ``validation`` empty (``multichannel.measure_modes`` uses that to identify the measured modes of validation data).
5. Modal form (``antid.identification.modalform``), continuous model by the exact ZOH inverse (logm).
``order`` forces the number of modes (oscillatory pairs) of the refined model.
"""
from __future__ import annotations

import dataclasses
import hashlib
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from antid import __version__
from antid.errors import AntidError, IdentificationError
from antid.identification.frf import FRF, estimate_frf
from antid.identification.modalform import ModalForm, modal_form
from antid.identification.refine import (
    ModalFit,
    OutputErrorFit,
    bic,
    line_data,
    mode_resolved,
    output_error_fit,
    refine_modal,
    thin_lines,
)
from antid.identification.subspace import (
    SAMPLES_PER_BLOCK_ROW,
    StabilisationDiagram,
    SubspaceResult,
    decimation_factor,
    po_moesp,
    pole_modes,
)
from antid.lti import StateSpaceMatrices, c2d, d2c
from antid.modeldoc import MAX_MODES, Channel, ModelDocument, anti_resonances, channels
from antid.records import Records, auto_split_mode, split_records
from antid.threads import one_blas_thread
from antid.validation.verdict import nrmse_fit, simulate_compare, validate_arrays
from fieldlogs import FieldLogError, parse_selectors, read_metadata, read_signals
from fieldlogs.progress import Progress, report, scaled

if TYPE_CHECKING:
    from antid.analytical.antennas import AntennaConfig

MIN_STATES = 7      # smallest top order of a stabilisation diagram: two modes, two real poles, one spare
OE_MAX_SAMPLES = 5000   # output-error candidate only up to this many estimation samples (a simulation per residual)
OE_POLE_BOUND = 1 - 1e-6   # |z| above which an output-error pole sits at its bound (refine.output_error: 1 − 1e-7)
F_FLOOR = 0.05      # Hz, lowest line used (the rigid-body integrator dominates below)
SELECT_LINES = 1500   # frequency lines used for model-order selection, at most
RUNG_PERIODS = 250   # periods of its lowest owned mode that bound a rung's record (pole_candidates)
SELECT_SPACING_HZ = 0.015  # and at most this line spacing (so modes with ζ f > 0.015 Hz span lines)
HEAVY_DAMPING = 0.2      # a finer rung's stable modes this damped are candidates below its band too
HEAVY_SEPARATION = 0.2   # if no candidate is this near (|Δs|/|s|, pole_candidates)


def min_samples(order: int | None = None) -> int:
    """Samples a segment needs to be used.

    SAMPLES_PER_BLOCK_ROW per block row of the subspace step, whose block rows i must exceed
    the top order of its diagram, max(MIN_STATES, 2 order + 2) states (``order`` modes and
    two real poles), at the rate the data have (short records are not decimated:
    :func:`pole_candidates`).

    Parameters
    ----------
    order : int, optional
        Modes forced; None for the automatic choice.

    Returns
    -------
    int
    """
    return SAMPLES_PER_BLOCK_ROW * (max(MIN_STATES, 2 * (order or 0) + 2) + 1)


MIN_SAMPLES = min_samples()


def fit_band(frf: FRF, fs: float, T: float) -> tuple[float, float]:
    """The band (Hz) whose lines the fit uses.

    The excited band, above max(F_FLOOR, 3/T), up to the last line whose coherence (smoothed
    over 9 lines) is significant: above 1 − 0.05^{1/(n_avg−1)}, the 95 % point of γ̂² for
    uncorrelated signals (Bendat & Piersol 9.71), and below 0.4 fs. The ML fit weights by the
    noise, so it needs coherence to be real, not high: it finds the modes at γ² ≈ 0.05 too.

    Parameters
    ----------
    frf : FRF
        H1 FRF of the data.
    fs : float
        Sample rate (Hz).
    T : float
        Length of the longest record (s).

    Returns
    -------
    (float, float)
        Lowest and highest frequency (Hz).

    Raises
    ------
    IdentificationError
        No coherent line, or a band less than an octave wide.
    """
    lo = max(frf.band[0], F_FLOOR, 3.0 / T)
    thr = 1 - 0.05 ** (1 / max(frf.n_averages - 1, 1))
    coh = np.convolve(frf.coherence, np.ones(9) / 9, mode="same")
    good = (frf.f >= lo) & (frf.f <= frf.band[1]) & (coh >= thr)
    if not np.any(good):
        raise IdentificationError(f"no coherent band: the output is uncorrelated with the input (coherence below "
                                  f"its significance level {thr:.2f}) in the excited band "
                                  f"{frf.band[0]:.3g}–{frf.band[1]:.3g} Hz")
    hi = min(float(frf.f[good][-1]), 0.4 * fs)
    if hi <= 2 * lo:
        raise IdentificationError(f"coherent band {lo:.3g}–{hi:.3g} Hz too narrow to identify a model")
    return lo, hi


def detect_integrators(frf: FRF, band: tuple[float, float], metadata: dict | None = None) -> int:
    """Number of z = 1 integrators (0, 1, 2) of the data.

    Parameters
    ----------
    frf : FRF
        H1 FRF of the data.
    band : (float, float)
        The fitted band (:func:`fit_band`), Hz.
    metadata : dict, optional
        The log's ``antid.test`` metadata: an ``integrators`` entry wins.

    Returns
    -------
    int

    Raises
    ------
    IdentificationError
        A metadata entry that is not 0, 1 or 2.

    Notes
    -----
    The log's ``integrators`` metadata entry when it has one; else the low-frequency slope of
    the measured FRF magnitude, −20 dB/decade per integrator: the coherence-weighted
    least-squares slope of 20 log10|H| against log10 f over the coherent lines in
    [f_lo, 3 f_lo] (f_lo the bottom of the fitted band, below the structural modes of an
    axis), in integrators; and the coherence-weighted mean phase there, −90° per integrator
    (modulo the 180° of a sign inversion). The count is the smaller of the two, rounded and
    clipped to 0..2: a real loop's lags and delays (a filtered velocity, a current loop)
    steepen the slope and add phase lag, never the reverse, so the smaller estimate is the
    less biased one (current → filtered motor velocity of the two-mass bench falls at
    −32 dB/dec with −126° of phase: one integrator). The count must also agree with the phase: within
    45° of −90° per integrator, modulo 180°; else one fewer. A slope alone is no integrator:
    below a resonance whose anti-resonance is lower still (torque → acceleration of the DaISy
    flexible arm: −18 dB/dec but −165°, a sign inversion and no integrator) the magnitude
    falls while the phase says 0 or 2.
    """
    meta = (metadata or {}).get("integrators")
    if meta is not None:
        try:
            n = int(meta)
        except ValueError:
            raise IdentificationError(f"metadata integrators={meta!r} is not 0, 1 or 2") from None
        if n not in (0, 1, 2):
            raise IdentificationError(f"metadata integrators={meta!r} is not 0, 1 or 2")
        return n
    m = _low_coherent_lines(frf, band[0])
    w = frf.coherence[m]
    n_slope = -np.polyfit(np.log10(frf.f[m]), 20 * np.log10(np.abs(frf.H[m])), 1, w=np.sqrt(w))[0] / 20
    n_phase = -np.degrees(np.sum(w * np.unwrap(np.angle(frf.H[m]))) / np.sum(w)) / 90
    n_phase += 2 * np.round((n_slope - n_phase) / 2)      # a sign inversion is ±180°, not two integrators
    n = int(np.clip(np.round(min(n_slope, n_phase)), 0, 2))
    off = (n_phase - n + 1) % 2 - 1                       # phase error of n integrators, modulo 180°
    return max(n - 1, 0) if abs(off) > 0.5 else n


def _low_coherent_lines(frf: FRF, f_lo: float) -> np.ndarray:
    """Indices of the lines that speak for the low-frequency asymptote: those in [f_0, 3 f_0]
    whose coherence is significant (above 1 − 0.05^{1/(n_avg−1)}, as :func:`fit_band`'s top),
    f_0 the first such line at or above ``f_lo``; at least the first three such lines. The
    bottom of the fitted band need not be coherent (a force → acceleration FRF vanishes
    towards 0 Hz), and a slope read off noise makes an integrator of nothing."""
    thr = 1 - 0.05 ** (1 / max(frf.n_averages - 1, 1))
    coherent = np.flatnonzero((frf.f >= f_lo) & (frf.coherence >= thr))
    if coherent.size < 3:
        return np.flatnonzero(frf.f >= f_lo)[:3] if np.sum(frf.f >= f_lo) >= 3 else np.argsort(frf.f)[:3]
    f0 = frf.f[coherent[0]]
    inside = coherent[frf.f[coherent] <= 3 * f0]
    return inside if inside.size >= 3 else coherent[:3]


def pole_candidates(records: Records, fs: float, f_hi: float, progress: Progress | None, where: str,
                    integrators: int = 1) -> tuple[list[tuple[float, float]], SubspaceResult]:
    """Modes for the refinement to start from, from a ladder of subspace models (step 2).

    Parameters
    ----------
    records : list of (u, y)
        The estimation records.
    fs : float
        Their sample rate (Hz).
    f_hi : float
        Top of the fitted band (Hz).
    progress : callable or None
        ``progress(fraction, stage)``.
    where : str
        What the records are (a log's path), for the error message.
    integrators : int
        z = 1 integrators put back exactly (``subspace``).

    Returns
    -------
    candidates : list of (float, float)
        (frequency Hz, damping) of each candidate mode, by frequency.
    top : SubspaceResult
        The finest rung (for its stabilisation diagram).

    Raises
    ------
    IdentificationError
        Too few samples for any rung.

    Notes
    -----
    Rungs f_top = f_hi, f_hi/2.5, f_hi/6.25, at fs_d ≈ 5 f_top (module docstring, step 2).
    Every rung gives the stable modes of its stabilisation diagram and the poles of its
    model at the automatic order (ζ < 0.9 both) in the band it owns: up to fs_d/4 (and
    0.8 f_hi), down to the next rung's fs_d/4 (the last rung: all), where it sees them at ≥ 4×
    oversampling and no coarser rung does. The model's poles also hold the well-damped and
    weakly excited modes a diagram's stability test misses (the 2.67 Hz rate-loop mode,
    ζ ≈ 0.6, of dsn34). Duplicates within 2 % are merged (the 2.88/2.99 Hz pair is 3.8 %
    apart). A spurious candidate costs the refinement one BIC pruning step; a missed mode
    costs it a search.

    A rung above the last only owns modes above the next one's fs_d/4 ≈ 0.31 f_top:
    RUNG_PERIODS periods of that frequency bound its record (the subspace cost is linear in
    it), taken where the input excites the band it owns (``subspace.excited_samples``: a
    chirp's first samples hold only the bottom of its sweep); the last rung uses all the
    data (its slowest modes need them).

    A heavily damped mode (ζ ≥ HEAVY_DAMPING) is broad enough for a finer rung to resolve
    below its own band, and the rung that owns it may not (dsn70's 3.35 Hz velocity-loop pair,
    ζ 0.46, is in the stable set of the 8 Hz rung only): a finer rung's stable such mode is a
    candidate too when no candidate lies within HEAVY_SEPARATION of it (relative s-plane
    distance, :func:`pole_distance`); without it the fit starts a mode short and finds it
    only by a search. A rung's stable modes count up to the top of the band it owns, fs_d/4,
    past the f_top its diagram is drawn to: on a whole chirp record such a pair can lie in
    the coarsest rung's stable set only just above its f_top.
    """
    rungs: list[tuple[float, SubspaceResult]] = []
    f_top = f_hi
    # the first rung also when fs < 5 f_hi (no decimation: data already near the band); block rows
    # and top order shrink to short records (po_moesp)
    while len(rungs) < 3 and (not rungs or f_top * 5 <= fs):
        last = len(rungs) == 2 or f_top / 2.5 * 5 > fs
        # the lowest owned frequency, the next rung's fs_d/4, over RUNG_PERIODS periods at this rung's fs_d
        # and from where the input excites the band it owns (a chirp's stretch that sweeps it)
        q, q_next = decimation_factor(fs, f_top), decimation_factor(fs, f_top / 2.5)
        cap = {} if last else {"max_samples": int(RUNG_PERIODS * 4 * q_next / q),
                               "excited_band": (fs / (4 * q_next), min(fs / (4 * q), 0.8 * f_hi))}
        try:
            r = po_moesp(records, fs, f_top=f_top, n_max=30, block_rows=32, integrators=integrators, **cap)
        except IdentificationError:
            break                # too few samples at this rate: refine decides
        rungs.append((f_top, r))
        f_top /= 2.5
        report(progress, 0.15 + 0.1 * len(rungs), f"subspace: decimated rung {len(rungs)}")
    if not rungs:
        n = max(len(u) for u, _ in records)
        raise IdentificationError(f"{where}: too few samples: the longest segment has {n} ({n / fs:.1f} s), "
                                  f"too short for modes up to {f_hi:.3g} Hz")
    cands: list[tuple[float, float]] = []

    def add(f: float, z: float) -> None:
        if not any(abs(f - g) <= 0.02 * f for g, _ in cands):
            cands.append((f, z))

    heavy = []      # finer rungs' stable heavily damped modes (docstring)
    for k in reversed(range(len(rungs))):       # coarsest first: its values win the merge
        f_top, r = rungs[k]
        lo = 0.25 / rungs[k + 1][1].dt if k + 1 < len(rungs) else 0.0
        hi = min(0.25 / r.dt, 0.8 * f_hi)
        # its whole band: the diagram's f_max is f_top, and a rung owns modes up to fs_d/4 ≥ 1.25 f_top
        stable = r.stabilisation.stable_modes(f_max=hi)
        for f, z in stable + list(zip(*pole_modes(r.A, r.dt))):
            if lo < f <= hi and 0 < z < 0.9:
                add(f, z)
        heavy += [(f, z) for f, z in stable if f <= hi and HEAVY_DAMPING <= z < 0.9]
    for f, z in heavy:
        if all(pole_distance((f, z), c) > HEAVY_SEPARATION for c in cands):
            cands.append((f, z))
    return sorted(cands), rungs[0][1]


def pole_distance(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Relative distance |s_a − s_b| / |s_a| of the upper-half-plane poles of two modes.

    Parameters
    ----------
    a, b : (float, float)
        (frequency Hz, damping) of each mode (2.32: s = 2πf (−ζ + j√(1−ζ²))).

    Returns
    -------
    float
    """
    sa, sb = (2 * np.pi * f * complex(-z, np.sqrt(max(1 - z * z, 0.0))) for f, z in (a, b))
    return abs(sa - sb) / abs(sa)


def _frf_error(H_model: np.ndarray, frf: FRF, band: tuple[float, float]) -> float:
    """Coherence-weighted mean |log(H_model / H)| (natural-log units: magnitude and phase)."""
    m = (frf.f >= band[0]) & (frf.f <= band[1])
    e = np.abs(np.log(H_model[m] / frf.H[m]))
    w = frf.coherence[m]
    return float(np.sum(w * e) / np.sum(w))


def _fit_percent(H_model: np.ndarray, frf: FRF, band: tuple[float, float]) -> float:
    m = (frf.f >= band[0]) & (frf.f <= band[1])
    return float(100 * (1 - np.linalg.norm(H_model[m] - frf.H[m]) / np.linalg.norm(frf.H[m] - frf.H[m].mean())))


@dataclass
class Identification:
    """What :func:`identify` found, and what it found it from.

    Attributes
    ----------
    model : ModelDocument
        The identified model (kind "identified").
    frf : FRF
        The H1 FRF of all the data (the band, the coherence, the lines the plots draw).
    stabilisation : StabilisationDiagram
        The finest subspace rung's stabilisation diagram.
    fit : ModalFit
        The frequency-domain refinement of the delivered structure (its CIs, its history).

    Examples
    --------
    A simulated 120 s field test of the dsn34 axis (rate command → encoder, one integrator):

    >>> from fieldlogs import Recording
    >>> from antid import identify, load_antenna, simulate_test
    >>> test = simulate_test(load_antenna("dsn34"), duration_s=120.0, seed=1)
    >>> u, y = test.signals["rate_cmd"], test.signals["encoder"]
    >>> found = identify([Recording("sim", 200.0, 0, {"u": u, "y": y}, [(0, len(u))], {}, [])], "u", "y",
    ...                  holdout=None)
    >>> found.model.kind, found.model.provenance["integrators"], found.model.modes[0].kind
    ('identified', 1, 'rigid')
    >>> f = found.fit.freq_hz                                 # the refinement's modes, Hz
    >>> bool(any(abs(fk - 2.93) < 0.05 for fk in f)), len(found.stabilisation.orders) > 5
    (True, True)
    """

    model: ModelDocument
    frf: FRF
    stabilisation: StabilisationDiagram
    fit: ModalFit


@dataclass
class _Data:
    """The records of an identification and what the first look at them found (steps 1, 4)."""

    fs: float
    records: Records          # every gap-free record long enough
    spans: list               # (recording, start, stop) of each record
    frf: FRF
    band: tuple[float, float]
    integrators: int
    est: Records              # estimation part
    val: Records | None       # held-out part, None without a split
    split: str                # the split, or why there is none
    holdout: float | None     # the fraction asked for


@dataclass
class _Choice:
    """The model kept (step 4) and how it was chosen."""

    name: str                 # "refined", "subspace" or "output-error (from …)"
    matrices: tuple           # (A, B, C, D) at 1/fs
    scores: dict[str, float]
    criterion: str
    judged: str
    intervals: tuple | None = None   # an output-error model's (f, ci_f, ci_ζ): ``refine.OutputErrorFit``


def identify(recordings: Sequence, input: str, output: str, *, order: int | None = None,
             drive: AntennaConfig | None = None, holdout: float | None = 0.3, progress: Progress | None = None,
             integrators: int | None = None) -> Identification:
    """Identify the input → output model of one axis from one or more recordings.

    The steps are those of the module docstring: the FRF and the band, the integrators,
    subspace pole candidates, the frequency-domain ML refinement with BIC selection, the
    choice on held-out data and its validation, the refit on all the data, the modal form.

    Parameters
    ----------
    recordings : sequence of fieldlogs.Recording
        Recordings of the same axis, at the same rate.
    input, output : str
        Selectors: keys of ``Recording.signals`` (canonical text).
    order : int, optional
        Number of oscillatory modes to force; None chooses by BIC.
    drive : AntennaConfig, optional
        Also fit the drive parameters of this configuration (:mod:`antid.identification.drivefit`).
    holdout : float or None
        Fraction of the data held out to choose and validate the model (module docstring,
        step 4); None: no split, ``validation`` left empty.
    progress : callable, optional
        ``progress(fraction, stage)``.
    integrators : int, optional
        z = 1 integrators of the model (0, 1, 2: the rigid-body mode, one ``modes`` entry of
        kind "rigid" when ≥ 1); None detects them (:func:`detect_integrators`).

    Returns
    -------
    Identification
        ``model`` is the document; its ``validation`` holds the held-out validation of the
        model estimated on the estimation part, and names the split (``split``) and what was
        estimated on what (``model``); or, when the data cannot be split, why not (``skipped``).

    Raises
    ------
    IdentificationError
        With a one-line message when the data cannot give a model.

    Examples
    --------
    >>> import numpy as np, scipy.signal
    >>> from fieldlogs import Recording
    >>> from antid import identify
    >>> fs, n = 100.0, 30_000
    >>> u = np.random.default_rng(0).standard_normal(n)
    >>> w, z = 2 * np.pi * 5.0, 0.02                           # a 5 Hz mode, ζ = 0.02
    >>> A, B = np.array([[0, 1], [-w * w, -2 * z * w]]), np.array([[0], [w * w]])
    >>> plant = scipy.signal.cont2discrete((A, B, np.array([[1, 0]]), np.zeros((1, 1))), 1 / fs)
    >>> y = scipy.signal.dlsim(plant, u)[1][:, 0] + 1e-3 * np.random.default_rng(1).standard_normal(n)
    >>> rec = Recording("sim", fs, 0, {"u": u, "y": y}, [(0, n)], {}, [])
    >>> found = identify([rec], "u", "y", integrators=0, holdout=None)
    >>> [round(m.frequency_hz, 2) for m in found.model.modes if m.kind == "flexible"]
    [5.0]
    """
    # the second core runs independent stages instead of BLAS threads (``side`` in _estimate)
    with one_blas_thread():
        fs = _check_options(recordings, order, holdout)
        data = _prepare(recordings, input, output, fs, order, holdout, integrators, progress)
        fit, sub, choice, validation = _estimate(data, order, progress, recordings[0].path)
        report(progress, 0.95, "modal form")
        mf = modal_form(*choice.matrices, dt=1 / fs)
        doc = _document(recordings, input, output, data, mf, fit, sub, choice, validation)
        if drive is not None:
            attach_drive_fit(doc, [data.frf], drive)
        report(progress, 1.0, "done")
        return Identification(doc, data.frf, sub.stabilisation, fit)


def _check_options(recordings: Sequence, order: int | None, holdout: float | None) -> float:
    """The recordings' common rate, after checking the options."""
    if not recordings:
        raise IdentificationError("no recordings to identify")
    if holdout is not None and not 0 < holdout < 1:
        raise IdentificationError(f"holdout must be a fraction between 0 and 1, got {holdout}")
    if order is not None and not 0 <= order <= MAX_MODES:
        raise IdentificationError(f"order must be between 0 and {MAX_MODES} modes, got {order}")
    fs = float(recordings[0].rate_hz)
    if any(abs(r.rate_hz - fs) > 1e-6 * fs for r in recordings):
        raise IdentificationError("recordings have different sample rates: "
                                  + ", ".join(f"{r.path} {r.rate_hz:g} Hz" for r in recordings))
    return fs


def _records(recordings: Sequence, input: str, output: str, order: int | None) -> tuple[Records, list]:
    """Every segment long enough for the subspace step (:func:`min_samples`) as a record, and its span."""
    need = min_samples(order)
    records, spans = [], []
    for rec in recordings:
        for (a, b) in rec.segments:
            if b - a >= need:
                records.append((rec.signals[input][a:b], rec.signals[output][a:b]))
                spans.append((rec, a, b))
    if not records:
        longest = max((b - a for r in recordings for a, b in r.segments), default=0)
        raise IdentificationError(f"{recordings[0].path}: too few samples: no segment of {input}, {output} has "
                                  f"the {need} samples a model of {max(MIN_STATES, 2 * (order or 0) + 2)} states "
                                  f"needs; the longest has {longest}")
    return records, spans


def _prepare(recordings: Sequence, input: str, output: str, fs: float, order: int | None,
             holdout: float | None, integrators: int | None, progress: Progress | None) -> _Data:
    """Steps 1 and 4's split: the records, the FRF and its band, the integrators, the held-out part."""
    records, spans = _records(recordings, input, output, order)
    report(progress, 0.02, "frf")
    frf = estimate_frf([u for u, _ in records], [y for _, y in records], fs)
    T = max(len(u) for u, _ in records) / fs
    band = fit_band(frf, fs, T)
    if integrators is None:
        integrators = detect_integrators(frf, band, recordings[0].metadata)
    elif integrators not in (0, 1, 2):
        raise IdentificationError(f"integrators must be 0, 1 or 2, got {integrators}")
    report(progress, 0.1, "subspace")
    est, val, split = holdout_split(records, recordings[0].metadata, holdout, order)
    return _Data(fs, records, spans, frf, band, integrators, est, val, split, holdout)


def _estimate(data: _Data, order: int | None, progress: Progress | None, where: str
              ) -> tuple[ModalFit, SubspaceResult, _Choice, dict]:
    """Steps 2–4: candidates, the BIC-selected refinement, the choice, its held-out validation
    and the refit on all the data. Returns the delivered fit, the top subspace rung, the
    choice (its matrices those delivered) and the ``validation`` section."""
    fs, band, val = data.fs, data.band, data.val
    # ``side``: the second core, for what depends on nothing the main thread is doing
    with ThreadPoolExecutor(max_workers=1) as side:
        # the DFT lines (local polynomial noise estimates) of the estimation part and of all the
        # data depend on nothing else: computed on the second core while the subspace step runs
        est_lines = side.submit(line_data, data.est, fs, band)
        all_lines = side.submit(line_data, data.records, fs, band) if val is not None else None
        cands, sub = pole_candidates(data.est, fs, band[1], progress, where, data.integrators)
        cands = [c for c in cands if band[0] <= c[0] <= band[1]]
        report(progress, 0.5, "refine")
        lines = est_lines.result()
        fit, thinned_some = _select(lines, cands, data, order, progress)
        choice = _choose(fit, sub, data, order)
        checking = None
        if val is not None:
            checking = _start_validation(side, choice, data, progress)
            _refit_output_error(choice, fit, data, progress)
        validation = {}
        if val is None and data.holdout is not None:
            validation = {"skipped": f"no held-out validation: split {data.split}"}
        if choice.name == "refined" and (val is not None or thinned_some):
            fit = _refit_all(fit, lines if val is None else all_lines.result(), data, order, progress)
            choice.matrices = fit.state_space()
        if checking is not None:
            validation = checking.result()
    return fit, sub, choice, validation


def _select(lines: list, cands: list, data: _Data, order: int | None, progress: Progress | None
            ) -> tuple[ModalFit, bool]:
    """Step 3: the BIC-selected refinement on at most SELECT_LINES lines (every k-th,
    ``refine.thin_lines``), and whether lines were thinned out. The selected structure is
    refitted on every line of all the data after (:func:`_refit_all`): long records cost
    one fit, not dozens."""
    band = data.band
    thinned = thin_lines(lines, SELECT_LINES, SELECT_SPACING_HZ)
    thinned_some = sum(len(d.z) for d in thinned) < sum(len(d.z) for d in lines)
    # a model refitted on all the lines after is only a structure and a start here: left at
    # the selection's tolerance (one BIC unit), not polished to FTOL
    fit = refine_modal(thinned, 1 / data.fs, [f for f, _ in cands],
                       [z for _, z in cands], [band[1] / 2 * 2 * np.pi], n_modes=order, integrators=data.integrators,
                       polish=data.val is None and not thinned_some, progress=scaled(progress, 0.5, 0.8))
    if order is not None and len(fit.freq_hz) < order:
        raise IdentificationError(f"the data support only {len(fit.freq_hz)} modes in "
                                  f"{band[0]:.3g}–{band[1]:.3g} Hz, not the {order} asked for")
    if not (len(fit.freq_hz) or len(fit.real_rates) or fit.integrators):
        raise IdentificationError(no_dynamics(band))
    return fit, thinned_some


def no_dynamics(band: tuple[float, float]) -> str:
    """The error of a fit that kept no mode, real pole or integrator: nothing a modal model holds."""
    return (f"no mode, real pole or integrator found in {band[0]:.3g}–{band[1]:.3g} Hz: the output follows "
            f"the input as a static gain or a delay there, which a modal model does not describe")


def _choose(fit: ModalFit, sub: SubspaceResult, data: _Data, order: int | None) -> _Choice:
    """Step 4: whichever candidate fits the held-out data better (in-sample without a split)."""
    cands, intervals = _candidates(fit, sub, data.est, data.fs, order)
    judged = "in-sample" if data.val is None else f"held-out ({data.split})"
    if data.val is None:
        scores, criterion = _scores(cands, data.est, data.fs, data.band, data.frf)
    else:
        scores, criterion = _scores(cands, data.val, data.fs, data.band, None)
    name = min(scores, key=scores.get)
    return _Choice(name, cands[name], scores, criterion, judged, intervals.get(name))


def _start_validation(side: ThreadPoolExecutor, choice: _Choice, data: _Data, progress: Progress | None):
    """The held-out validation of the chosen model, on the second core while the delivered
    model is refitted on all the data."""
    report(progress, 0.8, "held-out validation")
    mf = modal_form(*choice.matrices, dt=1 / data.fs)   # well-scaled states: the filter's powers of A − KC stay exact
    return side.submit(_held_out_validation, mf, data.fs, data.est, data.val, data.split, choice.name)


def _refit_output_error(choice: _Choice, fit: ModalFit, data: _Data, progress: Progress | None) -> None:
    """An output-error model kept is refitted by output error on all the data, unless that
    puts a pole at its stability bound (then the estimation part's model is kept)."""
    if not choice.name.startswith("output-error"):
        return
    report(progress, 0.85, "output error: all data")
    oe = output_error_fit(*choice.matrices, centred(data.records), 1 / data.fs, intervals=True)
    if drifts(oe.matrices[0], data.integrators):
        fit.history.append("output-error refit on all the data put a pole at its stability bound: "
                           "the estimation part's model kept")
    else:
        choice.matrices, choice.intervals = oe.matrices, _oe_intervals(oe)


def _refit_all(fit: ModalFit, lines: list, data: _Data, order: int | None, progress: Progress | None) -> ModalFit:
    """The selected structure refitted on every line of all the data (module docstring, steps 3–4),
    then without the modes those lines do not resolve where the BIC on them says so
    (:func:`_drop_unresolved`; not with a forced ``order``, whose surplus is reported unresolved)."""
    report(progress, 0.85, "refine: all data")
    selection = fit.history
    fit = refine_modal(lines, 1 / data.fs, fit.freq_hz, fit.damping, fit.real_rates, select=False,
                       integrators=data.integrators, progress=scaled(progress, 0.85, 0.95))
    history = selection + [f"refitted on all the data: {fit.n_lines} lines"]
    if order is None:
        fit = _drop_unresolved(fit, lines, data, history)
    fit.history = history
    return fit


def _unresolved_in_band(fit: ModalFit, band: tuple[float, float]) -> list[int]:
    return [i for i, (f, z, cf, cz) in enumerate(zip(fit.freq_hz, fit.damping, fit.ci_freq, fit.ci_damping))
            if f <= band[1] and not mode_resolved(f, z, cf, cz, band[1])]


def _drop_unresolved(fit: ModalFit, lines: list, data: _Data, history: list[str]) -> ModalFit:
    """Remove, one at a time, the in-band mode that all the lines do not resolve whose removal
    lowers their BIC most, while one does.

    The selection adds a mode when the thinned lines resolve it and their BIC falls; on all the
    lines a third pole by a close pair can lose both: two poles where the data hold one mode,
    neither pinned (the 12.4/12.52 Hz pair of the many-mode structure). The BIC of all the
    lines, at the noise level σ₀ of the model they were refitted with, decides as the
    selection's did; a mode above the band (a skirt the band's top holds) is left as it is."""
    L = fit.n_lines
    sigma0 = fit.cost / max(2 * L - fit.n_params, 1)
    now = bic(fit.cost, sigma0, fit.n_params, L)
    while True:
        best = None   # (BIC, frequency removed, fit)
        for i in _unresolved_in_band(fit, data.band):
            keep = np.arange(len(fit.freq_hz)) != i
            trial = refine_modal(lines, 1 / data.fs, fit.freq_hz[keep], fit.damping[keep], fit.real_rates,
                                 select=False, integrators=data.integrators)
            b = bic(trial.cost, sigma0, trial.n_params, L)
            if b < now and (best is None or b < best[0]):
                best = (b, fit.freq_hz[i], trial)
        if best is None:
            return fit
        now, removed, fit = best
        history.append(f"removed mode at {removed:.3f} Hz, not resolved by all the lines: BIC {now:.1f}")


def _document(recordings: Sequence, input: str, output: str, data: _Data, mf: ModalForm, fit: ModalFit,
              sub: SubspaceResult, choice: _Choice, validation: dict) -> ModelDocument:
    """Step 5: the model document of the modal form, its continuous equivalent and provenance."""
    fs = data.fs
    Ac, Bc, Cc, Dc = d2c(mf.A, mf.B, mf.C, mf.D, 1 / fs)
    if choice.name == "refined":
        _attach_ci(mf.modes, data.band, fit.freq_hz, fit.ci_freq, fit.ci_damping)
    elif choice.intervals is not None:
        _attach_ci(mf.modes, data.band, *choice.intervals)
    meta = recordings[0].metadata or {}
    doc = ModelDocument(
        kind="identified", inputs=[Channel(input, meta.get(f"unit:{input}"))],
        outputs=[Channel(output, meta.get(f"unit:{output}"), data.integrators)], sample_time_s=1 / fs,
        discrete=StateSpaceMatrices(mf.A, mf.B, mf.C, mf.D), continuous=StateSpaceMatrices(Ac, Bc, Cc, Dc),
        modes=mf.modes, antenna=meta.get("antenna"), axis=meta.get("axis"),
        validation=validation,
        provenance=_provenance(recordings, data, fit, choice, sub),
    )
    doc.zeros = anti_resonances(doc.discrete, 1 / fs, data.band[1])
    doc.provenance["fit_percent_frf"] = _fit_percent(doc.frequency_response(data.frf.f), data.frf, data.band)
    doc.provenance["integrators"] = data.integrators   # z = 1 poles: given, or detect_integrators' count
    return doc


def holdout_split(records: Records, metadata: dict, holdout: float | None, order: int | None = None
                  ) -> tuple[Records, Records | None, str]:
    """The estimation and held-out parts of the records (step 4).

    Parameters
    ----------
    records : list of (u, y)
        All the records.
    metadata : dict
        The log's ``antid.test`` metadata (a chirp test is split in interleaved blocks:
        :func:`antid.records.auto_split_mode`).
    holdout : float or None
        Fraction held out; None for no split.
    order : int, optional
        Forced modes (the estimation records must be :func:`min_samples` long).

    Returns
    -------
    est : list of (u, y)
        The estimation part (all the records without a split).
    val : list of (u, y) or None
        The held-out part, None without a split.
    split : str
        The split, or why there is none.
    """
    if holdout is None:
        return records, None, "none asked for"
    try:
        est, val, desc = split_records(records, 1 - holdout, auto_split_mode(metadata))
    except AntidError as exc:
        return records, None, f"none: {exc}"
    need = min_samples(order)
    est = [p for p in est if len(p[0]) >= need]
    if not est:
        return records, None, f"none: the estimation part ({desc}) has no record of {need} samples"
    return est, val, desc


def centred(records: Records) -> Records:
    """(u − mean u, y − mean y) per record, per channel: the output-error model has no offsets
    (an integrator's initial state takes up y's).

    Parameters
    ----------
    records : list of (u, y)
        1-D or samples × channels.

    Returns
    -------
    list of (u, y)
    """
    return [(u - np.mean(u, axis=0), y - np.mean(y, axis=0)) for u, y in records]


def _candidates(fit: ModalFit, sub: SubspaceResult, est, fs: float, order: int | None) -> tuple[dict, dict]:
    """Models (A, B, C, D at 1/fs) to choose from: the refined one; the subspace one (not with
    a forced order: it has its own; not with a pole on the negative real axis: no continuous
    form); on short records (≤ OE_MAX_SAMPLES) each of these polished by ``refine.output_error_fit``
    (the minimum of the simulation error, where few DFT lines and few Welch averages leave the
    frequency-domain fit and its judge noisy), kept if it has a continuous form and no pole
    but the integrators at its stability bound. Also the output-error models' (f, ci_f, ci_ζ)."""
    cands, intervals = {"refined": fit.state_space()}, {}
    if order is None:
        try:
            cands["subspace"] = c2d(*d2c(*sub.matrices, sub.dt), 1 / fs)
        except IdentificationError:
            pass
    if sum(len(u) for u, _ in est) <= OE_MAX_SAMPLES:
        data = centred(est)
        for name, m in list(cands.items()):
            oe = output_error_fit(*m, data, 1 / fs, intervals=True)
            if drifts(oe.matrices[0], fit.integrators):
                continue
            try:
                d2c(*oe.matrices, 1 / fs)
            except IdentificationError:
                continue
            cands[f"output-error (from {name})"] = oe.matrices
            intervals[f"output-error (from {name})"] = _oe_intervals(oe)
    return cands, intervals


def _oe_intervals(oe: OutputErrorFit) -> tuple | None:
    """(f, ci_f, ci_ζ) of an output-error fit, None when it has none (it stopped short of its optimum)."""
    return (oe.freq_hz, oe.ci_freq, oe.ci_damping) if len(oe.ci_freq) else None


def drifts(A: np.ndarray, integrators: int) -> bool:
    """Whether an output-error fit pushed a pole beyond the integrators to its stability bound.

    ``refine.output_error`` keeps |z| < 1; a pole at that bound models drift (wind, an
    offset's walk, e.g. a slow pair at ζ = 0), not the axis.

    Parameters
    ----------
    A : numpy.ndarray
        The fitted model's state matrix.
    integrators : int
        Poles at z = 1 the model is meant to have.

    Returns
    -------
    bool
    """
    return int(np.sum(np.abs(np.linalg.eigvals(A)) > OE_POLE_BOUND)) > integrators


def _scores(cands: dict, judge_records, fs: float, band: tuple[float, float], frf: FRF | None
            ) -> tuple[dict, str]:
    """Error of each candidate on ``judge_records`` (lower is better) and the criterion's name.

    With output-error candidates: 100 − the simulation fit (``validate.simulate_compare``,
    initial state and offsets fitted, ``validate.nrmse_fit``), the criterion output error
    minimises, on records too short for a trustworthy FRF. Else the coherence-weighted
    log-error of the candidates' FRFs against the H1 FRF of ``judge_records`` (``frf``, their
    FRF, when given)."""
    if any(k.startswith("output-error") for k in cands):
        ys = [y for _, y in judge_records]
        out = {}
        for name, m in cands.items():
            ss = StateSpaceMatrices(*m)
            out[name] = 100 - nrmse_fit(ys, [simulate_compare(ss, u, y)[0] for u, y in judge_records])
        return out, "100 - simulation fit % of"
    judge = frf or estimate_frf([u for u, _ in judge_records], [y for _, y in judge_records], fs)
    return {name: _frf_error(StateSpaceMatrices(*m).frequency_response(judge.f, 1 / fs), judge, band)
            for name, m in cands.items()}, "coherence-weighted log-error on"


def _held_out_validation(mf: ModalForm, fs: float, est, val, split: str, chosen: str) -> dict:
    """``antid.validation.verdict`` figures of the model estimated on ``est`` (its modal form, so
    that its modes get bands of their own), on the held-out ``val``."""
    split_doc = ModelDocument(kind="identified", inputs=channels(None), outputs=channels(None), sample_time_s=1 / fs,
                              discrete=StateSpaceMatrices(*mf.matrices), modes=mf.modes)
    try:
        section = validate_arrays(split_doc, est, val, fs, split=split).to_dict()
    except AntidError as exc:
        return {"split": split, "skipped": f"held-out validation failed: {exc}"}
    section["model"] = (f"the {chosen} model estimated on the estimation part only; "
                        + ("the delivered model is its structure refitted on all the data"
                           if chosen == "refined" else
                           "the delivered model is it, output-error refitted on all the data"
                           if chosen.startswith("output-error") else "delivered as is"))
    section["modes_source"] = "not compared: the model's modes are the identification's own"
    return section


def _attach_ci(modes, band: tuple[float, float], freq_hz: np.ndarray, ci_freq: np.ndarray,
               ci_damping: np.ndarray) -> None:
    """Each flexible mode the intervals of the fitted pair nearest in frequency, and whether the
    data pin it (``refine.mode_resolved``)."""
    if not len(freq_hz):
        return
    for m in modes:
        if m.kind != "flexible":
            continue
        k = int(np.argmin(np.abs(freq_hz - m.frequency_hz)))
        m.ci95 = {"frequency_hz": ci_freq[k].tolist(), "damping": ci_damping[k].tolist()}
        m.resolved = mode_resolved(m.frequency_hz, m.damping, ci_freq[k], ci_damping[k], band[1])


def attach_drive_fit(doc: ModelDocument, frfs: Sequence[FRF], cfg: AntennaConfig) -> None:
    """``doc.drive``: the drive parameters of ``cfg`` fitted to the rate command's FRF to each of
    the document's outputs (``drivefit.fit_drive``), with a warning in the provenance when the
    log is of another axis than ``cfg``'s. Each output is the loop output its name ends in
    (``drivefit.drive_outputs``)."""
    # the drive model is python-control's (and with it matplotlib's): paid for only by a drive fit
    from antid.identification.drivefit import drive_outputs, fit_drive

    outputs = drive_outputs([c.selector for c in doc.outputs])
    doc.drive = fit_drive(list(frfs), cfg, outputs=outputs).params
    if doc.axis and cfg.axis and doc.axis != cfg.axis:
        # fitted all the same (the user may mean it), but not silently: another axis's drive and
        # structure can bend to a log they do not describe
        doc.provenance["drive_warning"] = (f"the log is of the {doc.axis} axis, the drive model "
                                           f"({cfg.name}) of the {cfg.axis} axis")


@lru_cache(maxsize=64)
def _sha256_of(path: str, version: tuple) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for blk in iter(lambda: fh.read(1 << 20), b""):
            h.update(blk)
    return h.hexdigest()


def _sha256(path: str) -> str | None:
    """The file's SHA-256 (None if it cannot be read); hashed once per version of the file (the
    duplicate check of ``identify_logs`` and the provenance both ask)."""
    try:
        st = os.stat(path)
        # a file replaced in place under a kept mtime (cp -p) changes its ctime or inode
        return _sha256_of(os.path.realpath(path), (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns))
    except OSError:
        return None


def _provenance(recordings: Sequence, data: _Data, fit: ModalFit, choice: _Choice, sub: SubspaceResult) -> dict:
    fs, band, frf = data.fs, data.band, data.frf
    shas = [_sha256(r.path) for r in recordings]
    ranges = [[int(rec.t0_ns + a * 1e9 / fs), int(rec.t0_ns + b * 1e9 / fs)] for rec, a, b in data.spans]
    return {
        "log_sha256": shas[0] if len(shas) == 1 else shas,
        "logs": [str(r.path) for r in recordings],
        "time_range_ns": [min(a for a, _ in ranges), max(b for _, b in ranges)],
        "segments_ns": ranges,
        "method": (f"H1 FRF (Welch, {frf.n_averages} averages); PO-MOESP on u->dy with the integrator "
                   f"augmented exactly, decimated x{sub.decimation} (+coarser rungs), stabilisation diagram; "
                   f"frequency-domain ML (variable projection, full-record DFT, per-segment transient) on "
                   f"{fit.n_lines} lines {band[0]:.3g}-{band[1]:.3g} Hz; modes chosen by BIC; "
                   f"kept the {choice.name} model ({choice.criterion} the {choice.judged} "
                   f"{'H1 FRF' if choice.criterion.startswith('coherence') else 'data'}: "
                   + ", ".join(f"{k} {v:.4f}" for k, v in choice.scores.items()) + "); "
                   + ("ci95 from the NLS Jacobian covariance s^2 (J'J)^-1" if choice.name == "refined"
                      else "ci95 from the output-error Jacobian with the local-polynomial noise spectrum"
                      if choice.intervals is not None else "no ci95")),
        "band_hz": list(band),
        "selection": fit.history,
        "software": f"antid {__version__}",
    }


def identify_logs(paths: Sequence[str | Path], input: str | None = None, output: str | None = None,
                  order: int | None = None, drive: AntennaConfig | None = None, progress: Progress | None = None,
                  holdout: float | None = 0.3, integrators: int | None = None) -> Identification:
    """Read field logs (``fieldlogs.read_signals``) and :func:`identify` them as one experiment.

    Parameters
    ----------
    paths : sequence of path-like
        Logs of one axis; the same log twice is refused (its data would count twice).
    input, output : str, optional
        Selectors; default to each log's own ``antid.test`` metadata (a ROS 2 log and a native
        one of the same axis name the encoder differently). The model is named by the first
        log's selectors.
    order, drive, holdout, integrators
        As :func:`identify`.
    progress : callable, optional
        ``progress(fraction, stage)``: the first 30 % reading.

    Returns
    -------
    Identification

    Raises
    ------
    FieldLogError, IdentificationError
        With one-line messages naming the file.

    Examples
    --------
    Two minutes of a simulated dsn34 test give back the analytical model's modes
    (1.49, 2.44, 2.67, 2.93, 3.20 and 4.05 Hz besides the rigid body):

    >>> import pathlib, tempfile
    >>> from antid import identify_logs, load_antenna, simulate_test, write_test
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "dsn34.mcap"
    >>> write_test(simulate_test(load_antenna("dsn34"), duration_s=120.0, seed=1), path)
    >>> found = identify_logs([path])                           # selectors from the log's metadata
    >>> found.model.input_selector, found.model.output_selector
    ('/az/rate_cmd', '/az/encoder')
    >>> [round(m.frequency_hz, 2) for m in found.model.modes]
    [0.0, 1.49, 2.44, 2.68, 2.93, 3.2, 4.05]
    >>> found.model.validation["consistent"]                   # on the held-out last 30 %
    True
    """
    if not paths:
        raise IdentificationError("no logs given")
    check_distinct(paths)
    sels = [_selectors(p, input, output) for p in paths]
    recs = _read_logs(paths, sels, progress)
    sel_in, sel_out = sels[0]
    return identify(recs, sel_in, sel_out, order=order, drive=drive, holdout=holdout,
                    progress=scaled(progress, 0.3, 1.0), integrators=integrators)


def check_distinct(paths: Sequence[str | Path]) -> None:
    """Refuse the same log (by SHA-256) given twice."""
    seen: dict[str, str] = {}
    for p in paths:
        sha = _sha256(str(p))
        if sha in seen:
            raise IdentificationError(f"{p}: the same log as {seen[sha]} (SHA-256 {sha[:12]}…): merging it would "
                                      f"count its data twice")
        if sha is not None:
            seen[sha] = str(p)


def _selectors(path: str | Path, input: str | None, output: str | None) -> tuple[str, str]:
    """Canonical (input, output) selectors of one log: given, else its ``antid.test`` metadata's."""
    meta = {} if input is not None and output is not None else read_metadata(str(path))
    i, o = input or meta.get("input"), output or meta.get("output")
    if not i or not o:
        raise IdentificationError(f"{path}: no input/output selectors given and the log has no antid.test "
                                  f"metadata naming them (use --input/--output)")
    try:
        ins, outs = parse_selectors(i, o, where=f"{path}: ")
    except FieldLogError as exc:
        raise IdentificationError(str(exc)) from None
    if len(ins) > 1 or len(outs) > 1:       # antid.identification.multichannel.identify_logs takes those
        raise IdentificationError(f"{path}: several inputs/outputs ({', '.join(ins)} -> {', '.join(outs)}): "
                                  f"the single-channel pipeline takes one of each")
    return ins[0], outs[0]


def _read_logs(paths: Sequence[str | Path], sels: list[tuple[str, str]], progress: Progress | None) -> list:
    """The recordings of the logs, their signals under the first log's selectors; logs whose
    units differ (``unit:`` metadata) are refused."""
    sel_in, sel_out = sels[0]
    recs, units = [], []
    for k, (p, (si, so)) in enumerate(zip(paths, sels)):
        name = Path(p).name
        part = scaled(progress, 0.3 * k / len(paths), 0.3 * (k + 1) / len(paths))
        rec = read_signals(str(p), [si, so], progress=None if part is None else
                           (lambda f, m, part=part, name=name: part(f, f"{m} {name}")))
        meta = rec.metadata or {}
        units.append((meta.get(f"unit:{si}"), meta.get(f"unit:{so}")))
        for which, first, this in zip(("input", "output"), units[0], units[-1]):
            if first and this and first != this:
                raise IdentificationError(f"{p}: its {which} is in {this}, {paths[0]}'s in {first}: "
                                          f"convert one before merging them")
        if (si, so) != (sel_in, sel_out):       # the same signals under the first log's names
            rec = dataclasses.replace(rec, signals={sel_in: rec.signals[si], sel_out: rec.signals[so]})
        recs.append(rec)
    return recs
