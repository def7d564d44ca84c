"""Start-up of the ``antid`` command: ``--help``, ``identify --help`` and ``inspect`` of a small log.

    .venv/bin/python bench/bench_startup.py [-n N]

Each command runs in a fresh interpreter (``python -c "from antid_cli import main; ..."``, what
the ``antid`` console script does), N times (default 7); the best wall time is reported, since
on a shared 2-core machine the others only add the neighbours' load. ``python -c pass`` is
timed the same way: the interpreter's own start-up, the floor no change to antid can go under.
The log for ``inspect``: 4 channels at 200 Hz for 60 s, zstd (``fieldlogs.write_log``).

Targets (issue 20): ``antid --help`` < 0.3 s and ``antid identify --help`` < 0.3 s (a parser
imports argparse and constants only); ``antid inspect`` of a small log < 0.5 s (it needs
numpy, mcap and the codecs, and none of python-control, scipy or matplotlib).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MAIN = "import sys; from antid_cli import main; sys.exit(main())"
T0 = 1_700_000_000_000_000_000


def best_of(argv: list[str], n: int, env: dict[str, str]) -> float:
    """Best wall time (s) of ``n`` fresh runs of ``argv``; each must exit 0."""
    times = []
    for _ in range(n):
        t = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, env=env, cwd=REPO)
        times.append(time.perf_counter() - t)
    return min(times)


def small_log(path: str) -> None:
    import numpy as np

    from fieldlogs import write_log

    rng = np.random.default_rng(0)
    topics = ["/az/rate_cmd", "/az/encoder", "/az/tachometer", "/az/current"]
    write_log(path, {t: (T0, 5_000_000, rng.standard_normal(12_000)) for t in topics},
              {"sample_rate_hz": "200", "input": topics[0], "output": topics[1]}, compression="zstd")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=7, help="runs per command (default 7)")
    args = ap.parse_args()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    with tempfile.TemporaryDirectory() as tmp:
        log = os.path.join(tmp, "small.mcap")
        small_log(log)
        cases = [("python -c pass (floor)", [sys.executable, "-c", "pass"], None),
                 ("antid --help", [sys.executable, "-c", MAIN, "--help"], 0.3),
                 ("antid identify --help", [sys.executable, "-c", MAIN, "identify", "--help"], 0.3),
                 (f"antid inspect small.mcap ({os.path.getsize(log) / 1e6:.1f} MB)",
                  [sys.executable, "-c", MAIN, "inspect", log], 0.5)]
        print(f"best of {args.n} fresh runs, wall time")
        for name, argv, target in cases:
            t = best_of(argv, args.n, env)
            verdict = "" if target is None else f"  target < {target:g} s: {'met' if t < target else 'MISSED'}"
            print(f"  {name:<40} {t:6.3f} s{verdict}")


if __name__ == "__main__":
    main()
