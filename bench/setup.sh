#!/bin/sh
# The peers bench/bench_mimo.py runs besides antid: SLICOT's n4sid through GNU Octave's control
# package (Debian packages), SIPPY (the dev extra) and nfoursid (the bench extra).
#   sudo bench/setup.sh [PYTHON]        # PYTHON: the project's interpreter, default .venv/bin/python
set -eu
cd "$(dirname "$0")/.."
PY=${1:-.venv/bin/python}
if ! command -v octave-cli >/dev/null 2>&1 || ! octave-cli --quiet --eval 'pkg load control' >/dev/null 2>&1; then
    if [ "$(id -u)" -eq 0 ]; then SUDO=; else SUDO=sudo; fi
    $SUDO apt-get update
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends octave octave-control
fi
"$PY" -m pip install -e '.[dev,bench]'
octave-cli --quiet --eval 'pkg load control; disp(["octave control ", pkg("describe", "control"){1}.version])'
