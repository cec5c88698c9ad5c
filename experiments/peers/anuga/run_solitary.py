"""Peer benchmark: ANUGA on the project's solitary-wave run-up case (Synolakis 1987).

Run inside ANUGA's own environment (see install.sh / run.sh), never the project venv:

    output/peers/anuga-venv/bin/python experiments/peers/anuga/run_solitary.py \
        --dx-divisors 10 20 40 --json output/peers/anuga_solitary.json

The case is the one of ``swe.runup.solitary_case`` (which needs JAX, so its few formulas
are restated here): still-water depth d = 1 m offshore, a plane beach of slope 1:``cot`` whose toe is
at x = d cot and whose shoreline is at x = 0, dry land up to x0 = -(3 R cot + 1) with R Synolakis'
run-up, and a solitary wave of height H centred at x_c = d cot + arccosh(sqrt(20)) / k,
k = sqrt(3H / (4 d^3)), with elevation H sech^2(k (x - x_c)) and velocity -sqrt(g/d) times that
elevation, travelling shoreward. The channel ends 2.5 half-lengths beyond x_c, duration
1.6 (x_c / sqrt(g d) + 2 cot sqrt(d/g)), no friction.

ANUGA is 2D on triangles, so the transect becomes a strip ``--width-cells`` squares wide with
reflective side walls and a reflective landward end; the seaward end is ANUGA's
Flather_external_stage_zero_velocity_boundary (a radiating condition, as the project's "open" edge).
The mesh is ANUGA's rectangular_cross: squares of side dx (the project's grid spacing, the same
number of squares along the channel as the project has cells) each cut by both diagonals into four
triangles, so 4 nx ny triangles. Elevation is set at the mesh vertices (exact for the piecewise-linear
bed), stage and momenta at the triangle centroids.

Run-up is measured as the project measures it: the largest stage reached over time at each triangle
centroid (tracked by a fractional-step operator after every ANUGA time step, initial state included),
taken over the centroids landward of the toe whose greatest depth exceeded the wet threshold
(default 1e-4 m, the project's dry-cell depth). Wall time is that of the evolve loop only
(mesh and domain build and initial conditions timed separately), no SWW output.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path

import anuga
import numpy as np

GRAVITY = 9.81
DEPTH = 1.0


def synolakis(height: float, cotangent: float) -> float:
    """Synolakis (1987) run-up (m) of a non-breaking solitary wave: R/d = 2.831 sqrt(cot beta) (H/d)^(5/4)."""
    return DEPTH * 2.831 * math.sqrt(cotangent) * (height / DEPTH) ** 1.25


def case_geometry(height: float, cotangent: float, dx: float) -> dict:
    """Channel extent, wave parameters and duration of the solitary-wave case on a grid of ``dx`` (m)."""
    decay = math.sqrt(3.0 * height / (4.0 * DEPTH**3))
    toe = DEPTH * cotangent
    half_length = math.acosh(math.sqrt(20.0)) / decay
    centre = toe + half_length
    x0 = -(3.0 * synolakis(height, cotangent) * cotangent + 1.0)
    length = centre + 2.5 * half_length - x0
    nx = round(length / dx)
    duration = (centre / math.sqrt(GRAVITY * DEPTH) + 2.0 * cotangent * math.sqrt(DEPTH / GRAVITY)) * 1.6
    return {"decay": decay, "toe": toe, "centre": centre, "x0": x0, "nx": nx, "duration": duration}


class RunupTracker(anuga.Operator):
    """A fractional-step operator keeping, per centroid, the highest stage reached so far.

    ANUGA applies it after every time step; ``highest`` starts from the initial stage and ``seconds``
    is the time spent in it (part of the evolve loop's wall time).
    """

    def __init__(self, domain):
        super().__init__(domain, description="highest stage per centroid", label="runup_tracker")
        self.highest = self.stage_c.copy()
        self.seconds = 0.0

    def __call__(self):
        started = time.perf_counter()
        np.maximum(self.highest, self.stage_c, out=self.highest)
        self.seconds += time.perf_counter() - started

    def statistics(self):
        return self.description

    def timestepping_statistics(self):
        return self.description


def run_one(
    height: float, cotangent: float, divisor: int, width_cells: int, wet_depth: float, algorithm: str | None
) -> dict:
    """Build and run one ANUGA solitary-wave run-up at dx = d / ``divisor``; return its metrics.

    ``algorithm`` None keeps the flow algorithm a new ANUGA domain has.
    """
    dx = DEPTH / divisor
    geometry = case_geometry(height, cotangent, dx)
    nx, x0, toe, centre, decay = (geometry[k] for k in ("nx", "x0", "toe", "centre", "decay"))

    built = time.perf_counter()
    domain = anuga.rectangular_cross_domain(nx, width_cells, len1=nx * dx, len2=width_cells * dx, origin=(x0, 0.0))
    if algorithm is not None:
        domain.set_flow_algorithm(algorithm)
    domain.set_store(False)
    domain.set_quantity("elevation", lambda x, y: np.maximum(-x / cotangent, -DEPTH))
    domain.set_quantity("friction", 0.0)
    xc = domain.centroid_coordinates[:, 0]
    bed = domain.quantities["elevation"].centroid_values.copy()
    wave = height / np.cosh(decay * (xc - centre)) ** 2
    stage = np.maximum(wave, bed)
    momentum = -math.sqrt(GRAVITY / DEPTH) * wave * (stage - bed)
    domain.set_quantity("stage", numeric=stage, location="centroids")
    domain.set_quantity("xmomentum", numeric=momentum, location="centroids")
    domain.set_quantity("ymomentum", 0.0)
    wall = anuga.Reflective_boundary(domain)
    domain.set_boundary(
        {
            "left": wall,
            "top": wall,
            "bottom": wall,
            "right": anuga.Flather_external_stage_zero_velocity_boundary(domain, lambda t: 0.0),
        }
    )
    tracker = RunupTracker(domain)
    build_s = time.perf_counter() - built

    steps = 0
    started = time.perf_counter()
    for _ in domain.evolve(yieldstep=geometry["duration"], finaltime=geometry["duration"]):
        steps += domain.number_of_steps
    evolve_s = time.perf_counter() - started

    highest = tracker.highest
    beach = xc < toe

    def run_up_at(threshold):
        return float(highest[(highest > bed + threshold) & beach].max())

    run_up = run_up_at(wet_depth)
    expected = synolakis(height, cotangent)
    final_stage = domain.quantities["stage"].centroid_values
    return {
        "dx_over_depth": dx / DEPTH,
        "dx_divisor": divisor,
        "squares_along": nx,
        "squares_across": width_cells,
        "triangles": int(domain.number_of_triangles),
        "flow_algorithm": domain.get_flow_algorithm(),
        "cfl": float(domain.get_cfl()),
        "timestepping_method": domain.get_timestepping_method(),
        "duration_s": geometry["duration"],
        "final_time_s": float(domain.get_time()),
        "steps": steps,
        "build_s": build_s,
        "evolve_wall_s": evolve_s,
        "tracker_s": tracker.seconds,
        "wet_depth_m": wet_depth,
        "run_up": run_up,
        "run_up_by_wet_depth": {f"{t:.0e}": run_up_at(t) for t in (1e-6, 1e-5, 1e-4, 1e-3, 1e-2)},
        "run_up_over_depth": run_up / DEPTH,
        "synolakis": expected,
        "relative_error": run_up / expected - 1.0,
        "max_abs_ymomentum_final": float(np.abs(domain.quantities["ymomentum"].centroid_values).max()),
        "finite": bool(np.isfinite(final_stage).all()),
    }


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dx-divisors", type=int, nargs="+", default=(10, 20, 40), help="dx = d / N (10 20 40)")
    p.add_argument("--height", type=float, default=0.019, help="wave height H (m), d = 1 m (0.019)")
    p.add_argument("--cotangent", type=float, default=19.85, help="beach slope 1:cot (19.85)")
    p.add_argument("--width-cells", type=int, default=3, help="squares across the strip (3)")
    p.add_argument("--wet-depth", type=float, default=1e-4, help="wet threshold on the greatest depth, m")
    p.add_argument("--flow-algorithm", default=None, help="ANUGA flow algorithm (default: ANUGA's own)")
    p.add_argument("--json", type=Path, default=None, help="write the metrics JSON here")
    return p.parse_args(argv)


def main(argv=None) -> dict:
    args = parse_args(argv)
    runs = []
    print(f"ANUGA {anuga.__version__}, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}")
    print("| dx/d | algorithm | triangles | steps | build (s) | evolve (s) | R/d | Synolakis R/d | error |")
    print("| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for divisor in args.dx_divisors:
        entry = run_one(args.height, args.cotangent, divisor, args.width_cells, args.wet_depth, args.flow_algorithm)
        runs.append(entry)
        print(
            f"| 1/{divisor} | {entry['flow_algorithm']} | {entry['triangles']} | {entry['steps']} | {entry['build_s']:.2f} | "
            f"{entry['evolve_wall_s']:.2f} | {entry['run_up_over_depth']:.4f} | {entry['synolakis']:.4f} | "
            f"{100 * entry['relative_error']:+.1f} % |",
            flush=True,
        )
    out = {
        "peer": "anuga",
        "anuga_version": anuga.__version__,
        "case": {"height_over_depth": args.height / DEPTH, "cotangent": args.cotangent, "depth_m": DEPTH},
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
        "python": platform.python_version(),
        "machine": platform.machine(),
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
