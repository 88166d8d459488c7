#!/usr/bin/env bash
# Run the Blender import test (tests/blender/test_import.py) against bpy 5.0.1.
# Creates or reuses a venv at ${RANKINE_BPY_VENV:-<repo>/target/bpy-venv}
# and installs the bpy wheel from PyPI into it when it is missing.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="${RANKINE_BPY_VENV:-$here/../../target/bpy-venv}"
bpy_version="5.0.1"

if [[ ! -x "$venv/bin/python" ]]; then
    if command -v python3.11 >/dev/null 2>&1; then
        base_python=python3.11
    else
        base_python=python3
    fi
    if ! "$base_python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
        echo "run.sh: bpy $bpy_version needs CPython 3.11; $base_python is $("$base_python" --version 2>&1)" >&2
        exit 1
    fi
    mkdir -p "$(dirname "$venv")"
    "$base_python" -m venv "$venv"
fi

if ! "$venv/bin/python" -c "import importlib.metadata as m, sys; sys.exit(m.version('bpy') != '$bpy_version')" 2>/dev/null; then
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "bpy==$bpy_version"
fi

exec "$venv/bin/python" "$here/test_import.py" "$@"
