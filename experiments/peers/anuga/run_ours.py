"""The project's ``swe`` on the solitary-wave run-up case, for wall time beside ANUGA (run_solitary.py).

Run with the project venv from the repository root:

    .venv/bin/python experiments/peers/anuga/run_ours.py --dx-divisors 10 20 40 \
        --json output/peers/swe_solitary.json

Each spacing is ``swe.runup.measure`` (run-up by the highest wet shoreline elevation,
dry-cell depth 1e-4 m, float32; wall time best of 3 with the jit compile excluded) at the Courant
number ``--courant`` (0.5, the setting of the run-up figures in docs/accuracy.md), preceded by one
timed first call of ``simulate`` on a fresh case, which includes tracing and compiling.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import jax

from swe import simulate
from swe.runup import DEPTH, measure, solitary_case


def first_call_seconds(height: float, cotangent: float, dx: float, courant: float) -> float:
    """Wall time (s) of the first ``simulate`` call of a case: trace, compile and run."""
    config, params, state, steps, _ = solitary_case(height, cotangent, dx, courant)
    started = time.perf_counter()
    jax.block_until_ready(simulate(config, params, state, steps))
    return time.perf_counter() - started


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dx-divisors", type=int, nargs="+", default=(10, 20, 40), help="dx = d / N (10 20 40)")
    p.add_argument("--height", type=float, default=0.019, help="wave height H (m), d = 1 m (0.019)")
    p.add_argument("--cotangent", type=float, default=19.85, help="beach slope 1:cot (19.85)")
    p.add_argument("--courant", type=float, default=0.5, help="fraction of the stable time step (0.5)")
    p.add_argument("--json", type=Path, default=None, help="write the metrics JSON here")
    return p.parse_args(argv)


def main(argv=None) -> dict:
    args = parse_args(argv)
    runs = []
    print(f"swe on {jax.default_backend()}, Courant {args.courant}")
    print("| dx/d | cells | steps | first call, compile included (s) | best of 3, compile excluded (s) | R/d | error |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for divisor in args.dx_divisors:
        dx = DEPTH / divisor
        first = first_call_seconds(args.height, args.cotangent, dx, args.courant)
        entry = measure(args.height, args.cotangent, dx, args.courant)
        entry["dx_divisor"] = divisor
        entry["first_call_s"] = first
        runs.append(entry)
        print(
            f"| 1/{divisor} | {entry['cells']} | {entry['steps']} | {first:.2f} | {entry['wall_s']:.3f} | "
            f"{entry['run_up'] / DEPTH:.4f} | {100 * entry['relative_error']:+.1f} % |",
            flush=True,
        )
    out = {
        "code": "swe",
        "jax_version": jax.__version__,
        "backend": jax.default_backend(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg(),
        "runs": runs,
    }
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
        print(f"wrote {args.json}")
    return out


if __name__ == "__main__":
    main()
