"""End to end ``antid identify``: a 10-minute 200 Hz log and a 1 kHz × 1 h log, wall time and peak RSS.

    .venv/bin/python bench/bench_e2e.py [-n N] [--skip-hour]

Each log is simulated once (``antid simulate dsn34``: white noise, default wind and sensor
noise, zstd), then ``antid identify LOG -o MODEL.json`` runs in a fresh interpreter (what the
console script does): the 10-minute log N times (default 5, the best wall time reported: on
a shared 2-core machine the others only add the neighbours' load), the hour-long log twice.
Peak RSS is the child's ``ru_maxrss``. Printed beside them: the interpreter's own start, the
import of what ``identify`` needs (``antid.identification.multichannel``, which pulls in
numpy, scipy and the readers), and the decoded arrays of the hour (3.6 M samples × 2 signals
read × 8 bytes) that the memory target is a multiple of.

Targets (issue 20): the 10-minute log < 1 s wall; the hour < 5 s and < 1 GB RSS.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MAIN = "import sys; from antid_cli import main; sys.exit(main())"


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}


def run(argv: list[str]) -> tuple[float, float]:
    """(wall s, peak RSS MB) of one fresh process: its own rusage, by a wrapper that waits for it alone."""
    wrapper = ("import resource, subprocess, sys, time; t = time.perf_counter(); "
               "rc = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL).returncode; "
               "w = time.perf_counter() - t; r = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss; "
               "print(w, r); sys.exit(rc)")
    out = subprocess.run([sys.executable, "-c", wrapper, *argv], capture_output=True, text=True, env=_env(),
                         check=True)
    wall, rss_kb = out.stdout.split()
    return float(wall), float(rss_kb) / 1024


def best(argv: list[str], n: int) -> tuple[float, float]:
    runs = [run(argv) for _ in range(n)]
    return min(w for w, _ in runs), max(r for _, r in runs)


def simulate(path: str, rate: float, seconds: float) -> None:
    subprocess.run([sys.executable, "-c", MAIN, "simulate", "dsn34", "-o", path, "--rate", f"{rate:g}",
                    "--duration", f"{seconds:g}", "--seed", "1"], check=True, env=_env(), stdout=subprocess.DEVNULL)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=5, help="runs of the 10-minute log (default 5)")
    ap.add_argument("--skip-hour", action="store_true", help="only the 10-minute log")
    args = ap.parse_args()
    floor, _ = best([sys.executable, "-c", "pass"], args.n)
    imports, _ = best([sys.executable, "-c", "import antid.identification.multichannel"], args.n)
    print(f"python -c pass {floor:.3f} s; import of the identify path {imports:.3f} s (best of {args.n})")
    if os.environ.get("PYTHONDONTWRITEBYTECODE"):
        # then antid's own modules are compiled from source in every process: ~0.1 s more each run
        print("  note: PYTHONDONTWRITEBYTECODE is set: no bytecode cache, unlike an installed antid")
    base = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        cases = [("10 min at 200 Hz", 200.0, 600.0, args.n, 1.0, None)]
        if not args.skip_hour:
            cases.append(("1 h at 1 kHz", 1000.0, 3600.0, 2, 5.0, 1024.0))
        for name, rate, seconds, n, t_max, rss_max in cases:
            log = os.path.join(tmp, f"{int(rate)}-{int(seconds)}.mcap")
            t = time.perf_counter()
            simulate(log, rate, seconds)
            size = os.path.getsize(log) / 1e6
            wall, rss = best([sys.executable, "-c", MAIN, "identify", log, "-o", os.path.join(tmp, "m.json")], n)
            met = wall < t_max and (rss_max is None or rss < rss_max)
            decoded = 2 * rate * seconds * 8 / 2 ** 20
            base = base or rss         # the short log's RSS: the interpreter, numpy, scipy, the readers
            print(f"  {name:<18} ({size:.0f} MB log, simulated in {time.perf_counter() - t:.0f} s): "
                  f"identify {wall:.2f} s wall, peak RSS {rss:.0f} MB ({(rss - base) / decoded:.1f}x the "
                  f"{decoded:.0f} MB of decoded signals above the short log's); target < {t_max:g} s"
                  + (f", < {rss_max / 1024:g} GB" if rss_max else "") + f": {'met' if met else 'MISSED'}")
    print(f"  (rusage of this bench: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB)")


if __name__ == "__main__":
    main()
