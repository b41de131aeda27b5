#!/usr/bin/env bash
# Creates the Python venv with the reference implementations (numpy, scipy, trimesh,
# pymeshlab) that the comparison tests and benchmarks use. Installs the Debian libraries
# pymeshlab needs when it cannot be imported (fresh machines).
set -euo pipefail
venv=${1:-.venv}
here=$(cd "$(dirname "$0")" && pwd)
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$here/requirements.txt"
if ! "$venv/bin/python" -c 'import pymeshlab' 2>/dev/null; then
    echo "setup-venv: pymeshlab does not import; installing the system libraries it needs" >&2
    if command -v apt-get >/dev/null; then
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libgl1 libglu1-mesa libgomp1 libglib2.0-0 >/dev/null
    fi
    "$venv/bin/python" -c 'import pymeshlab'
fi
"$venv/bin/python" -c 'import numpy, scipy, trimesh, pymeshlab; print("setup-venv: numpy", numpy.__version__, "trimesh", trimesh.__version__, "pymeshlab ok")'
