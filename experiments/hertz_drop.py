"""Drop a concrete block on a concrete plate (no fluid) and compare the impact with Hertz's analytic solution.

    python -m experiments.hertz_drop [--out DIR] [--json PATH] [--dimension 3] [--spacing 0.05]
                                     [--height 0.02] [--rtol 1e-6] [--x64] [--sweep]

The block's bottom layer of N particles meets the plate together, so the impact is that of a mass m on a spring
N k δ^(3/2) (per metre of depth in 2D: N k δ^(3/2) / dx) at the speed v0 = √(2 g h) gained in the fall:
δ_max = (5 m v0² / (4 N k))^(2/5), F_max = N k δ_max^(3/2), contact time 2.9433 δ_max / v0.  Writes an HDF5
file with the trajectory and force time series, a PNG of indentation and force against time with the analytic
values marked, and with --json the measured and analytic values and their errors.  --sweep instead prints a
table of the errors against the diffrax tolerance and the particle spacing, with wall times. The drop and its
measurement are :func:`coupling.hertz_drop.run_drop`.
"""

import argparse
import json
import pathlib

import jax
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from coupling.hertz_drop import run_drop


def plot(summary, trajectory, path):
    """Indentation and contact force against time around the first impact, Hertz values marked."""
    analytic, measured, dt = summary["analytic"], summary["measured"], summary["dt"]
    times = dt * np.arange(1, len(trajectory.diagnostics.substeps) + 1)
    start = measured["contact_start"]
    window = (times > start - 0.5 * analytic["contact_time"]) & (times < start + 1.5 * analytic["contact_time"])
    milliseconds = 1e3 * (times[window] - start)
    indentation = np.asarray(trajectory.diagnostics.indentation[window, 0])
    force = np.linalg.norm(np.asarray(trajectory.diagnostics.contact_force[window, 0]), axis=-1)
    figure, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    top.plot(milliseconds, 1e6 * indentation, label="computed")
    top.axhline(1e6 * analytic["max_indentation"], color="k", ls="--", label="Hertz δ_max")
    top.set_ylabel("indentation δ [µm]")
    top.set_ylim(bottom=-0.6e6 * analytic["max_indentation"])
    force_unit = "kN/m" if summary["dimension"] == 2 else "kN"
    bottom.plot(milliseconds, 1e-3 * force, label="computed")
    bottom.axhline(1e-3 * analytic["peak_force"], color="k", ls="--", label="Hertz F_max")
    bottom.set_ylabel(f"contact force [{force_unit}]")
    bottom.set_xlabel("time since first contact [ms]")
    for axis in (top, bottom):
        axis.axvline(1e3 * analytic["contact_time"], color="r", ls=":", label="Hertz contact time")
        axis.axvline(0.0, color="gray", lw=0.5)
        axis.legend(loc="lower center", fontsize="small")
    top.set_title(f"{summary['dimension']}D block dropped {summary['height']} m, dx = {summary['spacing']} m")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def sweep(dimension, height):
    """Two markdown tables: finely sampled impacts against the spacing, and impacts inside one 1 ms fluid step
    against the diffrax tolerance."""
    rows = []
    print(
        "| dx [m] | N | δ_max [µm] | T_c [ms] | δ_max err | F_max err | T_c err | δ_max err (g) | F_max err (g) "
        "| T_c err (g) | e − 1 | steps | wall [s] |"
    )
    print("|" + "---|" * 13)
    for spacing in (0.1, 0.05, 0.025):
        summary, _ = run_drop(dimension, spacing, height, 1e-6, progress=False)
        rows.append(summary)
        error, analytic = summary["relative_error"], summary["analytic"]
        print(
            f"| {spacing} | {analytic['contact_particles']} | {1e6 * analytic['max_indentation']:.2f} | "
            f"{1e3 * analytic['contact_time']:.4f} | {error['max_indentation']:+.1e} | {error['peak_force']:+.1e} | "
            f"{error['contact_time']:+.1e} | {error['gravity_max_indentation']:+.1e} | "
            f"{error['gravity_peak_force']:+.1e} | {error['gravity_contact_time']:+.1e} | "
            f"{error['restitution']:+.1e} | {summary['steps']} | {summary['wall_time_s']:.1f} |",
            flush=True,
        )
    print()
    print("| rtol | Δt [ms] | impulse err | energy err | substeps in the impact step | steps | wall [s] |")
    print("|" + "---|" * 7)
    for tolerance in (1e-2, 1e-3, 1e-4, 1e-6, 1e-8):
        summary, _ = run_drop(dimension, 0.05, height, tolerance, dt=1e-3, progress=False)
        rows.append(summary)
        error = summary["relative_error"]
        print(
            f"| {tolerance:.0e} | 1 | {error['contact_impulse']:+.1e} | {error['energy']:+.1e} | "
            f"{summary['measured']['max_substeps_per_step']} | {summary['steps']} | "
            f"{summary['wall_time_s']:.1f} |",
            flush=True,
        )
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("output/hertz_drop"))
    parser.add_argument("--json", type=pathlib.Path, default=None, help="write measured/analytic values here")
    parser.add_argument("--dimension", type=int, default=3, choices=(2, 3))
    parser.add_argument("--spacing", type=float, default=0.05, help="particle spacing dx [m]")
    parser.add_argument("--height", type=float, default=0.02, help="gap between block and plate at release [m]")
    parser.add_argument("--rtol", type=float, default=1e-6, help="diffrax relative tolerance")
    parser.add_argument("--x64", action="store_true", help="compute in float64")
    parser.add_argument("--sweep", action="store_true", help="print the tolerance and spacing table instead")
    args = parser.parse_args(argv)
    if not args.height > 0.0:
        parser.error(f"--height must be > 0 m, got {args.height}")
    if args.x64:
        jax.config.update("jax_enable_x64", True)
    if args.sweep:
        result = {"sweep": sweep(args.dimension, args.height)}
    else:
        args.out.mkdir(parents=True, exist_ok=True)
        result, trajectory = run_drop(args.dimension, args.spacing, args.height, args.rtol, out=args.out)
        plot(result, trajectory, args.out / "hertz_drop.png")
        measured, analytic, error = result["measured"], result["analytic"], result["relative_error"]
        print(
            f"max indentation  {measured['max_indentation']:.6e} m  (Hertz {analytic['max_indentation']:.6e}, "
            f"error {error['max_indentation']:+.2e})"
        )
        print(
            f"peak force       {measured['peak_force']:.6e}    (Hertz {analytic['peak_force']:.6e}, "
            f"error {error['peak_force']:+.2e})"
        )
        print(
            f"contact time     {measured['contact_time']:.6e} s  (Hertz {analytic['contact_time']:.6e}, "
            f"error {error['contact_time']:+.2e})"
        )
        print(
            f"with gravity during contact (1-DOF reference): errors δ_max {error['gravity_max_indentation']:+.2e}, "
            f"F_max {error['gravity_peak_force']:+.2e}, contact time {error['gravity_contact_time']:+.2e}"
        )
        print(f"restitution      {measured['restitution']:.6f}")
        print(
            f"contact impulse  error {error['contact_impulse']:+.2e} against 2 m v0 + m g T_c; "
            f"energy after the bounce {error['energy']:+.2e} of the impact energy"
        )
        print(f"wall time        {result['wall_time_s']:.1f} s for {result['steps']} steps; output in {args.out}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
