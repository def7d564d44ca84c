"""The identification pipeline: recordings -> ``antid.model/1`` document (kind "identified").

1. FRF (``antid.frf``, H1 Welch over all segments of all logs): the excited band, the
   significantly coherent band, the output-noise PSD used as the first weighting.
2. Poles (``antid.subspace``): PO-MOESP on u → Δy, the integrator put back exactly, at a
   ladder of decimated rates fs_d ≈ 5 f_top with f_top = f_hi, f_hi/2.5, f_hi/6.25, so that
   every mode is seen at 4–10× oversampling by at least one rung; the stable modes of the
   stabilisation diagrams are pooled (duplicates within 2 % merged; the 2.88/2.99 Hz pair is 3.8 % apart).
3. Refinement (``antid.refine``): frequency-domain ML on the full-record DFT lines of each
   segment (integrator exact, transient terms per segment), modes pruned and added by BIC on
   at most SELECT_LINES lines (a prefix of each record, ~10 min at 20 Hz band), then the
   chosen model refitted on all lines; 95 % CIs from the Jacobian covariance.
4. The subspace model and the refined one are compared on the H1 FRF (coherence-weighted
   log-magnitude and phase error, in-sample: held-out validation is ``antid.validate``'s);
   the better one is kept (the refined one, in practice).
5. Modal form (``antid.modalform``), continuous model by the exact ZOH inverse (logm).
``order`` forces the number of modes (oscillatory pairs) of the refined model.
"""
from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from scipy.ndimage import median_filter
from threadpoolctl import threadpool_limits

from . import __version__
from .errors import IdentificationError
from .frf import FRF, estimate_frf
from .modalform import c2d, d2c, modal_form
from .modeldoc import ModelDocument, StateSpaceMatrices
from .refine import ModalFit, line_data, refine_modal
from .subspace import SubspaceResult, n4sid

Progress = Callable[[float, str], None] | None
MIN_SAMPLES = 2000
F_FLOOR = 0.05      # Hz, lowest line used (the rigid-body integrator dominates below)
SELECT_LINES = 12000  # frequency lines used for model-order selection


def _say(progress: Progress, frac: float, msg: str) -> None:
    if progress:
        progress(frac, msg)


def _part(progress: Progress, lo: float, hi: float) -> Progress:
    """A progress callback mapping 0..1 onto lo..hi of ``progress``."""
    return None if progress is None else (lambda f, m: progress(lo + (hi - lo) * f, m))


def _fit_band(frf: FRF, fs: float, T: float) -> tuple[float, float]:
    """Lines used: the excited band, above max(F_FLOOR, 3/T), up to the last line whose coherence
    (smoothed over 9 lines) is significant: above 1 − 0.05^{1/(n_avg−1)}, the 95 % point of γ̂²
    for uncorrelated signals (Bendat & Piersol 9.71). The ML fit weights by the noise, so it
    needs coherence to be real, not high: it finds the modes at γ² ≈ 0.05 too."""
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


def _pole_candidates(pieces, fs: float, f_hi: float, progress: Progress, where: str
                     ) -> tuple[list, SubspaceResult]:
    """Stable modes pooled over the decimation ladder; the top rung's result (for its diagram)."""
    cands: list[tuple[float, float]] = []
    top = None
    f_top = f_hi
    rungs = 0
    while f_top * 5 <= fs and rungs < 3:
        try:
            r = n4sid(pieces, fs, f_top=f_top, n_max=30, block_rows=40)
        except (IdentificationError, np.linalg.LinAlgError):
            break                # too few samples at this rate, or a degenerate rung: refine decides
        top = top or r
        for f, z in r.stabilisation.stable_modes():
            if f <= 0.8 * f_top and not any(abs(f - g) <= 0.02 * f for g, _ in cands):
                cands.append((f, z))
        rungs += 1
        f_top /= 2.5
        _say(progress, 0.15 + 0.1 * rungs, f"subspace: decimated rung {rungs}")
    if top is None:
        n = max(len(u) for u, _ in pieces)
        raise IdentificationError(f"{where}: too few samples: the longest segment has {n} ({n / fs:.1f} s), "
                                  f"too short for modes up to {f_hi:.3g} Hz")
    return sorted(cands), top


def _frf_error(H_model: np.ndarray, frf: FRF, band: tuple[float, float]) -> float:
    """Coherence-weighted mean |log(H_model / H)| (natural-log units: magnitude and phase)."""
    m = (frf.f >= band[0]) & (frf.f <= band[1])
    e = np.abs(np.log(H_model[m] / frf.H[m]))
    w = frf.coherence[m]
    return float(np.sum(w * e) / np.sum(w))


def _fit_percent(H_model: np.ndarray, frf: FRF, band: tuple[float, float]) -> float:
    m = (frf.f >= band[0]) & (frf.f <= band[1])
    return float(100 * (1 - np.linalg.norm(H_model[m] - frf.H[m]) / np.linalg.norm(frf.H[m] - frf.H[m].mean())))


def identify(recordings: Sequence, input: str, output: str, *, order: int | None = None,
             drive=None, progress: Progress = None, diagnostics: dict | None = None) -> ModelDocument:
    """Identify the input → output model of one axis from one or more recordings.

    Parameters
    ----------
    recordings : ``fieldlogs.Recording`` objects of the same axis (same rate)
    input, output : selectors (keys of ``Recording.signals``, canonical text)
    order : number of oscillatory modes to force; None chooses by BIC
    drive : an ``AntennaConfig``: also fit the drive parameters (``antid.drivefit``)
    progress : called with (fraction, stage)
    diagnostics : if a dict, receives "frf" (FRF), "stabilisation" (StabilisationDiagram) and
        "fit" (refine.ModalFit) for plots and reports

    Returns
    -------
    ModelDocument of kind "identified"; ``validation`` is left empty for ``antid.validate``
    (the hook: ``antid.validate`` fills ``doc.validation`` from a held-out log or segments).
    """
    # many small dense solves: BLAS threads only contend (measured 40x slower on a loaded 2-core box)
    with threadpool_limits(limits=1, user_api="blas"):
        return _identify(recordings, input, output, order, drive, progress, diagnostics)


def _identify(recordings, input, output, order, drive, progress, diagnostics) -> ModelDocument:
    if not recordings:
        raise IdentificationError("no recordings to identify")
    if order is not None and order < 0:
        raise IdentificationError(f"order must be >= 0, got {order}")
    fs = float(recordings[0].rate_hz)
    if any(abs(r.rate_hz - fs) > 1e-6 * fs for r in recordings):
        raise IdentificationError("recordings have different sample rates: "
                                  + ", ".join(f"{r.path} {r.rate_hz:g} Hz" for r in recordings))
    pieces, spans = [], []
    for rec in recordings:
        for (a, b) in rec.segments:
            if b - a >= MIN_SAMPLES:
                pieces.append((rec.signals[input][a:b], rec.signals[output][a:b]))
                spans.append((rec, a, b))
    if not pieces:
        longest = max((b - a for r in recordings for a, b in r.segments), default=0)
        raise IdentificationError(f"{recordings[0].path}: too few samples: no segment of {input}, {output} has "
                                  f"{MIN_SAMPLES} samples; the longest has {longest}")
    _say(progress, 0.02, "frf")
    frf = estimate_frf([u for u, _ in pieces], [y for _, y in pieces], fs)
    T = max(len(u) for u, _ in pieces) / fs
    band = _fit_band(frf, fs, T)
    _say(progress, 0.1, "subspace")
    cands, sub = _pole_candidates(pieces, fs, band[1], progress, recordings[0].path)
    cands = [c for c in cands if band[0] <= c[0] <= band[1]]
    _say(progress, 0.5, "refine")
    svv = median_filter(np.maximum(frf.noise_var, 1e-300), size=5, mode="nearest")  # no single-line spikes
    noise = lambda f: np.interp(f, frf.f, svv)  # noqa: E731
    # model selection on at most SELECT_LINES lines (a prefix of each record), then the
    # selected model refitted on every line: long records cost one fit, not dozens
    n_sel = int(SELECT_LINES / (band[1] - band[0]) * fs / len(pieces))
    sel = [(u[:n_sel], y[:n_sel]) for u, y in pieces]
    fit = refine_modal(line_data(sel, fs, band, noise), 1 / fs, [f for f, _ in cands], [z for _, z in cands],
                       [band[1] / 2 * 2 * np.pi], n_modes=order, progress=_part(progress, 0.5, 0.8))
    if any(len(u) > n_sel for u, _ in pieces):
        _say(progress, 0.8, "refine: all lines")
        fit = refine_modal(line_data(pieces, fs, band, noise), 1 / fs, fit.freq_hz, fit.damping, fit.real_rates,
                           select=False, progress=_part(progress, 0.8, 0.95))
    if order is not None and len(fit.freq_hz) < order:
        raise IdentificationError(f"the data support only {len(fit.freq_hz)} modes in {band[0]:.3g}–{band[1]:.3g} Hz, "
                                  f"not the {order} asked for")
    A, B, C, D = fit.state_space()
    H_ref = fit.response(frf.f)
    H_sub = _subspace_response(sub, frf.f)
    err_ref, err_sub = _frf_error(H_ref, frf, band), _frf_error(H_sub, frf, band)
    chosen = "refined"
    if err_sub < err_ref:  # keep whichever fits better (see module docstring)
        chosen = "subspace"
        A, B, C, D = c2d(*d2c(sub.A, sub.B, sub.C, sub.D, sub.dt), 1 / fs)
    _say(progress, 0.95, "modal form")
    mf = modal_form(A, B, C, D, dt=1 / fs)
    Ac, Bc, Cc, Dc = d2c(mf.A, mf.B, mf.C, mf.D, 1 / fs)
    if chosen == "refined":
        _attach_ci(mf.modes, fit)
    rec0 = recordings[0]
    meta = rec0.metadata or {}
    doc = ModelDocument(
        kind="identified", input_selector=input, output_selector=output, sample_time_s=1 / fs,
        discrete=StateSpaceMatrices(mf.A, mf.B, mf.C, mf.D), continuous=StateSpaceMatrices(Ac, Bc, Cc, Dc),
        modes=mf.modes, antenna=meta.get("antenna"), axis=meta.get("axis"),
        input_unit=meta.get(f"unit:{input}"), output_unit=meta.get(f"unit:{output}"),
        provenance=_provenance(recordings, spans, fs, band, fit, chosen, err_ref, err_sub, sub, frf),
    )
    doc.provenance["fit_percent_frf"] = _fit_percent(doc.frequency_response(frf.f), frf, band)
    if diagnostics is not None:
        diagnostics.update(frf=frf, stabilisation=sub.stabilisation, fit=fit)
    if drive is not None:
        _fit_drive(doc, frf, drive)
    _say(progress, 1.0, "done")
    return doc


def _subspace_response(sub: SubspaceResult, f: np.ndarray) -> np.ndarray:
    return StateSpaceMatrices(sub.A, sub.B, sub.C, sub.D).frequency_response(f, sub.dt)


def _attach_ci(modes, fit: ModalFit) -> None:
    for m in modes:
        if m.kind != "flexible":
            continue
        k = int(np.argmin(np.abs(fit.freq_hz - m.frequency_hz)))
        m.ci95 = {"frequency_hz": fit.ci_freq[k].tolist(), "damping": fit.ci_damping[k].tolist()}


def _fit_drive(doc: ModelDocument, frf: FRF, cfg) -> None:
    try:
        from .drivefit import fit_drive
    except ModuleNotFoundError as exc:
        if exc.name != f"{__package__}.drivefit":
            raise
        raise IdentificationError("drive-parameter fitting (antid.drivefit) is not available in this build") from None
    doc.drive = fit_drive(frf, cfg).params


def _sha256(path: str) -> str | None:
    try:
        h = hashlib.sha256()
        with open(path, "rb") as fh:
            for blk in iter(lambda: fh.read(1 << 20), b""):
                h.update(blk)
        return h.hexdigest()
    except OSError:
        return None


def _provenance(recordings, spans, fs, band, fit: ModalFit, chosen, err_ref, err_sub, sub, frf) -> dict:
    shas = [_sha256(r.path) for r in recordings]
    ranges = [[int(rec.t0_ns + a * 1e9 / fs), int(rec.t0_ns + b * 1e9 / fs)] for rec, a, b in spans]
    return {
        "log_sha256": shas[0] if len(shas) == 1 else shas,
        "logs": [str(r.path) for r in recordings],
        "time_range_ns": [min(a for a, _ in ranges), max(b for _, b in ranges)],
        "segments_ns": ranges,
        "method": (f"H1 FRF (Welch, {frf.n_averages} averages); PO-MOESP on u->dy with the integrator "
                   f"augmented exactly, decimated x{sub.decimation} (+coarser rungs), stabilisation diagram; "
                   f"frequency-domain ML (variable projection, full-record DFT, per-segment transient) on "
                   f"{fit.n_lines} lines {band[0]:.3g}-{band[1]:.3g} Hz; modes chosen by BIC; "
                   f"kept the {chosen} model (coherence-weighted log-error on the in-sample H1 FRF: refined "
                   f"{err_ref:.4f}, subspace {err_sub:.4f}); "
                   f"ci95 from the NLS Jacobian covariance s^2 (J'J)^-1"),
        "band_hz": list(band),
        "selection": fit.history,
        "software": f"antid {__version__}",
    }


def identify_logs(paths: Sequence[str | Path], input: str | None = None, output: str | None = None,
                  order: int | None = None, drive=None, progress: Progress = None,
                  diagnostics: dict | None = None) -> ModelDocument:
    """Read the logs (``fieldlogs.read_signals``) and identify; selectors default to the first log's
    ``antid.test`` metadata. Raises FieldLogError / IdentificationError with one-line messages."""
    from fieldlogs import parse_selector, read_metadata, read_signals

    if not paths:
        raise IdentificationError("no logs given")
    if input is None or output is None:
        meta = read_metadata(str(paths[0]))
        input = input or meta.get("input")
        output = output or meta.get("output")
        if not input or not output:
            raise IdentificationError(f"{paths[0]}: no input/output selectors given and the log has no antid.test "
                                      f"metadata naming them (use --input/--output)")
    sel_in, sel_out = str(parse_selector(input)), str(parse_selector(output))
    recs = []
    for k, p in enumerate(paths):
        sub = None if progress is None else (lambda f, m, k=k: progress(0.3 * (k + f) / len(paths), f"read {m}"))
        recs.append(read_signals(str(p), [sel_in, sel_out], progress=sub))
    inner = None if progress is None else (lambda f, m: progress(0.3 + 0.7 * f, m))
    return identify(recs, sel_in, sel_out, order=order, drive=drive, progress=inner, diagnostics=diagnostics)
