"""``antid simulate``: a simulated field test of an antenna axis, written as a field log.

Simulate a field test of the velocity loop of dsn34 or of the antenna in CONFIG.toml:
excitation at the rate command, wind-gust torque, sensor noise and encoder quantisation;
write /<ax>/rate_cmd, /<ax>/encoder, /<ax>/tachometer, /<ax>/current and the antid.test
metadata to an MCAP field log. An antenna of two axes (dsn34-2axis) records both, the
structure coupling them; --excite chooses the rate commands that carry the excitation.
"""
from __future__ import annotations

import argparse
import os

from antid.errors import AntidError
from antid.fieldtest import (
    DEFAULT_AMPLITUDE,
    DEFAULT_BAND,
    DEFAULT_ENCODER_BITS,
    DEFAULT_WIND_RMS,
    EXCITE,
    KINDS,
    SensorNoise,
)
from antid_cli import add_command
from antid_cli.paths import check_outputs
from antid_cli.progress import progress_bar
from fieldlogs.progress import scaled

_DEFAULT_NOISE = SensorNoise()
_NOISE_KEYS = {"encoder": "encoder_rad", "tachometer": "tachometer_rad_s", "current": "current_a"}


def register(subparsers) -> None:
    p = add_command(
        subparsers, "simulate", run, antenna=True,
        help="simulate a field test of an axis's velocity loop and write it as a field log",
        description=__doc__.partition("\n\n")[2])
    p.add_argument("-o", "--output", required=True, metavar="LOG.mcap", help="field log to write")
    p.add_argument("--excitation", choices=KINDS, default="white_noise", help="test signal (default white_noise)")
    p.add_argument("--excite", choices=EXCITE, default="both",
                   help="the axes whose rate command carries it, the other's held at 0 (default both: every axis "
                        "of the antenna, each its own realisation)")
    p.add_argument("--duration", type=float, default=300.0, metavar="S", help="test length in s (default 300)")
    p.add_argument("--rate", type=float, metavar="HZ", help="log sample rate (default: the antenna's, 200 for dsn34)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="random seed (default 0)")
    p.add_argument("--amplitude", type=float, metavar="A",
                   help="rate-command amplitude in rad/s: RMS for white_noise/multisine, peak for chirp/prbs "
                        f"(default {DEFAULT_AMPLITUDE:g})")
    p.add_argument("--band", metavar="LO,HI", help="excitation band in Hz (default {:g},{:g})".format(*DEFAULT_BAND))
    p.add_argument("--noise", metavar="SPEC",
                   help="sensor noise std: 'none' or any of encoder=RAD,tachometer=RAD_S,current=A "
                        f"(default encoder={_DEFAULT_NOISE.encoder_rad:g},"
                        f"tachometer={_DEFAULT_NOISE.tachometer_rad_s:g},current={_DEFAULT_NOISE.current_a:g})")
    p.add_argument("--encoder-bits", metavar="B",
                   help=f"encoder resolution 2*pi/2^B (default {DEFAULT_ENCODER_BITS}; 'none': no quantisation)")
    p.add_argument("--wind", type=float, metavar="RMS",
                   help=f"wind-gust torque RMS in N·m (default {DEFAULT_WIND_RMS:g}; 0: none)")
    p.add_argument("--ros2", action="store_true",
                   help="write ROS 2 messages (/joint_states JointState + Float64 rate command)")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd", help="chunk compression")


def _parse_band(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in text.split(","))
    except ValueError:
        raise AntidError(f"--band must be LO,HI in Hz, got {text!r}") from None
    return lo, hi


def _parse_noise(text: str) -> SensorNoise:
    if text.strip().lower() in ("none", "0"):
        return SensorNoise(0.0, 0.0, 0.0)
    values = {}
    for item in text.split(","):
        key, sep, value = item.partition("=")
        if not sep or key.strip() not in _NOISE_KEYS:
            raise AntidError(f"--noise must be 'none' or KEY=VALUE with KEY in {', '.join(_NOISE_KEYS)}; got {item!r}")
        try:
            values[_NOISE_KEYS[key.strip()]] = float(value)
        except ValueError:
            raise AntidError(f"--noise {key.strip()} must be a number, got {value!r}") from None
    return SensorNoise(**values)


def _parse_bits(text: str) -> int | None:
    if text.strip().lower() == "none":
        return None
    try:
        return int(text)
    except ValueError:
        raise AntidError(f"--encoder-bits must be an integer or 'none', got {text!r}") from None


def run(args: argparse.Namespace) -> int:
    from antid.analytical.antennas import load_antenna
    from antid.simulate import simulate_test, write_test

    check_outputs([args.output], [args.antenna])
    options = dict(excitation=args.excitation, excite=args.excite, duration_s=args.duration, rate_hz=args.rate,
                   seed=args.seed)
    # the options left out keep simulate_test's defaults
    optional = {"amplitude": float, "band": _parse_band, "noise": _parse_noise, "encoder_bits": _parse_bits,
                "wind": float}
    options.update({name: parse(getattr(args, name)) for name, parse in optional.items()
                    if getattr(args, name) is not None})
    cfg = load_antenna(args.antenna)
    bar = progress_bar()
    test = simulate_test(cfg, progress=scaled(bar, 0.0, 0.5), **options)
    write_test(test, args.output, compression=args.compression, ros2=args.ros2, progress=scaled(bar, 0.5, 1.0))
    exc = test.excitation
    kind = "peak" if exc.kind in ("chirp", "prbs") else "RMS"
    size = os.path.getsize(args.output)
    axes = test.axis if len(test.axes) == 1 else f"{' and '.join(test.axes)} (excited: {', '.join(test.excited)})"
    commands = "the rate command" + ("s" if len(test.excited) > 1 else "")
    print(f"Simulated a {test.duration_s:g} s velocity-loop test of {test.antenna} {axes}: "
          f"{exc.kind} at {commands} ({exc.amplitude:g} rad/s {kind}, {exc.f_lo:g}-{exc.f_hi:g} Hz), "
          f"{test.n_samples} samples at {test.rate_hz:g} Hz, seed {test.metadata['seed']}; wrote {args.output} "
          f"({size / 1e6:.2f} MB, {'ROS 2' if args.ros2 else 'native'}, {args.compression}).")
    return 0
