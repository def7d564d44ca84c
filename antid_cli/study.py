"""``antid study``: the drive parameter study (antenna-model.md 2.5).

Scale the gearbox stiffness k_g or the motor inertia J_m of the antenna's drive by each
factor and report the velocity-loop bandwidth, the drive resonance and the structural
fundamental; --plot overlays the rate responses.
"""
from __future__ import annotations

import argparse
import json
import sys

from antid_cli import add_command
from antid_cli.progress import progress_bar


def register(subparsers) -> None:
    p = add_command(
        subparsers, "study", run, antenna=True,
        help="the drive parameter study: gearbox stiffness or motor inertia scaled by factors",
        description=__doc__.partition("\n\n")[2])
    p.add_argument("--parameter", choices=("k_g", "J_m"), required=True, help="drive parameter to vary")
    p.add_argument("--factors", default="0.01,0.1,1,10,100", metavar="F,F,...",
                   help="factors applied to the parameter (default 0.01,0.1,1,10,100)")
    p.add_argument("--plot", metavar="FILE.png", help="write the overlaid Bode magnitudes")
    p.add_argument("--json", action="store_true", help="print the table as JSON")


def _factors(text: str) -> list[float]:
    from antid.errors import AntidError

    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise AntidError(f"--factors must be comma-separated numbers, got {text!r}") from None


def run(args: argparse.Namespace) -> int:
    from antid.analytical.antennas import load_axis
    from antid.analytical.study import drive_study, study_curves
    from antid_cli.paths import check_outputs

    check_outputs([], [args.antenna], plots=[args.plot])
    cfg = load_axis(args.antenna, "antid study")
    factors = _factors(args.factors)
    rows = drive_study(cfg, args.parameter, factors, progress=progress_bar())
    if args.plot:
        from antid.plots import plot_study

        plot_study(study_curves(cfg, args.parameter, factors), args.plot,
                   title=f"{cfg.name}: {args.parameter} varied")
    if args.json:
        sys.stdout.write(json.dumps({"antenna": cfg.name, "parameter": args.parameter,
                                     "rows": [r.to_dict() for r in rows]}, indent=2) + "\n")
        return 0
    out = [f"{cfg.name} ({cfg.axis}): {args.parameter} varied, nominal {getattr(cfg.drive, args.parameter):g}",
           f"{'factor':>8} {'value':>11} {'bandwidth Hz':>13} {'drive Hz':>9} {'drive zeta':>10} "
           f"{'peak dB':>8} {'structure Hz':>13}"]
    out += [f"{r.factor:8g} {r.value:11.4g} {r.bandwidth_hz:13.3f} {r.drive_resonance_hz:9.3f} "
            f"{r.drive_damping:10.3f} {r.drive_peak_db:8.2f} {r.structural_fundamental_hz:13.3f}" for r in rows]
    if args.plot:
        out.append(f"wrote {args.plot}")
    sys.stdout.write("\n".join(out) + "\n")
    return 0
