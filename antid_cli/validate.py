"""``antid validate LOG.mcap MODEL.json``: is the model consistent with the log? (exit 0 yes, 1 no, 4 cannot tell).

Validate an antid.model/2 model (analytical or identified) on held-out data of a field log:
simulation and prediction fit, innovation whiteness, NIS, measured FRF against the model per
band, per-mode frequency and damping, and a verdict (exit 0 consistent, 1 not, 2 bad input,
4 inconclusive: the log cannot judge the model). Signals come from --input/--output, else
the log's antid.test metadata; the model's own selectors are provenance only, except for a
model of several inputs or outputs, whose channels (comma lists in --input/--output or the
metadata, in the model's order) default to its own selectors; each element of its FRF is
judged, those of inputs the log does not excite are not.
"""
from __future__ import annotations

import argparse
import json

from antid.errors import AntidError
from antid_cli import add_command, add_selector_flags, selector_values
from antid_cli.progress import progress_bar


def register(subparsers) -> None:
    p = add_command(
        subparsers, "validate", run,
        help="compare a model with a field log (FRF, Kalman filter); exit 0 consistent, 1 not, 4 inconclusive",
        description=__doc__.partition("\n\n")[2])
    p.add_argument("log", metavar="LOG.mcap", help="field log")
    p.add_argument("model", metavar="MODEL.json", help="antid.model/2 (or /1) document")
    add_selector_flags(p, "input selector (default: the log's metadata)",
                       "output selector (default: the log's metadata)")
    p.add_argument("--split", type=float, default=0.7, metavar="F",
                   help="fraction of the data for the noise model; the rest validates (default 0.7)")
    p.add_argument("--split-mode", choices=("auto", "tail", "interleaved"), default="auto",
                   help="tail, interleaved blocks, or auto: interleaved for chirp tests (default auto)")
    p.add_argument("--validation-log", metavar="LOG2.mcap",
                   help="validate on this second log of the axis instead (all of LOG trains)")
    p.add_argument("--bands", metavar="LO-HI,...", type=_bands,
                   help="judge these FRF bands (Hz), e.g. 0.1-1,1-3 (default: chosen from the log's excited band "
                        "around the model's and the measured modes)")
    p.add_argument("--plot", metavar="FILE.png", help="write the validation plot")
    p.add_argument("--json", action="store_true", help="print the validation section as JSON instead of the table")


def _bands(text: str) -> list[tuple[float, float]]:
    """``LO-HI,LO-HI`` → [(lo, hi), ...], positive and increasing (argparse reports a bad one)."""
    out = []
    for part in text.split(","):
        try:
            lo, hi = (float(x) for x in part.split("-"))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{part!r} is not a band LO-HI in Hz") from None
        if not 0 < lo < hi:
            raise argparse.ArgumentTypeError(f"band {part!r}: need 0 < LO < HI")
        out.append((lo, hi))
    return out


def _read(path: str, input, output, model):
    """The log's recording of the signals, and the selectors: --input/--output (repeated or comma
    lists), else the log's metadata; a model with several channels defaults to its own selectors."""
    from fieldlogs import parse_selectors, read_metadata, read_signals

    meta = read_metadata(path)
    several = len(model.inputs) > 1 or len(model.outputs) > 1
    ins, outs = parse_selectors(input or meta.get("input"), output or meta.get("output"), where=f"{path}: ")
    if several:
        for given, chans, which in ((input, model.inputs, "inputs"), (output, model.outputs, "outputs")):
            named = parse_selectors(given, None)[0] if given else []
            if named and len(named) != len(chans):
                raise AntidError(f"{path}: {len(named)} {which} named but the model has {len(chans)} {which} "
                                 f"({', '.join(map(str, model.selectors(which)))})")
        # the log's metadata may name another test's channels: the model's own then
        ins = ins if len(ins) == len(model.inputs) else model.selectors("inputs")
        outs = outs if len(outs) == len(model.outputs) else model.selectors("outputs")
        if None in ins or None in outs:
            raise AntidError(f"{path}: the model has a channel without a selector and no --input/--output or "
                             f"antid.test metadata names them; give --input and --output")
        return read_signals(path, [*ins, *outs], constant_ok=ins), ins, outs
    if not ins or not outs:
        missing = "--input" if not ins else "--output"
        raise AntidError(f"{path}: no antid.test metadata names the {missing[2:]} signal; give {missing}")
    if len(ins) > 1 or len(outs) > 1:
        raise AntidError(f"{path}: several inputs/outputs ({', '.join(ins)} -> {', '.join(outs)}) for a model "
                         f"of one input and one output: name one of each")
    return read_signals(path, [ins[0], outs[0]]), ins[0], outs[0]


def _joined(sel) -> str:
    return sel if isinstance(sel, str) else ",".join(sel)


def run(args: argparse.Namespace) -> int:
    from antid.identification.multichannel import measure_modes
    from antid.modeldoc import ModelDocument
    from antid.validation.verdict import EXIT_STATUS, validate
    from antid_cli.paths import check_outputs
    from fieldlogs.progress import scaled

    check_outputs([], [args.log, args.model, *([args.validation_log] if args.validation_log else [])],
                  plots=[args.plot])
    model = ModelDocument.load(args.model)
    rec, inp, out = _read(args.log, *selector_values(args), model)
    val = None
    if args.validation_log:
        val = [_read(args.validation_log, inp, out, model)[0]]
    progress = progress_bar()
    # a second log is independent data: its modes, not those of the log the noise model saw
    measured = measure_modes(val or [rec], inp, out, scaled(progress, 0.0, 0.6))
    report = validate(model, [rec], inp, out, split=args.split, split_mode=args.split_mode,
                      validation_recordings=val, measured_modes=measured, bands=args.bands,
                      progress=scaled(progress, 0.6, 1.0))
    if args.plot:
        from antid.plots import plot_validation

        plot_validation(report, args.plot)
    if args.json:
        from antid.modeldoc import _jsonable

        print(json.dumps(_jsonable(report.to_dict()), indent=2, allow_nan=False))
    else:
        print(f"model {args.model} ({model.kind}, {model.antenna or '?'} {model.axis or ''}) "
              f"on {args.log}: {_joined(inp)} -> {_joined(out)}")
        print(report.table())
    return EXIT_STATUS[report.verdict]
