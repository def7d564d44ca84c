"""Simulator throughput: a 1 h field test at 1 kHz (3.6 M samples) of the dsn34 velocity loop.

Prints the simulation time, the time to write the native log and its size, and the
process's peak resident memory. Run: ``.venv/bin/python bench/bench_simulate.py [--write]``.
"""
from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

from antid.analytical.antennas import load_antenna
from antid.simulate import simulate_test, write_test


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=3600.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--write", action="store_true", help="also write the native log (zstd)")
    args = ap.parse_args()
    cfg = load_antenna("dsn34")
    t = time.perf_counter()
    test = simulate_test(cfg, duration_s=args.duration, rate_hz=args.rate, excitation="white_noise")
    t_sim = time.perf_counter() - t
    print(f"simulate: {test.n_samples} samples, {test.discrete.nstates} states: {t_sim:.2f} s "
          f"({test.n_samples / t_sim / 1e6:.2f} M samples/s)")
    if args.write:
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / "bench.mcap"
            t = time.perf_counter()
            write_test(test, path)
            print(f"write_test (native, zstd): {time.perf_counter() - t:.2f} s, {path.stat().st_size / 1e6:.1f} MB")
    print(f"peak RSS: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
