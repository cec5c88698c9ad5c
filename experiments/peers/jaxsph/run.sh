#!/usr/bin/env bash
# Peer benchmark: install jax-sph 0.1.0 into its own venv if missing, then run the 2D dam break.
#   usage: experiments/peers/jaxsph/run.sh [DX_DIVISOR] [extra run_dambreak.py options]
# Writes output/peers/jaxsph_dambreak_<DX_DIVISOR>.json (default DX_DIVISOR = 40) and a log beside it.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../../.." && pwd)"
VENV="${JAXSPH_VENV:-$ROOT/output/peers/jaxsph-venv}"
DIV="${1:-40}"
shift || true
if [ ! -f "$VENV/.jaxsph-installed" ]; then
  "$HERE/install.sh" "$VENV"
fi
OUT="$ROOT/output/peers/jaxsph_dambreak_${DIV}.json"
mkdir -p "$(dirname "$OUT")"
cd "$ROOT"
"$VENV/bin/python" "$HERE/run_dambreak.py" --dx-divisor "$DIV" --json "$OUT" "$@" \
  2>&1 | tee "${OUT%.json}.log"
