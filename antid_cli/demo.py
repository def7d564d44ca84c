"""``antid demo``: the main job end to end, on defaults.

Simulates a field test of an antenna axis as built (``dss26``: a 34-m axis whose gearbox is
softer and motor heavier than the design), inspects the log, builds the analytical model of
the design (``dsn34``), identifies the axis with a drive-parameter fit against that design and
validates both models on held-out data — by running the very commands an engineer would
type, each echoed before it runs.
"""
from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from antid_cli import add_command


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "demo", run, help="simulate a field test, identify it and validate the model (the main job)",
                    description=__doc__.splitlines()[0])
    p.add_argument("--dir", default="antid-demo", help="folder for the log, models and plots (default ./antid-demo)")
    p.add_argument("--antenna", default="dss26",
                   help="the antenna simulated as the field unit: built-in or config file (default dss26)")
    p.add_argument("--design", default="dsn34",
                   help="the analytical design model it is compared with (default dsn34)")
    p.add_argument("--excitation", default="white_noise", help="test signal (default white_noise)")
    p.add_argument("--duration", default="300", help="test length in s (default 300)")
    p.add_argument("--seed", default="1", help="random seed (default 1)")


def run(args: argparse.Namespace) -> int:
    from antid_cli import main

    out = Path(args.dir)
    out.mkdir(parents=True, exist_ok=True)
    log, analytical, identified = (str(out / n) for n in ("field-test.mcap", "analytical.json", "identified.json"))
    steps = [
        ["simulate", args.antenna, "-o", log, "--excitation", args.excitation, "--duration", args.duration,
         "--seed", args.seed],
        ["inspect", log],
        ["model", args.design, "-o", analytical],
        ["identify", log, "--drive", args.design, "-o", identified,
         "--plot-stabilisation", str(out / "stabilisation.png")],
        ["validate", log, identified, "--plot", str(out / "validation-identified.png")],
        ["validate", log, analytical, "--plot", str(out / "validation-analytical.png")],
    ]
    verdicts = []
    for step in steps:
        print(f"\n$ antid {shlex.join(step)}", flush=True)
        status = main(step)
        if step[0] == "validate":
            verdicts.append((step[2], status))
        elif status != 0:
            return status
    print(f"\nWrote {out}/: field-test.mcap, analytical.json, identified.json, stabilisation.png, "
          "validation-identified.png, validation-analytical.png")
    words = {0: "consistent with the log", 1: "NOT consistent with the log", 4: "not judged: inconclusive"}
    for model, status in verdicts:
        print(f"  {model}: {words.get(status, f'exit status {status}')}")
    # The identified model must pass; the analytical one may legitimately fail (that is the point
    # of identifying), so only the former decides the exit status.
    return verdicts[0][1]
