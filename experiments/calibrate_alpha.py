"""Asai et al.'s pre-analysis: calibrate the relaxation coefficient alpha on a still-water tank.

    python -m experiments.calibrate_alpha [--alphas A ...] [--spacing 0.025] [--duration 2.0] [--dim 2]
                                          [--rtol R] [--free-surface held|deficit] [--json PATH]

Water of depth H = 0.5 m stands in an open tank (``sphjax.scenes.hydrostatic_tank``) and is run from
rest for ``--duration`` seconds with each alpha. For each run the script reports

* the hydrostatic pressure error: RMS of p - rho0 g (H - y) over interior fluid particles (more than
  two kernel supports, 2 x 2h, below the nominal surface H; H is the incompressible answer, so a
  water column that has compressed and sunk counts as an error), relative to rho0 g H; averaged over
  the samples (every 0.02 s) in the last quarter of the run ("mean") and at the end ("end");
* the density deviation |rho - rho0| / rho0 of the same particles (summation density), mean and max
  over the particles, each averaged over the last quarter;
* the settled water level (99.5th percentile of fluid heights + dx/2; the exact answer is H);
* the largest fluid speed (spurious currents; the exact answer is 0) and the kinetic energy
  (J, per metre of depth in 2D) at the end;
* wall time, steps, PPE iterations per step, and any failure (``sphjax.SimulationError``, ``ValueError``)
  with its message.

It prints the table and the alpha that minimises the mean pressure error among the runs whose mean
density deviation stays below 1 % (the maximum over particles, set by the layer on the floor, is
printed beside it), next to ``sphjax.DEFAULT_RELAXATION``. The runs and their figures are
``sphjax.studies.run_tank``.
"""

from __future__ import annotations

import argparse
import json

import sphjax
from sphjax.scenes import GRAVITY, hydrostatic_tank
from sphjax.studies import run_tank

ALPHAS = (0.0, 0.001, 0.005, 0.01, 0.02, 0.05, 0.1, 0.5)
DENSITY_LIMIT = 0.01


def choose(rows: list[dict]) -> dict | None:
    """The run with the smallest mean pressure error among those with mean density deviation < 1 %."""
    admissible = [r for r in rows if r.get("ok") and r["density_deviation_mean"] < DENSITY_LIMIT]
    return min(admissible, key=lambda r: r["pressure_error_mean"]) if admissible else None


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--alphas", type=float, nargs="+", default=list(ALPHAS))
    parser.add_argument("--spacing", type=float, default=0.025, help="particle spacing (m); depth is 0.5 m")
    parser.add_argument("--duration", type=float, default=2.0, help="physical time run from rest (s)")
    parser.add_argument("--dim", type=int, default=2, choices=(2, 3))
    parser.add_argument("--rtol", type=float, help="PPE relative tolerance (default: the ISPHConfig default)")
    parser.add_argument(
        "--free-surface",
        choices=sphjax.FREE_SURFACE_CONDITIONS,
        default="held",
        help="free-surface condition of the pressure solve (ISPHConfig.free_surface)",
    )
    parser.add_argument("--json", help="write the table to this JSON file")
    args = parser.parse_args(argv)

    overrides = {"free_surface": args.free_surface}
    if args.rtol is not None:
        overrides["ppe_rtol"] = args.rtol
    first = hydrostatic_tank(dim=args.dim, spacing=args.spacing, **overrides)
    print(
        f"still-water tank {args.dim}D: depth {first.description['depth']} m, width {first.description['width']} m, "
        f"spacing {args.spacing} m, {first.state.particles.capacity} particles "
        f"({first.description['fluid_particles']} fluid), dt {first.config.dt:.4g} s, {args.duration} s from rest, "
        f"PPE rtol {first.config.ppe_rtol:g}, free surface {args.free_surface}"
    )
    print("(wall times on 2 CPU cores shared with other jobs)")
    print(
        f"{'alpha':>7} {'p err mean':>10} {'p err end':>9} {'drho mean':>9} {'drho max':>9} {'max |u|':>9} "
        f"{'KE end':>9} {'level':>6} {'PPE it':>6} {'wall s':>7}  outcome"
    )
    rows = []
    for alpha in args.alphas:
        scene = hydrostatic_tank(dim=args.dim, spacing=args.spacing, relaxation=alpha, **overrides)
        r = run_tank(scene, args.duration)
        r["alpha"] = alpha
        rows.append(r)
        if r["ok"]:
            print(
                f"{alpha:>7g} {r['pressure_error_mean']:>10.4f} {r['pressure_error_end']:>9.4f} "
                f"{r['density_deviation_mean']:>9.2e} {r['density_deviation_max']:>9.2e} {r['max_speed_end']:>9.2e} "
                f"{r['kinetic_energy_end']:>9.2e} {r['level_end']:>6.3f} {r['ppe_iterations_mean']:>6.1f} {r['wall_s']:>7.1f}  "
                + ("ok" if not r["warnings"] else "; ".join(f"{w['count']} {w['category']}" for w in r["warnings"])),
                flush=True,
            )
        else:
            print(
                f"{alpha:>7g} {'—':>10} {'':>9} {'':>9} {'':>9} {'':>9} {'':>9} {'':>6} {'':>6} {r['wall_s']:>7.1f}  "
                f"{r['error']}: {r['message']}",
                flush=True,
            )
    best = choose(rows)
    default = sphjax.DEFAULT_RELAXATION
    if best is None:
        print(f"no alpha kept the mean density deviation below {DENSITY_LIMIT:.0%}")
    else:
        print(
            f"alpha minimising the pressure error with mean density deviation < {DENSITY_LIMIT:.0%}: {best['alpha']:g} "
            f"(pressure error {best['pressure_error_mean']:.4f}); sphjax.DEFAULT_RELAXATION = {default:g}"
        )
        at_default = [r for r in rows if r["alpha"] == default and r.get("ok")]
        if at_default:
            print(
                f"at the default: pressure error {at_default[0]['pressure_error_mean']:.4f}, "
                f"mean density deviation {at_default[0]['density_deviation_mean']:.2e}"
            )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "dim": args.dim,
                    "spacing": args.spacing,
                    "duration": args.duration,
                    "ppe_rtol": first.config.ppe_rtol,
                    "free_surface": args.free_surface,
                    "gravity": GRAVITY,
                    "density_limit": DENSITY_LIMIT,
                    "default_relaxation": default,
                    "best_alpha": None if best is None else best["alpha"],
                    "runs": rows,
                },
                f,
                indent=2,
            )
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
