#!/usr/bin/env bash
# Peer benchmark: install ANUGA 4.2.0 into its own venv if missing, then run the solitary-wave run-up
# (H/d = 0.019, 1:19.85 beach) at dx = d/10, d/20, d/40; then, if the project venv exists, the
# project's swe on the same spacings for wall time alongside.
#   usage: experiments/peers/anuga/run.sh [extra run_solitary.py options]
# Writes output/peers/anuga_solitary.json and output/peers/swe_solitary.json, each with a log beside it.
# Both runs are pinned to one core (taskset -c "${CORES:-0}") and ANUGA to OMP_NUM_THREADS=1 unless set.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../../.." && pwd)"
VENV="${ANUGA_VENV:-$ROOT/output/peers/anuga-venv}"
CORES="${CORES:-0}"
if [ ! -f "$VENV/.anuga-installed" ]; then
  "$HERE/install.sh" "$VENV"
fi
OUT="$ROOT/output/peers/anuga_solitary.json"
mkdir -p "$(dirname "$OUT")"
cd "$ROOT"
OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}" taskset -c "$CORES" "$VENV/bin/python" "$HERE/run_solitary.py" \
  --dx-divisors 10 20 40 --json "$OUT" "$@" 2>&1 | tee "${OUT%.json}.log"
if [ -x "$ROOT/.venv/bin/python" ]; then
  OURS="$ROOT/output/peers/swe_solitary.json"
  taskset -c "$CORES" "$ROOT/.venv/bin/python" "$HERE/run_ours.py" \
    --dx-divisors 10 20 40 --json "$OURS" 2>&1 | tee "${OURS%.json}.log"
fi
