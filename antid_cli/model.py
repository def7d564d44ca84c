"""``antid model``: the analytical velocity-loop model of an antenna axis.

Build the analytical velocity loop (drive + modal structure) of the built-in dsn34 antenna
or of the antenna in CONFIG.toml and print a summary, or the antid.model/2 document with
--json.
"""
from __future__ import annotations

import argparse
import sys

from antid_cli import add_command


def register(subparsers) -> None:
    p = add_command(
        subparsers, "model", run, antenna=True,
        help="the analytical velocity-loop model of dsn34 or of an antenna config",
        description=__doc__.partition("\n\n")[2])
    p.add_argument("--json", action="store_true", help="print the antid.model/2 document")
    p.add_argument("--rate", type=float, metavar="HZ", help="sample rate of the discrete model (default: the config's)")
    p.add_argument("-o", "--output", metavar="FILE", help="also write the antid.model/2 document to FILE")


def run(args: argparse.Namespace) -> int:
    from antid.analytical.antennas import MultiAxisConfig, load_antenna, load_axis
    from antid.analytical.axes import coupled_document
    from antid.analytical.loop import analytical_document, rate_to_encoder
    from antid.analytical.study import bandwidth_hz
    from antid.errors import AntidError
    from antid_cli.paths import check_outputs

    check_outputs([args.output], [args.antenna])
    if args.rate is not None and not args.rate > 0:
        raise AntidError(f"--rate must be > 0 Hz, got {args.rate}")
    dt = None if args.rate is None else 1.0 / args.rate
    several = load_antenna(args.antenna)
    if isinstance(several, MultiAxisConfig) and len(several.axes) > 1:
        return _several(args, coupled_document(several, dt))
    cfg = load_axis(args.antenna, "antid model")
    doc = analytical_document(cfg, dt)
    if args.output:
        doc.save(args.output)
    if args.json:
        sys.stdout.write(doc.to_json() + "\n")
        return 0
    out = [f"antenna {cfg.name} ({cfg.source}), {cfg.axis} axis: {doc.input_selector} -> {doc.output_selector}",
           f"sample time {doc.sample_time_s:g} s ({1 / doc.sample_time_s:g} Hz), "
           f"{doc.continuous.A.shape[0]} states",
           f"rate-loop bandwidth (-3 dB of rate_cmd -> encoder rate): {bandwidth_hz(rate_to_encoder(cfg)):.3f} Hz",
           "structure modes (open loop):"]
    st = cfg.structure_model()
    for w, z in zip(st.omega, st.zeta):
        out.append(f"  {w / (2 * 3.141592653589793):8.3f} Hz  damping {z:.4f}" + ("  (rigid)" if w == 0 else ""))
    out.append("closed-loop modes:")
    out += [f"  {m.frequency_hz:8.3f} Hz  damping {m.damping:.4f}  {m.kind}" for m in doc.modes]
    out.append("drive parameters:")
    out += [f"  {k:6s} = {p.value:<12.6g} {p.unit}" for k, p in doc.drive.items()]
    if args.output:
        out.append(f"wrote {args.output}")
    sys.stdout.write("\n".join(out) + "\n")
    return 0


def _several(args: argparse.Namespace, doc) -> int:
    """``antid model`` of an antenna with several axes: the coupled loops' m × m document."""
    import cmath
    import math

    if args.output:
        doc.save(args.output)
    if args.json:
        sys.stdout.write(doc.to_json() + "\n")
        return 0
    names = ",".join(doc.selectors("inputs")) + " -> " + ",".join(doc.selectors("outputs"))
    out = [f"antenna {doc.antenna}, axes {doc.axis}: {names}",
           f"sample time {doc.sample_time_s:g} s, {doc.continuous.A.shape[0]} states",
           "closed-loop modes (shape over the encoders):"]
    for m in doc.modes:
        shape = "" if m.shape is None else "  " + " ".join(
            f"{abs(c):.2f}∠{math.degrees(cmath.phase(c)):+.0f}°" for c in m.shape)
        out.append(f"  {m.frequency_hz:8.3f} Hz  damping {m.damping:.4f}  {m.kind}{shape}")
    if args.output:
        out.append(f"wrote {args.output}")
    sys.stdout.write("\n".join(out) + "\n")
    return 0
