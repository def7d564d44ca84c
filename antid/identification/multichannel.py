"""Identification with m inputs and p outputs: recordings -> an m × p ``antid.model/2`` document.

The steps of ``antid.identification.pipeline`` over every element at once:

1. records: each gap-free segment of each log, U (N × m) and Y (N × p); an input a log does
   not record is zero there (a one-axis test of a two-axis model), an input no log excites
   is an error;
2. the H1 FRF matrix H = S_yu S_uu⁻¹ over every record's Welch windows
   (:func:`antid.validation.frfmatrix.estimate_frf_matrix`:
   inputs excited together are separated, logs exciting one input each are merged), the
   fitted band (the union of each input's ``fit_band``) and the integrators of each output
   (``detect_integrators`` on its best-coherent element, or the ``integrators:<selector>``
   metadata entry);
3. pole candidates: a ladder of multichannel subspace rungs (``antid.identification.mimosubspace``);
4. the frequency-domain ML refinement with common poles (``antid.identification.mimofit``),
   BIC-selected on the estimation part's lines (every k-th line), refitted on every line of
   all the data;
5. the state space with rank-one modes, its continuous equivalent, the modes with 95 %
   intervals, shapes and participations (``mimofit.MimoFit.mode_parts``), the anti-resonances
   of each element, and the held-out validation of the model estimated on the estimation part.

Each log is split on its own (its tail, or interleaved blocks for a chirp), so that two
one-axis tests both train and validate.
"""
from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from antid import __version__
from antid.errors import AntidError, IdentificationError
from antid.identification import pipeline
from antid.identification.frf import FRF, estimate_frf, lpm_noise_var
from antid.identification.mimofit import MimoFit, MimoLines, refine_mimo
from antid.identification.mimosubspace import diagram
from antid.identification.pipeline import (
    OE_MAX_SAMPLES,
    SELECT_LINES,
    SELECT_SPACING_HZ,
    centred,
    detect_integrators,
    drifts,
    fit_band,
    min_samples,
    no_dynamics,
    pole_distance,
)
from antid.identification.refine import mode_resolved, output_error, thin_lines
from antid.identification.subspace import decimation_factor
from antid.lti import StateSpaceMatrices, d2c
from antid.modeldoc import Channel, Mode, ModelDocument, anti_resonances, shaped_modes
from antid.records import auto_split_mode, by_length, split_records
from antid.threads import one_blas_thread
from antid.validation.frfmatrix import FRFMatrix, estimate_frf_matrix
from antid.validation.verdict import MeasuredModes, comparable, nrmse_fit, simulate_compare, validate_arrays
from fieldlogs import FieldLogError, parse_selectors, read_metadata, read_signals
from fieldlogs.progress import Progress, report, scaled

if TYPE_CHECKING:
    from antid.analytical.antennas import AntennaConfig

MERGE_DISTANCE = 0.02     # candidates closer than this (relative s-plane distance) are one
REFIT_MAX_LINES = 40_000  # lines of the all-data refit, at most (every k-th: 1 kHz x 1 h holds 10⁵ in 0.05-29 Hz)
OE_SISO_PARAMS = 60       # _choose: parameters of a single-channel output-error polish (12 states, one record)


@dataclass
class MultiIdentification:
    """What :func:`identify_multichannel` found.

    Attributes
    ----------
    model : ModelDocument
        The m × p identified model.
    frf : antid.validation.frfmatrix.FRFMatrix
        The H1 FRF matrix of all the data.
    stabilisation : list
        The finest subspace rung's stabilisation diagram of each input → output pair used.
    fit : MimoFit
        The refinement (intervals, history).

    Examples
    --------
    See :func:`identify` (two outputs of one mode).

    >>> from antid import MultiIdentification
    >>> sorted(MultiIdentification.__dataclass_fields__)
    ['fit', 'frf', 'model', 'stabilisation']
    """

    model: ModelDocument
    frf: FRFMatrix
    stabilisation: list
    fit: MimoFit


def _signal(rec, sel: str, role: str, n: int) -> np.ndarray | None:
    x = rec.signals.get(sel)
    if x is None:
        if role == "output":
            raise IdentificationError(f"{rec.path}: output {sel} is not in the log")
        return None
    return np.asarray(x, float)


def _records(recordings: Sequence, inputs: list[str], outputs: list[str], need: int):
    """Per recording: its records (U, Y) and which inputs it excites."""
    out = []
    for rec in recordings:
        n = len(next(iter(rec.signals.values())))
        us = [_signal(rec, s, "input", n) for s in inputs]
        ys = [_signal(rec, s, "output", n) for s in outputs]
        if all(u is None for u in us):
            raise IdentificationError(f"{rec.path}: none of the inputs {', '.join(inputs)} is in the log")
        U = np.column_stack([np.zeros(n) if u is None else u for u in us])
        Y = np.column_stack(ys)
        recs = [(U[a:b], Y[a:b]) for a, b in rec.segments if b - a >= need]
        excited = [u is not None and np.ptp(u) > 0 for u in us]
        out.append((rec, recs, excited))
    return out


def _check_inputs(per_log, inputs: list[str]) -> None:
    for i, name in enumerate(inputs):
        if not any(exc[i] for _, recs, exc in per_log if recs):
            raise IdentificationError(f"input {name} is not excited in any log (constant or absent): "
                                      f"no column of the model can come from it")


def _element_frf(records, fs: float, i: int, o: int) -> FRF:
    return estimate_frf([u[:, i] for u, _ in records], [y[:, o] for _, y in records], fs)


def _band_and_integrators(per_log, fs: float, outputs: list[str], metadata: dict,
                          integrators: Sequence[int] | None) -> tuple[tuple[float, float], list[int]]:
    """The band (the union of each input's fitted band, ``pipeline.fit_band``) and each output's
    integrators (``detect_integrators`` on its most coherent element)."""
    m = len(per_log[0][2])
    p = len(outputs)
    lo, hi, best = np.inf, 0.0, {}
    for i in range(m):
        recs = [r for _, rs, exc in per_log if exc[i] for r in rs]
        T = max(len(u) for u, _ in recs) / fs
        for o in range(p):
            try:
                frf = _element_frf(recs, fs, i, o)
            except IdentificationError as exc:      # a constant output, NaN: name the signal
                raise IdentificationError(f"{outputs[o]}: {exc}") from None
            try:
                b = fit_band(frf, fs, T)
            except IdentificationError:
                continue
            lo, hi = min(lo, b[0]), max(hi, b[1])
            c = float(np.mean(frf.coherence[frf.in_band()]))
            if c > best.get(o, (-1.0, None))[0]:
                best[o] = (c, frf)
    if not np.isfinite(lo):
        raise IdentificationError("no coherent band: no output is correlated with any input")
    band = (float(lo), float(hi))
    if integrators is not None:
        nI = [int(k) for k in integrators]
        if len(nI) != p or any(k not in (0, 1, 2) for k in nI):
            raise IdentificationError(f"integrators must be 0, 1 or 2 for each of the {p} outputs, got {list(nI)}")
    else:
        nI = []
        for o, sel in enumerate(outputs):
            meta = {"integrators": metadata[f"integrators:{sel}"]} if f"integrators:{sel}" in metadata else {}
            if o not in best:
                raise IdentificationError(f"output {sel} is uncorrelated with every input in the band")
            nI.append(detect_integrators(best[o][1], band, meta))
    return band, nI


def _split(per_log, metadata: dict, holdout: float | None, need: int):
    est, val, descs = [], [], []
    for rec, recs, _ in per_log:
        if holdout is None or not recs:
            est += recs
            continue
        try:
            e, v, desc = split_records(recs, 1 - holdout, auto_split_mode(rec.metadata or metadata))
        except AntidError as exc:
            est += recs
            descs.append(f"{rec.path}: none ({exc})")
            continue
        est += [r for r in e if len(r[0]) >= need]
        val += v
        descs.append(desc)
    split = "none asked for" if holdout is None else "; ".join(sorted(set(descs)))
    return est, (val or None), split


def _candidates(est, fs: float, band, nI, where: str, progress: Progress | None):
    """Step 3: the modes of a ladder of multichannel subspace rungs (``mimosubspace.diagram``),
    f_top = f_hi, f_hi/2.5, f_hi/6.25, each rung's stable modes and automatic-order poles in
    the band it owns (``pipeline.pole_candidates``: above the next rung's fs_d/4, up to its own
    fs_d/4 and 0.8 f_hi; the last rung all below), duplicates within MERGE_DISTANCE merged."""
    rungs = []
    f_top = band[1]
    while len(rungs) < 3 and (not rungs or f_top * 5 <= fs):
        last = len(rungs) == 2 or f_top / 2.5 * 5 > fs
        try:
            diag, poles = diagram(est, fs, f_top, nI)
        except IdentificationError:
            break               # too few samples at this rate: the rung before owns the rest
        q, q_next = decimation_factor(fs, f_top), decimation_factor(fs, f_top / 2.5)
        lo = 0.0 if last else fs / (4 * q_next)
        hi = min(fs / (4 * q), 0.8 * band[1]) if rungs else band[1]
        rungs.append((lo, hi, diag, poles))
        report(progress, len(rungs) / 3, f"subspace: rung {len(rungs)}")
        f_top /= 2.5
    cands: list[tuple[float, float]] = []
    for k, (lo, hi, diag, poles) in enumerate(rungs):
        lo = 0.0 if k == len(rungs) - 1 else lo
        for c in list(diag.stable_modes(f_max=hi)) + [tuple(r) for r in poles]:
            if lo <= c[0] <= hi and all(pole_distance(c, d) > MERGE_DISTANCE for d in cands):
                cands.append((float(c[0]), float(c[1])))
    diagrams = [r[2] for r in rungs]
    if not diagrams:
        raise IdentificationError(f"{where}: too few samples for any subspace model")
    return sorted(cands), diagrams


def mimo_line_data(records, fs: float, band: tuple[float, float]) -> list[MimoLines]:
    """Each record's DFT lines in ``band`` and each output's noise σ by the local polynomial method
    with all the inputs (``lpm_noise_var``, its half-width widened to keep five degrees of freedom).

    Parameters
    ----------
    records : sequence of (numpy.ndarray, numpy.ndarray)
        (U (N × m), Y (N × p)) records.
    fs : float
        Hz.
    band : (float, float)
        Hz.

    Returns
    -------
    list of MimoLines
    """
    out: list = [None] * len(records)
    m = records[0][0].shape[1]
    R = max(5, -(-(3 * (m + 1) + 4) // 2))
    for which in by_length(len(u) for u, _ in records):
        N = len(records[which[0]][0])
        f = np.fft.rfftfreq(N, 1 / fs)
        k = np.flatnonzero((f >= band[0]) & (f <= band[1]))
        U = np.fft.rfft(np.array([records[s][0] for s in which], float), axis=1)      # (S, F, m)
        Y = np.fft.rfft(np.array([records[s][1] for s in which], float), axis=1)
        a, b = max(k[0] - R, 1), min(k[-1] + R + 1, len(f))
        var = np.stack([lpm_noise_var(U[:, a:b].transpose(0, 2, 1), Y[:, a:b, o], half_width=R)[:, k - a]
                        for o in range(Y.shape[2])], axis=2)
        sig = np.sqrt(np.maximum(var, 1e-300))
        z = np.exp(2j * np.pi * f[k] / fs)
        for row, s in enumerate(which):
            out[s] = MimoLines(z, f[k], U[row][k], Y[row][k], sig[row])
    return out


def _modes(fit: MimoFit, nI: list[int], band: tuple[float, float]) -> list[Mode]:
    """The rigid body and each pole pair once (design.md), with the shape and participation of
    its residue's leading part, continuous: a ZOH scales the discrete participation by
    (e^{sΔt} − 1)/s (2.33–2.34). A pole whose residue keeps rank two (two modes at one frequency,
    e.g. the drives of two identical axes; :meth:`MimoFit.mode_parts`) has no single shape the
    data can pin: ``resolved`` is false, and the state space holds both parts."""
    modes = [Mode(0.0, 0.0, kind="rigid")] if any(nI) else []
    for j, parts in enumerate(fit.mode_parts()):
        f, z = float(fit.freq_hz[j]), float(fit.damping[j])
        w = 2 * np.pi * f
        sc = complex(-z * w, w * np.sqrt(1 - z * z))
        zoh = sc / (np.exp(sc * fit.dt) - 1)
        ci = {"frequency_hz": fit.ci_freq[j].tolist(), "damping": fit.ci_damping[j].tolist()}
        shape_ci = fit.shape_intervals(j)
        resolved = len(parts) == 1 and mode_resolved(f, z, fit.ci_freq[j], fit.ci_damping[j], band[1])
        psi, L = parts[0]
        modes.append(Mode(f, z, ci95=ci, resolved=resolved, shape=tuple(complex(x) for x in psi),
                          participation=tuple(complex(x) for x in L * zoh),
                          shape_ci95=None if shape_ci is None else tuple(map(tuple, shape_ci))))
    return modes


def identify_multichannel(recordings: Sequence, inputs: Sequence[str], outputs: Sequence[str], *,
                          order: int | None = None, holdout: float | None = 0.3,
                          integrators: Sequence[int] | None = None, drive: AntennaConfig | None = None,
                          progress: Progress | None = None) -> MultiIdentification:
    """Identify the m inputs → p outputs modal model of one antenna from one or more logs (module docstring).

    Parameters
    ----------
    recordings : sequence of fieldlogs.Recording
        Logs of the same antenna at the same rate; each may excite some of the inputs.
    inputs, outputs : sequence of str
        Selectors, in the model's order.
    order : int, optional
        Oscillatory modes to force; None chooses by BIC.
    holdout : float or None
        Fraction of each log held out to validate the model; None for none.
    integrators : sequence of int, optional
        z = 1 integrators of each output; None detects them.
    drive : AntennaConfig, optional
        One input (the rate command): also fit the drive parameters of this axis to the FRFs of
        every output (``pipeline.attach_drive_fit``; encoder, tachometer and current together pin
        what the encoder alone cannot).
    progress : callable, optional
        ``progress(fraction, stage)``.

    Returns
    -------
    MultiIdentification

    Raises
    ------
    IdentificationError
        One line: a signal named twice or as both input and output, an input no log excites,
        an output missing from a log, logs of different rates, too little data.

    Examples
    --------
    See ``tests/test_multichannel.py``: a coupled two-axis simulated antenna.
    """
    inputs, outputs = _selector_lists(list(inputs), list(outputs))
    if drive is not None and len(inputs) > 1:
        raise IdentificationError("the drive fit takes one input, the rate command: name it (--input) and the "
                                  "outputs it drives (--output encoder, tachometer, current)")
    if drive is not None:
        from antid.identification.drivefit import drive_outputs

        drive_outputs(outputs)          # before the work: outputs the drive model has
    if not recordings:
        raise IdentificationError("no recordings to identify")
    fs = float(recordings[0].rate_hz)
    if any(abs(r.rate_hz - fs) > 1e-6 * fs for r in recordings):
        raise IdentificationError("recordings have different sample rates: "
                                  + ", ".join(f"{r.path} {r.rate_hz:g} Hz" for r in recordings))
    need = min_samples(order)
    with one_blas_thread():
        per_log = _records(recordings, inputs, outputs, need)
        if not any(recs for _, recs, _ in per_log):
            raise IdentificationError(f"{recordings[0].path}: too few samples: no segment has the {need} "
                                      f"samples a model needs")
        _check_inputs(per_log, inputs)
        meta = recordings[0].metadata or {}
        report(progress, 0.02, "frf")
        records = [r for _, rs, _ in per_log for r in rs]
        frf = estimate_frf_matrix([u for u, _ in records], [y for _, y in records], fs)
        band, nI = _band_and_integrators(per_log, fs, outputs, meta, integrators)
        est, val, split = _split(per_log, meta, holdout, need)
        report(progress, 0.1, "subspace")
        cands, diagrams = _candidates(est, fs, band, nI, recordings[0].path, scaled(progress, 0.1, 0.4))
        report(progress, 0.4, "refine")
        lines = mimo_line_data(est, fs, band)
        fit = refine_mimo(thin_lines(lines, SELECT_LINES // len(outputs), SELECT_SPACING_HZ), 1 / fs,
                          [c[0] for c in cands], [c[1] for c in cands], [band[1] * np.pi], nI, n_modes=order,
                          progress=scaled(progress, 0.4, 0.75))
        if order is not None and len(fit.freq_hz) < order:
            raise IdentificationError(f"the data support only {len(fit.freq_hz)} modes in "
                                      f"{band[0]:.3g}–{band[1]:.3g} Hz, not the {order} asked for")
        if not (len(fit.freq_hz) or len(fit.real_rates) or any(nI)):
            raise IdentificationError(no_dynamics(band))
        chosen, scores = _choose(fit, est, val, fs, nI)
        report(progress, 0.8, "refine: all data")
        selection = fit.history
        # the held-out validation depends on nothing the all-data refit does: the second core's
        with ThreadPoolExecutor(max_workers=1) as side:
            checking = side.submit(_validate, chosen[1], fit, est, val, fs, split, inputs, outputs, holdout)
            all_lines = mimo_line_data(records, fs, band) if val is not None else lines
            # a subset of the lines is the same ML criterion with the same per-line noise (``refine.thin_lines``):
            # memory bounded by the line count, not by the log's length
            all_lines = thin_lines(all_lines, REFIT_MAX_LINES, SELECT_SPACING_HZ)
            fit = refine_mimo(all_lines, 1 / fs, fit.freq_hz, fit.damping, fit.real_rates, nI, select=False,
                              progress=scaled(progress, 0.8, 0.95))
            validation = checking.result()
        fit.history = selection + [f"refitted on all the data: {fit.n_lines} lines"]
        ss, loss = _model(fit, fs)
        if chosen[0] != "refined":
            oe = output_error(*chosen[1].matrices, centred(records), 1 / fs, ftol=1e-6)
            ss = StateSpaceMatrices(*(chosen[1].matrices if drifts(oe[0], sum(nI)) else oe))
        doc = _document(recordings, inputs, outputs, fit, ss, chosen[0], frf, band, nI, validation, split)
        doc.provenance["rank_one_loss"] = loss
        if drive is not None:
            report(progress, 0.97, "drive fit")
            pipeline.attach_drive_fit(doc, [_element_frf(records, fs, 0, o) for o in range(len(outputs))], drive)
        doc.provenance["chosen"] = {"model": chosen[0], "scores": scores,
                                    "judged": "held-out simulation fit" if len(scores) > 1 else "only candidate"}
        report(progress, 1.0, "done")
        return MultiIdentification(doc, frf, diagrams, fit)


def _model(fit: MimoFit, fs: float):
    A, B, C, D, loss = fit.state_space()
    return StateSpaceMatrices(A, B, C, D), loss


def _choose(fit: MimoFit, est, val, fs: float, nI: list[int]) -> tuple[tuple[str, StateSpaceMatrices], dict]:
    """The refined model, or on short records (≤ ``pipeline.OE_MAX_SAMPLES``, and no more work
    than a single-channel polish of that many samples) with a held-out part its output-error
    polish (``refine.output_error``) when that simulates the held-out part better (100 − the
    simulation fit, mean over the outputs, ``verdict.simulate_compare``): the rule of
    ``pipeline._candidates``, for the records where few lines and few Welch averages leave
    the frequency-domain fit noisy."""
    ss, _ = _model(fit, fs)
    cands = {"refined": ss}
    n, m, p = ss.A.shape[0], ss.B.shape[1], ss.C.shape[0]
    samples = sum(len(u) for u, _ in est)
    # its parameters: the poles, B, C, D, each record's initial state; the work (a simulation per
    # parameter and iteration) bounded by the single-channel polish's at its sample limit
    params = n + n * m + p * n + p * m + len(est) * n
    if val is not None and samples <= OE_MAX_SAMPLES and samples * params <= OE_MAX_SAMPLES * OE_SISO_PARAMS:
        oe = output_error(*ss.matrices, centred(est), 1 / fs, ftol=1e-6)
        try:
            d2c(*oe, 1 / fs)
            if not drifts(oe[0], sum(nI)):
                cands["output-error (from refined)"] = StateSpaceMatrices(*oe)
        except IdentificationError:
            pass
    if len(cands) == 1:
        return ("refined", ss), {}
    scores = {}
    for name, m in cands.items():
        fits = [nrmse_fit([y[:, o] for _, y in val], [simulate_compare(m, u, y)[0][:, o] for u, y in val])
                for o in range(ss.C.shape[0])]
        scores[name] = 100 - float(np.mean(fits))
    name = min(scores, key=scores.get)
    return (name, cands[name]), scores


def _validate(ss: StateSpaceMatrices, fit: MimoFit, est, val, fs: float, split: str, inputs, outputs,
              holdout) -> dict:
    """The held-out validation of the model estimated on the estimation part."""
    if val is None:
        return {} if holdout is None else {"skipped": f"no held-out validation: split {split}"}
    split_doc = ModelDocument(kind="identified", inputs=[Channel(s) for s in inputs],
                              outputs=[Channel(s) for s in outputs], sample_time_s=1 / fs, discrete=ss,
                              modes=[Mode(float(f), float(z)) for f, z in zip(fit.freq_hz, fit.damping)])
    try:
        return validate_arrays(split_doc, est, val, fs, split=split).to_dict()
    except (AntidError, ValueError, TypeError, IndexError) as exc:
        return {"split": split, "skipped": f"held-out validation failed: {str(exc).splitlines()[0]}"}


def _document(recordings, inputs, outputs, fit: MimoFit, ss: StateSpaceMatrices, chosen: str, frf: FRFMatrix,
              band, nI, validation, split) -> ModelDocument:
    Ac, Bc, Cc, Dc = d2c(*ss.matrices, fit.dt)
    meta = recordings[0].metadata or {}
    doc = ModelDocument(
        kind="identified",
        inputs=[Channel(s, meta.get(f"unit:{s}")) for s in inputs],
        outputs=[Channel(s, meta.get(f"unit:{s}"), k) for s, k in zip(outputs, nI)],
        sample_time_s=fit.dt, discrete=ss, continuous=StateSpaceMatrices(Ac, Bc, Cc, Dc),
        modes=(_modes(fit, nI, band) if chosen == "refined"
               else [Mode(0.0, 0.0, kind="rigid")] * any(nI) + shaped_modes(Ac, Bc, Cc)),
        antenna=meta.get("antenna"), axis=meta.get("axis"),
        validation=validation)
    doc.zeros = anti_resonances(ss, fit.dt, band[1])
    H = doc.response_matrix(frf.f)
    m = (frf.f >= band[0]) & (frf.f <= band[1])
    err = np.abs(20 * np.log10(np.abs(H[m]) / np.abs(frf.H[m])))
    doc.provenance = {
        "method": "multichannel frequency-domain ML modal fit (common poles, rank-one residues), "
                  "subspace candidates, BIC",
        "logs": [str(r.path) for r in recordings], "band_hz": list(band), "integrators": nI, "split": split,
        "n_lines": fit.n_lines, "selection": fit.history,
        "frf_median_error_db": float(np.median(err)),
        "software": f"antid {__version__}",
    }
    return doc




def _selector_lists(input, output, where: str = "") -> tuple[list[str], list[str]]:
    """``fieldlogs.parse_selectors`` with its error as an IdentificationError."""
    try:
        return parse_selectors(input, output, where=where)
    except FieldLogError as exc:
        raise IdentificationError(str(exc)) from None


def measure_modes(recordings: Sequence, input: str | Sequence[str], output: str | Sequence[str],
                  progress: Progress | None = None) -> MeasuredModes:
    """The lightly damped modes :func:`identify` finds on all of ``recordings``, with their shapes
    over the outputs when there are several: what a model's modes (and, by MAC, their shapes)
    are compared with in validation (``antid.validation.verdict.validate``).

    No held-out split: only the modes are wanted (one input and one output:
    ``pipeline.identify``; several: :func:`identify_multichannel`). An identification error is
    reported in the result, not raised: the other validation figures do not depend on it.

    Parameters
    ----------
    recordings : sequence of fieldlogs.Recording
        The validation data.
    input, output : str or sequence of str
        Selectors: one, a comma list, or a list.
    progress : callable, optional
        ``progress(fraction, stage)``.

    Returns
    -------
    MeasuredModes
        The modes (``verdict.comparable``: flexible, in the band, ζ < 0.2) with their CIs and,
        for several outputs, their shapes; ``ok`` False with the error when identification failed.

    Examples
    --------
    >>> from antid import load_antenna, measure_modes, simulate_test
    >>> from fieldlogs import Recording
    >>> test = simulate_test(load_antenna("dsn70"), duration_s=120.0, seed=2)
    >>> u, y = test.signals["rate_cmd"], test.signals["encoder"]
    >>> measured = measure_modes([Recording("sim", 200.0, 0, {"u": u, "y": y}, [(0, len(u))], {}, [])], "u", "y")
    >>> measured.ok, len(measured.modes) >= 3, all(m.damping < 0.2 and m.ci95 for m in measured.modes)
    (True, True, True)
    >>> short = Recording("short", 200.0, 0, {"u": u[:100], "y": y[:100]}, [(0, 100)], {}, [])
    >>> measure_modes([short], "u", "y").ok                    # reported, not raised
    False
    >>> test = simulate_test(load_antenna("dsn34-2axis"), duration_s=120.0, seed=2)
    >>> rec = Recording("sim", 200.0, 0, test.signals, [(0, len(test.signals["az_rate_cmd"]))], {}, [])
    >>> measured = measure_modes([rec], ["az_rate_cmd", "el_rate_cmd"], ["az_encoder", "el_encoder"])
    >>> measured.ok, len(measured.modes) >= 6, all(len(m.shape) == 2 for m in measured.modes)
    (True, True, True)
    """
    try:
        ins, outs = _selector_lists(input, output)
        if len(ins) == 1 and len(outs) == 1:
            doc = pipeline.identify(recordings, ins[0], outs[0], holdout=None, progress=progress).model
        else:
            doc = identify_multichannel(recordings, ins, outs, holdout=None, progress=progress).model
    except AntidError as exc:
        return MeasuredModes([], f"none: identification failed on the data ({exc})", ok=False)
    band = doc.provenance["band_hz"]
    size = "" if len(ins) == len(outs) == 1 else f"{len(ins)} x {len(outs)}, "
    return MeasuredModes(comparable(doc.modes, band), f"identified on all of the data (antid.identification, "
                         f"{size}{band[0]:.3g}-{band[1]:.3g} Hz)", ok=True)


def identify(recordings: Sequence, input: str | Sequence[str], output: str | Sequence[str], *,
             order: int | None = None, drive: AntennaConfig | None = None, holdout: float | None = 0.3,
             progress: Progress | None = None, integrators: int | Sequence[int] | None = None
             ) -> pipeline.Identification | MultiIdentification:
    """Identify the inputs → outputs model of an antenna from one or more recordings.

    One input and one output: the single-channel pipeline
    (:func:`antid.identification.pipeline.identify`, its result an ``Identification``);
    several: :func:`identify_multichannel` (a ``MultiIdentification``). The model document is
    ``antid.model/2`` either way.

    Parameters
    ----------
    recordings : sequence of fieldlogs.Recording
        Recordings of the same antenna, at the same rate.
    input, output : str or sequence of str
        Selectors: one, a comma list, or a list (keys of ``Recording.signals``).
    order : int, optional
        Oscillatory modes to force; None chooses by BIC.
    drive : AntennaConfig, optional
        Also fit the drive parameters: one input (the rate command), one or several of its outputs
        (encoder, tachometer, current).
    holdout : float or None
        Fraction held out to validate; None for none.
    progress : callable, optional
        ``progress(fraction, stage)``.
    integrators : int or sequence of int, optional
        z = 1 integrators (per output for several); None detects them.

    Returns
    -------
    Identification or MultiIdentification

    Raises
    ------
    IdentificationError
        One line, for data that cannot give a model or signals named twice.

    Examples
    --------
    >>> import numpy as np, scipy.signal
    >>> from fieldlogs import Recording
    >>> from antid import identify
    >>> fs, n = 100.0, 30_000
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal((n, 2))
    >>> w, z = 2 * np.pi * 5.0, 0.02                                 # one 5 Hz mode seen by both outputs
    >>> A, B = np.array([[0, 1], [-w * w, -2 * z * w]]), np.array([[0, 0], [w * w, 0.5 * w * w]])
    >>> plant = scipy.signal.cont2discrete((A, B, np.array([[1, 0], [-0.4, 0]]), np.zeros((2, 2))), 1 / fs)
    >>> y = scipy.signal.dlsim(plant, u)[1] + 1e-3 * rng.standard_normal((n, 2))
    >>> rec = Recording("sim", fs, 0, {"u1": u[:, 0], "u2": u[:, 1], "y1": y[:, 0], "y2": y[:, 1]}, [(0, n)], {}, [])
    >>> found = identify([rec], "u1,u2", ["y1", "y2"], integrators=0, holdout=None)
    >>> [(round(m.frequency_hz, 2), np.round(m.shape, 2).tolist()) for m in found.model.modes]
    [(5.0, [(1+0j), (-0.4+0j)])]
    """
    ins, outs = _selector_lists(input, output)
    if drive is not None and not hasattr(drive, "drive"):
        raise IdentificationError(f"the drive fit takes the configuration of one axis; {drive.name} has the axes "
                                  f"{', '.join(drive.axis_names)}")
    if len(ins) == 1 and len(outs) == 1:
        if integrators is not None and not isinstance(integrators, int):
            integrators = list(integrators)[0]
        return pipeline.identify(recordings, ins[0], outs[0], order=order, drive=drive, holdout=holdout,
                                 progress=progress, integrators=integrators)
    if isinstance(integrators, int):
        integrators = [integrators] * len(outs)
    return identify_multichannel(recordings, ins, outs, order=order, holdout=holdout, integrators=integrators,
                                 drive=drive, progress=progress)


def identify_logs(paths: Sequence[str | Path], input: str | Sequence[str] | None = None,
                  output: str | Sequence[str] | None = None, order: int | None = None,
                  drive: AntennaConfig | None = None, progress: Progress | None = None,
                  holdout: float | None = 0.3, integrators: int | Sequence[int] | None = None
                  ) -> pipeline.Identification | MultiIdentification:
    """Read field logs and :func:`identify` them as one experiment (each log one experiment of it).

    Parameters
    ----------
    paths : sequence of path-like
        Logs of one antenna; the same log twice is refused.
    input, output : str or sequence of str, optional
        Selectors (one, a comma list, or a list); default each log's ``antid.test`` metadata
        (which may hold comma lists).
    order, drive, holdout, integrators
        As :func:`identify`.
    progress : callable, optional
        ``progress(fraction, stage)``: the first 30 % reading.

    Returns
    -------
    Identification or MultiIdentification

    Raises
    ------
    FieldLogError, IdentificationError
        One-line messages naming the file.

    Examples
    --------
    A two-axis antenna's test, both rate commands excited (one log a single-channel test is in
    :func:`antid.identification.pipeline.identify_logs`):

    >>> import pathlib, tempfile
    >>> from antid import identify_logs, load_antenna, simulate_test, write_test
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "both.mcap"
    >>> write_test(simulate_test(load_antenna("dsn34-2axis"), excite="both", duration_s=60.0, seed=1), path)
    >>> found = identify_logs([path])                           # selectors from the log's comma lists
    >>> found.model.selectors("inputs"), found.model.shape
    (['/az/rate_cmd', '/el/rate_cmd'], (2, 2))
    """
    if not paths:
        raise IdentificationError("no logs given")
    sels = []
    for p in paths:
        meta = {} if input is not None and output is not None else read_metadata(str(p))
        i, o = input or meta.get("input"), output or meta.get("output")
        if not i or not o:
            raise IdentificationError(f"{p}: no input/output selectors given and the log has no antid.test "
                                      f"metadata naming them (use --input/--output)")
        sels.append(_selector_lists(i, o, where=f"{p}: "))
    ins, outs = sels[0]
    if len(ins) == 1 and len(outs) == 1:
        return pipeline.identify_logs(paths, ins[0], outs[0], order=order, drive=drive, progress=progress,
                                      holdout=holdout, integrators=integrators)
    pipeline.check_distinct(paths)
    for p, s in zip(paths[1:], sels[1:]):
        if s != sels[0]:
            raise IdentificationError(f"{p}: its signals {','.join(s[0])} -> {','.join(s[1])} are not "
                                      f"{paths[0]}'s {','.join(ins)} -> {','.join(outs)}: name them (--input/--output)")
    recs = []
    for k, p in enumerate(paths):
        part = scaled(progress, 0.3 * k / len(paths), 0.3 * (k + 1) / len(paths))
        recs.append(read_signals(str(p), ins + outs, progress=part, constant_ok=ins, optional=ins))
    return identify(recs, ins, outs, order=order, drive=drive, holdout=holdout,
                    progress=scaled(progress, 0.3, 1.0), integrators=integrators)
