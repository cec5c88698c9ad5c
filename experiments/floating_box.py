"""A rectangle B = 2H of half the water's density floating in the ISPH tank, two-way coupled.

    python -m experiments.floating_box [--time 2] [--spacing 0.025] [--density 500] [--tilt-deg 0]
                                       [--out DIR] [--json PATH]

The body starts at its analytic equilibrium draft H / 2 (times density / 500 for other densities), optionally
tilted. Writes the body's trajectory and the water's force on it as HDF5 time series (`body/…` datasets, config
and params as attributes), a PNG of draft, angle and vertical force against time, a snapshot PNG, and with
--json the mean draft over the second half of the run, its error against ρ_b H / ρ_w, and the largest angle.
If a particle leaves the domain or the body's solve fails, the run stops with a message and keeps what it had
written. The run is :func:`coupling.floating.float_rectangle`.
"""

import argparse
import dataclasses
import json
import pathlib
import time

import h5py
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from coupling.floating import WATER_DENSITY, float_rectangle, floating_metrics


def main(argv=None):
    started = time.perf_counter()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time", type=float, default=2.0, help="physical time to simulate [s]")
    parser.add_argument("--spacing", type=float, default=0.025, help="particle spacing [m]")
    parser.add_argument("--density", type=float, default=500.0, help="body density [kg/m^3], below 1000")
    parser.add_argument("--tilt-deg", type=float, default=0.0, help="initial tilt [degrees]")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("output/floating_box"))
    parser.add_argument("--json", type=pathlib.Path, default=None)
    args = parser.parse_args(argv)
    if not 0.0 < args.density < WATER_DENSITY:
        parser.error(f"--density: must lie in (0, {WATER_DENSITY:g}) kg/m^3 for a floating body, got {args.density}")
    if args.time <= 0:
        parser.error(f"--time: must be > 0 s, got {args.time}")

    depth, height = 0.4, 0.1
    run = float_rectangle(
        args.density, spacing=args.spacing, seconds=args.time, tilt_deg=args.tilt_deg, depth=depth, height=height
    )
    config, state, failure, equilibrium = run.config, run.state, run.failure, run.equilibrium_draft
    times, angles, draft, forces = (run.series[name] for name in ("time", "angle", "draft", "fluid_force"))

    args.out.mkdir(parents=True, exist_ok=True)
    with h5py.File(args.out / "floating_box.h5", "w") as f:
        for name, value in dataclasses.asdict(config.fluid).items():
            f.attrs[f"fluid.{name}"] = value
        f.attrs["body_density"] = args.density
        f.attrs["tilt_deg"] = args.tilt_deg
        group = f.create_group("body")
        group["time"] = times
        group["position"] = run.series["position"]
        group["angle"] = angles
        group["draft"] = draft
        group["fluid_force"] = forces
        for dataset, unit in (
            ("time", "s"),
            ("position", "m"),
            ("angle", "rad"),
            ("draft", "m"),
            ("fluid_force", "N/m"),
        ):
            group[dataset].attrs["units"] = unit

    figure, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    axes[0].plot(times, draft * 1e3)
    axes[0].axhline(equilibrium * 1e3, color="k", linestyle="--", label="ρ_b H / ρ_w")
    axes[0].set_ylabel("draft (mm)")
    axes[0].legend()
    axes[1].plot(times, np.degrees(angles))
    axes[1].set_ylabel("angle (°)")
    axes[2].plot(times, forces[:, 1])
    axes[2].axhline(args.density * 9.81 * 0.2 * height, color="k", linestyle="--", label="weight")
    axes[2].set_ylabel("water's vertical force (N/m)")
    axes[2].set_xlabel("t (s)")
    axes[2].legend()
    figure.tight_layout()
    figure.savefig(args.out / "floating_box.png", dpi=100)
    plt.close(figure)

    particles = state.fluid.particles
    position = np.asarray(particles.position)
    kind = np.asarray(particles.kind)
    figure, axis = plt.subplots(figsize=(8, 4))
    axis.scatter(*position[kind == 0].T, s=2, c="tab:blue")
    axis.scatter(*position[kind == 1].T, s=2, c="grey")
    axis.scatter(*position[kind == 2].T, s=2, c="tab:red")
    axis.set_aspect("equal")
    axis.set_title(f"t = {times[-1]:.2f} s")
    figure.savefig(args.out / "snapshot.png", dpi=100)
    plt.close(figure)

    metrics = floating_metrics(run) | {"wall_time_s": time.perf_counter() - started}
    mean_draft = metrics["mean_draft_m"]
    print(
        f"floating box: mean draft {mean_draft * 1e3:.2f} mm vs {equilibrium * 1e3:.2f} mm "
        f"({metrics['draft_error']:+.1%}), max angle {metrics['max_angle_deg']:.2f}°, "
        f"{metrics['steps']} steps, {metrics['particles']} particles, {metrics['wall_time_s']:.1f} s"
    )
    metrics["failure"] = failure
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(metrics, indent=2))
    if failure:
        raise SystemExit(f"floating box stopped: {failure}; the outputs hold the run up to then")


if __name__ == "__main__":
    main()
