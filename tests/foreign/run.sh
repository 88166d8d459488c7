#!/usr/bin/env bash
# Other simulators' caches, written by the real program in this run: installs pysplishsplash
# 2.19.0 from PyPI into a venv (${RANKINE_PEERS_VENV:-<repo>/target/peers/venv}) when missing,
# lets SPlisHSPlasH export a small falling block as legacy VTK and partio BGEO
# (tests/data/foreign/make_splishsplash.py, into a scratch folder), and runs the foreign-cache
# tests of `cargo test --release` on those files (RANKINE_FOREIGN_DIR): the same particles from
# every format, mesh volumes within 2 % of the PLY path, damaged files refused by name.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
venv="${RANKINE_PEERS_VENV:-$repo/target/peers/venv}"

if [[ ! -x "$venv/bin/python" ]]; then
    mkdir -p "$(dirname "$venv")"
    python3 -m venv "$venv"
fi
if ! "$venv/bin/python" -c "import importlib.metadata as m, sys; sys.exit(m.version('pySPlisHSPlasH') != '2.19.0')" 2>/dev/null; then
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "pysplishsplash==2.19.0"
fi

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
# The wheel needs the system's libGLdispatch preloaded, even headless. awk reads ldconfig's whole
# output: leaving at the first match closed the pipe under ldconfig, whose SIGPIPE then failed the
# pipeline (pipefail) and the script, at random (seen once in CI, rc 141).
gl="$(ldconfig -p | awk '!found && /libGLdispatch.so.0 /{print $NF; found = 1}')"
LD_PRELOAD="$gl" OMP_NUM_THREADS=2 "$venv/bin/python" "$repo/tests/data/foreign/make_splishsplash.py" "$work" >"$work/splishsplash.log" 2>&1 ||
    { tail -20 "$work/splishsplash.log" >&2; echo "foreign test: SPlisHSPlasH failed" >&2; exit 1; }
ls "$work"
cd "$repo"
RANKINE_FOREIGN_DIR="$work" cargo test --release --test physics foreign_caches
