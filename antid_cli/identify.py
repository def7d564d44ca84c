"""``antid identify LOG.mcap [LOG2.mcap ...] [--input SEL[,SEL...] --output SEL[,SEL...]] [--order N]
[--integrators 0|1|2|auto] [--holdout F|none] [--drive CONFIG.toml|dsn34] [--plot-stabilisation FILE.png]
-o MODEL.json``."""
from __future__ import annotations

import argparse
import cmath
import math

from antid_cli import add_command, add_selector_flags, selector_values
from antid_cli.progress import progress_bar


def register(subparsers) -> None:
    p = add_command(subparsers, "identify", run, help="identify a modal model of one axis from field logs",
                    description="Identify the input -> output model (modes, state space, CIs) of one "
                                "antenna axis from one or more field logs of it.")
    p.add_argument("logs", nargs="+", metavar="LOG.mcap")
    add_selector_flags(p, "input selector (default: the log's antid.test metadata)",
                       "output selector (default: the log's antid.test metadata)")
    p.add_argument("--plot-frf", metavar="FILE.png",
                   help="the FRF matrix (measured and model, every element) as a grid")
    p.add_argument("--plot-shapes", metavar="FILE.png", help="each mode's shape over the outputs")
    p.add_argument("--order", type=int, help="number of oscillatory modes to fit (default: chosen by BIC)")
    p.add_argument("--integrators", choices=["0", "1", "2", "auto"], default="auto",
                   help="z = 1 integrators (rigid-body mode) of the model: 0, 1 (rate -> angle), 2 (torque or "
                        "current -> angle), or auto: the log's 'integrators' metadata, else the FRF's "
                        "low-frequency slope and phase (default)")
    p.add_argument("--holdout", type=holdout_arg, default=0.3, metavar="F|none",
                   help="fraction of the data held out to choose and validate the model (default 0.3: the last "
                        "30 %%, interleaved blocks for a chirp); none: estimate on all of it, no held-out "
                        "validation (check the model with antid validate on another log)")
    p.add_argument("--drive", metavar="CONFIG.toml|NAME", help="also fit the drive parameters of this antenna")
    p.add_argument("--plot-stabilisation", metavar="FILE.png", help="write the stabilisation diagram")
    p.add_argument("-o", "--out", required=True, metavar="MODEL.json", help="where to write the model")


def holdout_arg(text: str) -> float | None:
    """``--holdout``: a fraction strictly between 0 and 1, or ``none``."""
    if text.strip().lower() == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: a fraction between 0 and 1, or none")
    return value


def _shape_text(shape) -> str:
    """A mode shape as magnitude∠phase per output (largest 1∠0°)."""
    if shape is None:
        return "-"
    return " ".join(f"{abs(c):.2f}∠{math.degrees(cmath.phase(c)):+.0f}°" for c in shape)


def format_summary(doc, fit_percent: float | None) -> str:
    """The modes table and the fit printed by ``antid identify``."""
    several = len(doc.outputs) > 1
    rows = [["kind", "f_Hz", "f_ci95", "damping", "damping_ci95", "HSV"] + (["shape"] if several else [])]
    for m in doc.modes:
        ci = m.ci95 or {}
        fci = ci.get("frequency_hz")
        zci = ci.get("damping")
        rows.append(["unresolved" if m.resolved is False else m.kind, f"{m.frequency_hz:.4f}",
                     f"[{fci[0]:.4f}, {fci[1]:.4f}]" if fci else "-", f"{m.damping:.4f}",
                     f"[{zci[0]:.4f}, {zci[1]:.4f}]" if zci else "-",
                     "-" if m.hankel_singular_value is None else f"{m.hankel_singular_value:.4g}"]
                    + ([_shape_text(m.shape)] if several else []))
    for z in doc.zeros:
        where = f" {z.input}->{z.output}" if several or len(doc.inputs) > 1 else ""
        rows.append([f"anti-res{where}", f"{z.frequency_hz:.4f}", "-", f"{z.damping:.4f}", "-", "-"]
                    + (["-"] if several else []))
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    names = ",".join(map(str, doc.selectors("inputs"))) + " -> " + ",".join(map(str, doc.selectors("outputs")))
    lines = [f"model {names}, dt {doc.sample_time_s:g} s, {doc.discrete.A.shape[0]} states"]
    lines += ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    if any(m.resolved is False for m in doc.modes):
        lines.append("unresolved: pole pairs the data do not pin to one mode (frequency interval wider than the "
                     "half-power bandwidth, damping known to worse than a factor of 2, or two shapes at one pole)")
    if fit_percent is not None:
        band = doc.provenance.get("band_hz", [0, 0])
        lines.append(f"fit to the measured FRF {band[0]:.3g}-{band[1]:.3g} Hz: {fit_percent:.1f} %")
    v = doc.validation
    if "fit_percent" in v:
        failed = [k for k, ok in v["checks"].items() if not ok]
        verdict = v.get("verdict", "consistent" if v["consistent"] else "not consistent")
        words = {"consistent": "consistent", "inconclusive": "inconclusive (the held-out part cannot judge it)",
                 "not consistent": "NOT consistent (" + ", ".join(failed) + ")"}
        lines.append(f"held-out validation ({v['split']}, model estimated without it): simulation fit "
                     f"{v['fit_percent']:.1f} %, rate fit {v['rate_fit_percent']:.1f} %, " + words[verdict])
    elif "skipped" in v:
        lines.append(v["skipped"])
    if "drive_warning" in doc.provenance:
        lines.append(f"warning: {doc.provenance['drive_warning']}")
    for name, p in doc.drive.items():
        ci = f" [{p.ci95[0]:.4g}, {p.ci95[1]:.4g}]" if p.ci95 else ""
        unit = f" {p.unit}" if p.unit else ""
        if p.identifiable is False:
            lines.append(f"drive {name} = {p.value:.4g}{unit}  "
                         "not identifiable from these data (analytical value kept)")
            continue
        versus = ""
        if p.analytical:
            versus = f"  analytical {p.analytical:.4g} ({100 * (p.value / p.analytical - 1):+.1f} %)"
        lines.append(f"drive {name} = {p.value:.4g}{unit}{ci}{versus}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from antid.identification.multichannel import identify_logs
    from antid_cli.paths import check_outputs

    check_outputs([args.out], [*args.logs, *([args.drive] if args.drive else [])],
                  plots=[args.plot_stabilisation, args.plot_frf, args.plot_shapes])
    inp, out = selector_values(args)
    drive = None
    if args.drive:
        from antid.analytical.antennas import load_axis
        drive = load_axis(args.drive, "--drive")
    found = identify_logs(args.logs, inp, out, order=args.order, drive=drive,
                          progress=progress_bar(), holdout=args.holdout,
                          integrators=None if args.integrators == "auto" else int(args.integrators))
    doc = found.model
    doc.save(args.out)
    if args.plot_stabilisation:
        from antid.plots import plot_stabilisation
        single = isinstance(found.stabilisation, list)
        plot_stabilisation(found.stabilisation[0] if single else found.stabilisation, args.plot_stabilisation,
                           frf=None if single else found.frf, modes=doc.modes, f_max=doc.provenance["band_hz"][1])
    if args.plot_frf:
        from antid.plots import plot_frf_matrix
        frf = found.frf
        if frf.H.ndim == 1:        # one input, one output: its 1 × 1 matrix
            H, coherence = frf.H[:, None, None], frf.coherence[:, None]
        else:
            H, coherence = frf.H, frf.multiple_coherence
        plot_frf_matrix(frf.f, H, coherence, doc, args.plot_frf, band=tuple(doc.provenance["band_hz"]))
    if args.plot_shapes:
        from antid.plots import plot_mode_shapes
        plot_mode_shapes(doc, args.plot_shapes)
    print(format_summary(doc, doc.provenance.get("fit_percent_frf")))
    print(f"wrote {args.out}")
    return 0
