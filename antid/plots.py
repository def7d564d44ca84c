"""Diagnostic plots for antid (matplotlib, Agg backend — no display needed).

Every function draws onto a figure or axes and writes PNG files; none of them
computes the quantities it shows (those come from antid.identification.frf, antid.validation.kalman and
antid.validation.verdict), so plots never disagree with the numbers in a report.
"""
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")


def _save(fig, path: str | os.PathLike, dpi: int) -> None:
    """Write the figure whole or not at all (``fieldlogs.atomic_output``), in the format its
    suffix names (the temporary file's suffix is not the format)."""
    from fieldlogs import atomic_output

    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=Path(path).suffix.lstrip(".").lower() or "png")


def plot_study(curves, path, *, title: str = "") -> None:
    """Overlaid Bode magnitudes of a drive parameter study (like the reference's Figs. 2.11-2.14).

    ``curves`` is a sequence of ``(label, f_hz, magnitude)``: frequency in Hz and the
    rate_cmd -> encoder-rate magnitude (linear, 1 at DC), drawn in dB on a log axis.
    """
    import numpy as np
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4.5))
    ax = fig.add_subplot()
    for label, f, mag in curves:
        ax.semilogx(f, 20 * np.log10(np.maximum(mag, 1e-12)), label=label)
    ax.axhline(-3.0, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel("rate_cmd → encoder rate, dB")
    ax.set_ylim(bottom=max(ax.get_ylim()[0], -60.0))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    _save(fig, path, 110)


def plot_bode_overlay(ax_mag, ax_phase, f, models, *, measured=None, coherence=None, band=None, modes=(),
                      min_coherence: float = 0.5):
    """Bode magnitude (dB) and phase (deg) of model responses, over a measured FRF if given.

    ``models`` is a sequence of (label, H on ``f``), each phase unwrapped along ``f``.
    ``measured`` (H on ``f``) is drawn with alpha = 0.15 + 0.85 γ² per line segment (faint
    where the noise dominates) and the coherence γ² on a twin axis of the magnitude plot. Its
    phase is drawn only on the lines with γ² ≥ ``min_coherence`` inside ``band`` (elsewhere
    the phase of noise is a random angle, and unwrapping through it runs off by thousands of
    degrees). With a model, the measured phase is drawn as the first model's unwrapped phase
    plus the wrapped phase of H_measured / H_model (within ±180°): where they agree they lie
    on one branch whatever the lines skipped between them; alone, it is unwrapped over its
    lines. ``band`` (Hz) shades the excited band and limits the
    frequency axis to it (× 1.5 each side), ``modes`` (Hz) are marked by dashed vertical lines.
    Returns the coherence axis (None without ``measured``).
    Used by ``antid validate``'s plot and the service's ``/bode.png`` (model only).
    """
    import numpy as np
    from matplotlib.collections import LineCollection

    f = np.asarray(f)
    phases = [np.degrees(np.unwrap(np.angle(np.asarray(H)))) for _, H in models]
    with np.errstate(divide="ignore"):
        if measured is not None:
            H = np.asarray(measured)
            coh = np.asarray(coherence)
            good = coh >= min_coherence
            if band is not None:
                good &= (f >= band[0]) & (f <= band[1])
            idx = np.flatnonzero(good)
            ph = np.full(len(f), np.nan)
            if idx.size and phases:
                ph[idx] = phases[0][idx] + np.degrees(np.angle(H[idx] / np.asarray(models[0][1])[idx]))
            elif idx.size:
                ph[idx] = np.degrees(np.unwrap(np.angle(H[idx])))
            alpha = np.clip(0.15 + 0.85 * coh[1:], 0, 1)
            for ax, val in ((ax_mag, 20 * np.log10(np.abs(H))), (ax_phase, ph)):
                pts = np.column_stack([f, val])
                segs = np.stack([pts[:-1], pts[1:]], axis=1)
                drawn = np.all(np.isfinite(segs[:, :, 1]), axis=1)
                colors = np.zeros((len(f) - 1, 4))
                colors[:, 3] = alpha
                ax.add_collection(LineCollection(segs[drawn], colors=colors[drawn], linewidths=1.2,
                                                 label="measured"))
        for (label, H), ph_model in zip(models, phases):
            ax_mag.plot(f, 20 * np.log10(np.abs(np.asarray(H))), lw=1.0, label=label)
            ax_phase.plot(f, ph_model, lw=1.0, label=label)
    f_lo, f_hi = f[0], f[-1]
    if band is not None:
        f_lo, f_hi = max(f_lo, band[0] / 1.5), min(f_hi, band[1] * 1.5)
    for ax in (ax_mag, ax_phase):
        ax.set_xscale("log")
        ax.set_xlim(f_lo, f_hi)
        ax.autoscale_view(scalex=False)
        ax.grid(True, which="both", alpha=0.3)
        if band is not None:
            ax.axvspan(*band, color="0.9", zorder=0)
        for fm in modes:
            if f_lo <= fm <= f_hi:
                ax.axvline(fm, color="0.7", lw=0.8, ls="--")
    ax_mag.set_ylabel("magnitude (dB)")
    ax_phase.set_ylabel("phase (deg)")
    ax_phase.set_xlabel("frequency (Hz)")
    ax_mag.legend(loc="lower left", fontsize="small")
    if measured is None:
        return None
    coh_ax = ax_mag.twinx()
    coh_ax.plot(f, coherence, color="tab:gray", lw=0.6, alpha=0.6)
    coh_ax.set_ylim(0, 1.05)
    coh_ax.set_ylabel("coherence γ²", color="tab:gray")
    return coh_ax


def plot_innovation_autocorr(ax, r, n_samples, xcorr=None):
    """Innovation autocorrelation r(τ), τ = 1..M (of r = r(0..M)), with the ±1.96/√N band; and, if
    given, the input–innovation cross-correlation (τ = -M..M) with its ±2.58/√N band."""
    import numpy as np

    lags = np.arange(1, len(r))  # r(0) = 1 by definition
    ax.stem(lags, r[1:], basefmt=" ", label="innovation autocorrelation")
    band = 1.96 / np.sqrt(n_samples)
    ax.axhspan(-band, band, color="tab:blue", alpha=0.15, label="±1.96/√N")
    if xcorr is not None:
        M = (len(xcorr) - 1) // 2
        ax.plot(np.arange(-M, M + 1), xcorr, "o-", ms=3, lw=0.8, color="tab:orange",
                label="input-innovation cross-correlation")
        ax.axhline(2.58 / np.sqrt(n_samples), color="tab:orange", ls="--", lw=0.8)
        ax.axhline(-2.58 / np.sqrt(n_samples), color="tab:orange", ls="--", lw=0.8)
    ax.set_xlabel("lag (samples)")
    ax.set_ylabel("correlation")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")


def plot_residuals(ax, t, y, y_sim, innovation=None):
    """Measured output, simulated output (x0 and offsets estimated, antid.validation.verdict) and
    the residual y - ŷ, and the one-step innovation if given, against time."""
    ax.plot(t, y, lw=0.8, label="measured")
    ax.plot(t, y_sim, lw=0.8, label="simulated")
    ax.plot(t, y - y_sim, lw=0.6, label="residual y - ŷ")
    if innovation is not None:
        ax.plot(t, innovation, lw=0.6, label="innovation")
    ax.set_xlabel("time in validation record (s)")
    ax.set_ylabel("output")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="upper left")


def plot_validation(report, path) -> None:
    """One PNG: Bode overlay (magnitude, phase), correlations, residuals and the verdict."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 10), layout="constrained")
    gs = fig.add_gridspec(4, 1, height_ratios=[2, 1.3, 1.3, 1.3])
    ax_mag = fig.add_subplot(gs[0])
    ax_ph = fig.add_subplot(gs[1], sharex=ax_mag)
    frf = report.frf
    lo, hi = report.excited
    keep = (frf.f >= lo / 1.5) & (frf.f <= hi * 1.5)  # out of band the estimate is noise
    plot_bode_overlay(ax_mag, ax_ph, frf.f[keep], [("model", report.frf_model[keep])],
                      measured=frf.H[keep], coherence=frf.coherence[keep], band=report.excited)
    for b in report.bands:
        colour = "tab:gray" if not b.judged else "tab:green" if b.passed else "tab:red"
        ax_mag.axvspan(b.f_lo, b.f_hi, color=colour, alpha=0.08, zorder=0)
    verdict = report.verdict.upper() if report.verdict != "not consistent" else "NOT consistent"
    white = (f"whiteness p = {report.innovation_whiteness_p:.2g}" if report.innovation_whiteness_p >= 1e-3
             else "innovations coloured (informational)")
    ax_mag.set_title(f"{verdict} — fit {report.fit_percent:.1f} % (in band {report.band_fit_percent:.1f} %), "
                     f"{white}, NIS {report.nis_mean:.2f} ({report.split})")
    plot_innovation_autocorr(fig.add_subplot(gs[2]), report.autocorr, report.n_validation, report.xcorr)
    s = report.series
    plot_residuals(fig.add_subplot(gs[3]), s["t"], s["y"], s["y_sim"], s["innovation"])
    _save(fig, path, 100)
    plt.close(fig)


def plot_stabilisation(diagram, path, *, frf=None, modes=None, f_max=None) -> None:
    """Stabilisation diagram: poles per model order (x: frequency Hz, y: order), stable ones
    (frequency and damping agree with the order below) filled, the measured |H| behind it
    and the identified modes as vertical lines.

    ``diagram`` is an ``antid.identification.subspace.StabilisationDiagram``, ``frf`` an
    ``antid.identification.frf.FRF``, ``modes`` a list of ``antid.modeldoc.Mode``.
    """
    import numpy as np
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 5))
    ax = fig.add_subplot()
    top = f_max or diagram.f_max
    for n, f, st in zip(diagram.orders, diagram.freq_hz, diagram.stable):
        k = (f > 0) & (f <= top)
        ax.plot(f[k & ~st], np.full(np.sum(k & ~st), n), "o", ms=3, mfc="none", mec="0.6")
        ax.plot(f[k & st], np.full(np.sum(k & st), n), "o", ms=4, color="tab:blue")
    for m in modes or []:
        if m.kind == "flexible" and m.frequency_hz <= top:
            ax.axvline(m.frequency_hz, color="tab:red", lw=0.8, alpha=0.7)
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel("model order")
    ax.set_xlim(0, top)
    if frf is not None:
        ax2 = ax.twinx()
        k = frf.f <= top
        ax2.plot(frf.f[k], 20 * np.log10(np.abs(frf.H[k])), color="0.3", lw=0.8)
        ax2.set_ylabel("|H|, dB")
    ax.set_title("stabilisation diagram (filled: stable in frequency and damping; red: identified modes)",
                 fontsize=9)
    fig.tight_layout()
    _save(fig, path, 110)


def plot_frf_matrix(f, H_measured, coherence, doc, path, *, band=None) -> None:
    """The p × m FRF matrix as a grid (outputs down, inputs across), magnitude above phase per
    element: the measured H_measured[f, output, input] (faint where ``coherence[f, output]`` is
    low, drawn behind) and the model ``doc``'s response, the model's modes marked.
    """
    import numpy as np
    from matplotlib.figure import Figure

    p, m = doc.shape
    f_all = np.asarray(f)
    keep = np.ones(len(f_all), bool) if band is None else (f_all >= band[0] / 1.5) & (f_all <= band[1] * 1.5)
    f = f_all[keep]
    H = doc.response_matrix(f)
    fig = Figure(figsize=(5.0 * m, 5.0 * p))
    grid = fig.add_gridspec(2 * p, m, hspace=0.55, wspace=0.45)
    modes = [md.frequency_hz for md in doc.modes if md.kind == "flexible"]
    for o in range(p):
        for i in range(m):
            ax_mag = fig.add_subplot(grid[2 * o, i])
            ax_ph = fig.add_subplot(grid[2 * o + 1, i], sharex=ax_mag)
            plot_bode_overlay(ax_mag, ax_ph, f, [("model", H[:, o, i])], measured=H_measured[keep, o, i],
                              coherence=coherence[keep, o], band=band, modes=modes)
            ax_mag.set_title(f"{doc.outputs[o].selector} ← {doc.inputs[i].selector}", fontsize=9)
    fig.suptitle(f"FRF matrix: measured (H1, faint where γ² is low) and model ({doc.kind})")
    _save(fig, path, 90)


def plot_mode_shapes(doc, path) -> None:
    """Each mode's shape over the outputs (``Mode.shape``, largest entry 1∠0°): magnitude bars
    and phase markers per output, one panel per mode (unresolved modes hatched)."""
    import numpy as np
    from matplotlib.figure import Figure

    modes = [md for md in doc.modes if md.shape is not None]
    n = max(len(modes), 1)
    cols = min(n, 4)
    rows = -(-n // cols)
    fig = Figure(figsize=(3.2 * cols, 2.6 * rows))
    names = [o.selector or f"y{k}" for k, o in enumerate(doc.outputs)]
    x = np.arange(len(names))
    for k, md in enumerate(modes):
        ax = fig.add_subplot(rows, cols, k + 1)
        shape = np.asarray(md.shape)
        ax.bar(x, np.abs(shape), color="tab:blue", alpha=0.7, hatch=None if md.resolved is not False else "//")
        ax.set_ylim(0, 1.1)
        ax2 = ax.twinx()
        ax2.plot(x, np.degrees(np.angle(shape)), "o", color="tab:red", ms=4)
        ax2.set_ylim(-190, 190)
        ax2.set_yticks([-180, 0, 180])
        ax.set_xticks(x, names, rotation=60, fontsize=6)
        ax.set_title(f"{md.frequency_hz:.3f} Hz, ζ {md.damping:.3f}", fontsize=8)
    fig.suptitle("mode shapes: |ψ| (bars), phase ° (dots)")
    fig.tight_layout()
    _save(fig, path, 100)
