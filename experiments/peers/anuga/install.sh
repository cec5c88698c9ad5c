#!/usr/bin/env bash
# Install ANUGA 4.2.0 into its own virtual environment (not a project dependency).
#   usage: experiments/peers/anuga/install.sh [VENV_DIR]
# Default VENV_DIR: <repo>/output/peers/anuga-venv (ignored by git via output/).
# ANUGA 4.2.0 ships a cp311 manylinux wheel (compiled kernels, OpenMP), so no compiler is needed;
# its dependencies are pinned by constraints.txt to the set it was tested with.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../../.." && pwd)"
VENV="${1:-$ROOT/output/peers/anuga-venv}"
PY="${PYTHON:-python3.11}"
if ! command -v "$PY" >/dev/null 2>&1; then PY=python3; fi
if [ ! -x "$VENV/bin/python" ]; then
  mkdir -p "$(dirname "$VENV")"
  "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --upgrade pip
"$VENV/bin/python" -m pip install -c "$HERE/constraints.txt" "anuga==4.2.0"
# smoke test: the package imports and evolves a one-square domain by one step
"$VENV/bin/python" - <<'PY'
import anuga
domain = anuga.rectangular_cross_domain(1, 1)
domain.set_store(False)
domain.set_quantity("stage", 0.1)
domain.set_boundary({tag: anuga.Reflective_boundary(domain) for tag in ("left", "right", "top", "bottom")})
for _ in domain.evolve(yieldstep=0.01, finaltime=0.01):
    pass
print("anuga", anuga.__version__, "ok, flow algorithm", domain.get_flow_algorithm())
PY
touch "$VENV/.anuga-installed"
