#!/usr/bin/env bash
# Install SPlisHSPlasH's Python bindings (pysplishsplash 2.19.0) into their own virtual
# environment (not a project dependency).
#   usage: experiments/peers/splishsplash/install.sh [VENV_DIR]
# Default VENV_DIR: <repo>/output/peers/splishsplash-venv (ignored by git via output/).
# The wheel's extension links libGL through GLVND and fails to import unless the system
# libGLdispatch.so.0 is preloaded (LD_PRELOAD); on Debian/Ubuntu it comes with the package
# libglvnd0 (apt-get install libglvnd0). SPLISHSPLASH_VERSION overrides the version.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../../.." && pwd)"
VENV="${1:-$ROOT/output/peers/splishsplash-venv}"
VERSION="${SPLISHSPLASH_VERSION:-2.19.0}"
PY="${PYTHON:-python3.11}"
if ! command -v "$PY" >/dev/null 2>&1; then PY=python3; fi

find_gldispatch() {
  local lib
  lib="$(ldconfig -p 2>/dev/null | awk '/libGLdispatch\.so\.0 .*x86-64/ {print $NF; exit}')"
  if [ -z "$lib" ]; then
    for lib in /usr/lib/x86_64-linux-gnu/libGLdispatch.so.0 /lib/x86_64-linux-gnu/libGLdispatch.so.0; do
      [ -e "$lib" ] && break
      lib=""
    done
  fi
  printf '%s' "$lib"
}

GLD="$(find_gldispatch)"
if [ -z "$GLD" ] && command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "libGLdispatch.so.0 not found; installing the Debian package libglvnd0" >&2
  apt-get install -y --no-install-recommends libglvnd0 >&2 || true
  GLD="$(find_gldispatch)"
fi
if [ -z "$GLD" ]; then
  echo "error: libGLdispatch.so.0 not found; pysplishsplash needs it preloaded." >&2
  echo "       install the system package libglvnd0 (Debian/Ubuntu: apt-get install libglvnd0)" >&2
  exit 1
fi

if [ ! -x "$VENV/bin/python" ]; then
  mkdir -p "$(dirname "$VENV")"
  "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --upgrade pip
"$VENV/bin/python" -m pip install "pysplishsplash==$VERSION" numpy
printf '%s\n' "$GLD" > "$VENV/.gldispatch"
# smoke test: the bindings import and the simulator base class is there
LD_PRELOAD="$GLD" "$VENV/bin/python" -c \
  "import numpy, pysplishsplash as sph; from pysplishsplash import Exec; Exec.SimulatorBase; print('pysplishsplash ok, numpy', numpy.__version__)"
touch "$VENV/.splishsplash-installed"
