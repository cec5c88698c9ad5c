#!/usr/bin/env bash
# Install jax-sph 0.1.0 into its own virtual environment (not a project dependency).
#   usage: experiments/peers/jaxsph/install.sh [VENV_DIR]
# Default VENV_DIR: <repo>/output/peers/jaxsph-venv (ignored by git via output/).
# jax-sph 0.1.0 declares Requires-Python <=3.11 (which pip reads as refusing 3.11.x
# past 3.11.0), so pip is told --ignore-requires-python; it pins jax 0.4.29.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../../.." && pwd)"
VENV="${1:-$ROOT/output/peers/jaxsph-venv}"
PY="${PYTHON:-python3.11}"
if ! command -v "$PY" >/dev/null 2>&1; then PY=python3; fi
if [ ! -x "$VENV/bin/python" ]; then
  mkdir -p "$(dirname "$VENV")"
  "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --upgrade pip
# 1) its declared dependencies (from the wheel's metadata), resolved normally so that
#    every other package still honours its own Requires-Python;
"$VENV/bin/python" -m pip install -c "$HERE/constraints.txt" \
  "absl-py>=2.1.0" "h5py>=3.9.0" "jax[cpu]==0.4.29" "jaxlib==0.4.29" \
  "jraph>=0.0.6.dev0" "matscipy>=0.8.0" "omegaconf>=2.3.0" "pandas>=2.1.4" \
  "pyvista>=0.42.2"
# 2) jax-sph itself, past its Python cap, without re-resolving dependencies.
"$VENV/bin/python" -m pip install --no-deps --ignore-requires-python "jax-sph==0.1.0"
# smoke test: the package and its neighbour backend import
"$VENV/bin/python" -c "import jax, jax_sph, matscipy, omegaconf; print('jax', jax.__version__, 'jax_sph ok')"
touch "$VENV/.jaxsph-installed"
