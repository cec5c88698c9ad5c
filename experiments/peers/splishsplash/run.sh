#!/usr/bin/env bash
# Peer benchmark: install pysplishsplash 2.19.0 into its own venv if missing, then run the 2D dam break.
#   usage: experiments/peers/splishsplash/run.sh [DX_DIVISOR] [extra run_dambreak.py options]
# Writes output/peers/splishsplash_dambreak_<DX_DIVISOR>.json (default DX_DIVISOR = 40) and a log beside it.
# Side by side with this code: .venv/bin/python experiments/peers/splishsplash/compare.py
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../../.." && pwd)"
VENV="${SPLISHSPLASH_VENV:-$ROOT/output/peers/splishsplash-venv}"
DIV="${1:-40}"
shift || true
if [ ! -f "$VENV/.splishsplash-installed" ]; then
  "$HERE/install.sh" "$VENV"
fi
OUT="$ROOT/output/peers/splishsplash_dambreak_${DIV}.json"
mkdir -p "$(dirname "$OUT")"
cd "$ROOT"
LD_PRELOAD="$(cat "$VENV/.gldispatch")${LD_PRELOAD:+ $LD_PRELOAD}" \
  "$VENV/bin/python" "$HERE/run_dambreak.py" --dx-divisor "$DIV" --json "$OUT" "$@" \
  2>&1 | tee "${OUT%.json}.log"
