#!/bin/sh
# What the benches need besides the project: the peers bench/bench_mimo.py runs besides antid
# (SLICOT's n4sid through GNU Octave's control package: Debian packages; SIPPY, the dev extra;
# nfoursid, the bench extra), and wrk and curl, the C clients of bench/bench_service.py.
#   sudo bench/setup.sh [PYTHON]        # PYTHON: the project's interpreter, default .venv/bin/python
set -eu
cd "$(dirname "$0")/.."
PY=${1:-.venv/bin/python}
missing=
if ! command -v octave-cli >/dev/null 2>&1 || ! octave-cli --quiet --eval 'pkg load control' >/dev/null 2>&1; then
    missing="octave octave-control"
fi
command -v wrk >/dev/null 2>&1 || missing="$missing wrk"
command -v curl >/dev/null 2>&1 || missing="$missing curl"
if [ -n "$missing" ]; then
    if [ "$(id -u)" -eq 0 ]; then SUDO=; else SUDO=sudo; fi
    $SUDO apt-get update
    # shellcheck disable=SC2086  # one word a package
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $missing
fi
"$PY" -m pip install -e '.[dev,bench]'
octave-cli --quiet --eval 'pkg load control; disp(["octave control ", pkg("describe", "control"){1}.version])'
wrk --version | head -1
