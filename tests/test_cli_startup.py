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
