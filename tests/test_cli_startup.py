"""``antid --help`` and ``antid COMMAND --help`` build their parsers without the science stack:
argparse and constants only, the heavy imports wait for ``run()`` (bench/bench_startup.py times it)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from antid_cli import COMMANDS, _command_name

REPO = Path(__file__).resolve().parents[1]
# What a parser never needs: each of these costs 0.1-1.5 s of start-up on the 2-core machine.
HEAVY = ("control", "matplotlib", "scipy", "mcap", "mcap_ros2", "numpy", "zstandard", "lz4", "orjson", "tqdm",
         "fastapi", "pydantic", "sqlalchemy", "service")

_CHILD = """
import json, sys
from antid_cli import main
try:
    status = main(sys.argv[1:])
except SystemExit as exc:
    status = exc.code
print(json.dumps({"status": status, "heavy": sorted({m.split('.')[0] for m in sys.modules} & set(HEAVY))}))
"""


def _run(*argv: str) -> dict:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", f"HEAVY = {HEAVY!r}\n{_CHILD}", *argv], capture_output=True,
                         text=True, check=True, env=env, cwd=REPO).stdout
    return json.loads(out.splitlines()[-1])


def test_help_imports_nothing_heavy():
    result = _run("--help")
    assert result == {"status": 0, "heavy": []}


@pytest.mark.parametrize("command", [_command_name(c) for c in COMMANDS])
def test_command_help_imports_nothing_heavy(command):
    result = _run(command, "--help")
    assert result == {"status": 0, "heavy": []}


def test_identify_imports_only_what_it_uses(tmp_path):
    # scipy.signal and scipy.stats cost 0.7 s of scipy 1.17's import (its docstring decorators),
    # python-control and matplotlib more: identify and its held-out verdict need none of them
    import numpy as np
    from scipy import signal

    from fieldlogs import write_log
    rng = np.random.default_rng(0)
    u = rng.standard_normal(6000)
    b, a = signal.cont2discrete(([40.0], [1, 0.4, 40.0, 0]), 0.01)[:2]   # a 1 Hz mode and an integrator
    y = signal.lfilter(b.ravel(), a, u) + 1e-4 * rng.standard_normal(6000)
    log = tmp_path / "t.mcap"
    write_log(log, {"/u": (0, 10_000_000, u), "/y": (0, 10_000_000, y)},
              metadata={"input": "/u", "output": "/y", "sample_rate_hz": "100"})
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    child = ("import json, sys\nfrom antid_cli import main\nstatus = main(sys.argv[1:])\n"
             "print(json.dumps({'status': status, 'loaded': sorted(m for m in sys.modules if m in "
             "('scipy.signal', 'scipy.stats', 'scipy.interpolate', 'control', 'matplotlib'))}))")
    out = subprocess.run([sys.executable, "-c", child, "identify", str(log), "-o", str(tmp_path / "m.json")],
                         capture_output=True, text=True, check=True, env=env, cwd=REPO).stdout
    assert json.loads(out.splitlines()[-1]) == {"status": 0, "loaded": []}
