"""Still water in an open tank: does the stabilized ISPH pressure settle on rho g (H - y)?

    python -m experiments.hydrostatic [--dim 2|3] [--spacing 0.025] [--depth 0.5] [--time 2.0]
                                      [--out output/hydrostatic] [--json PATH] [--relaxation ALPHA]
                                      [--free-surface held|deficit]

Runs sphjax.scenes.hydrostatic_tank with sphjax.simulate (progress bar), writes snapshots every
``--snapshot-interval`` seconds (rounded to whole chunks) to OUT/run.h5 (+ run.xdmf for ParaView), a PNG of the final state
(particles coloured by pressure and by the error against the hydrostatic pressure, and pressure
against depth), prints a summary and with --json writes the metrics (keys in
docs/output.md, "Particle runs"):

* pressure_rms_error: RMS of p - rho g (H - y) over fluid particles deeper than 3 spacings, / (rho g H);
* density_deviation: mean and max |rho - rho0| / rho0 of the summation density of the final state over
  interior fluid particles (those not on the free surface); density_deviation_deep the same over the
  particles of the pressure metric (deeper than 3 spacings);
* particles_left_tank: fluid particles outside the tank (beyond a side wall or below the floor);
* kinetic_energy: fluid kinetic energy (J, per metre of depth in 2D) after every chunk: first, last, max
  (``sphjax.scenes.hydrostatic_metrics``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import jax
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import sphjax
from sphjax import scenes
from sphjax.io import RunWriter


def parse_args(argv=None):
    parser = argparse.ArgumentParser(prog="python -m experiments.hydrostatic", description=__doc__.split("\n")[0])
    parser.add_argument("--dim", type=int, choices=(2, 3), default=2)
    parser.add_argument("--spacing", type=float, default=0.025, help="particle spacing dx (m)")
    parser.add_argument("--depth", type=float, default=0.5, help="water depth H (m)")
    parser.add_argument("--width", type=float, default=None, help="tank width (m); default = depth")
    parser.add_argument("--time", type=float, default=2.0, help="physical time to simulate (s)")
    parser.add_argument("--relaxation", type=float, default=sphjax.DEFAULT_RELAXATION, help="alpha of Asai et al.")
    parser.add_argument("--cfl", type=float, default=0.2, help="dt = cfl h / sqrt(g H)")
    parser.add_argument("--snapshot-interval", type=float, default=0.1, help="seconds between HDF5 snapshots")
    parser.add_argument(
        "--free-surface",
        choices=sphjax.FREE_SURFACE_CONDITIONS,
        default="held",
        help="free-surface condition of the pressure solve (ISPHConfig.free_surface)",
    )
    parser.add_argument("--out", type=Path, default=Path("output/hydrostatic"))
    parser.add_argument("--json", type=Path, default=None, help="write the metrics here")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    for name in ("spacing", "depth", "time", "cfl", "snapshot_interval"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            parser.error(f"--{name.replace('_', '-')}: must be > 0, got {value}")
    if not args.depth >= 4 * args.spacing:
        parser.error(
            f"--depth: must be at least 4 spacings ({4 * args.spacing:g} m) so that the pressure metric has "
            f"particles deeper than 3 spacings, got {args.depth}"
        )
    if args.width is not None and not args.width > 0:
        parser.error(f"--width: must be > 0, got {args.width}")
    if not 0.0 <= args.relaxation <= 1.0:
        parser.error(f"--relaxation: alpha must lie in [0, 1], got {args.relaxation}")
    return args


def plot(state, params, config, depth: float, width: float, path: Path) -> None:
    particles = state.particles
    position = np.asarray(particles.position, dtype=np.float64)
    pressure = np.asarray(particles.pressure, dtype=np.float64)
    fluid = np.asarray(particles.is_fluid)
    wall = np.asarray(particles.is_wall)
    rho0, g = float(params.density), float(-np.asarray(params.gravity)[-1])
    dx = config.spacing
    if config.dim == 3:  # the plane through the tank's middle
        middle = np.abs(position[:, 1] - width / 2) <= 0.5 * dx + 1e-9
        fluid_slice, wall_slice = fluid & middle, wall & middle
    else:
        fluid_slice, wall_slice = fluid, wall
    x, y = position[:, 0], position[:, -1]
    expected = rho0 * g * (depth - y)
    figure, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    size = max(2.0, 3000.0 / max(1, fluid_slice.sum()))
    for ax, values, label, cmap in (
        (axes[0], pressure, "pressure (Pa)", "viridis"),
        (axes[1], (pressure - expected) / (rho0 * g * depth), "(p - rho g (H - y)) / rho g H", "coolwarm"),
    ):
        ax.scatter(x[wall_slice], y[wall_slice], s=size, c="0.7", marker="s", linewidths=0)
        shown = values[fluid_slice]
        limit = np.max(np.abs(shown)) if cmap == "coolwarm" else None
        points = ax.scatter(
            x[fluid_slice],
            y[fluid_slice],
            s=size,
            c=shown,
            cmap=cmap,
            marker="s",
            linewidths=0,
            vmin=-limit if limit else None,
            vmax=limit,
        )
        figure.colorbar(points, ax=ax, label=label)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("height (m)")
    axes[0].set_title(f"pressure at t = {float(state.time):.2f} s")
    axes[1].set_title("error against hydrostatic pressure")
    ax = axes[2]
    ax.plot(depth - y[fluid], pressure[fluid], ".", ms=3, label="particles")
    line = np.linspace(0.0, depth, 50)
    ax.plot(line, rho0 * g * line, "k-", lw=1, label="rho g (H - y)")
    ax.axvline(3 * dx, color="0.5", ls=":", lw=1, label="3 dx (metric starts)")
    ax.set_xlabel("depth H - y (m)")
    ax.set_ylabel("pressure (Pa)")
    ax.set_title("pressure against depth")
    ax.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main(argv=None) -> dict:
    started = time.perf_counter()
    args = parse_args(argv)
    width = args.depth if args.width is None else args.width
    scene = scenes.hydrostatic_tank(
        dim=args.dim,
        spacing=args.spacing,
        depth=args.depth,
        width=width,
        relaxation=args.relaxation,
        cfl=args.cfl,
        free_surface=args.free_surface,
    )
    config, params = scene.config, scene.params
    chunk = max(1, round(0.05 / config.dt))  # kinetic energy sampled every ~0.05 s
    # snapshots every whole number of chunks nearest the requested interval
    interval = max(1, round(args.snapshot_interval / (chunk * config.dt))) * chunk * config.dt
    steps = chunk * math.ceil(args.time / config.dt / chunk)
    particles = int(np.asarray(scene.state.particles.active).sum())
    fluid_particles = int(np.asarray(scene.state.particles.is_fluid).sum())
    args.out.mkdir(parents=True, exist_ok=True)
    h5_path = args.out / "run.h5"
    energy: list[tuple[float, float]] = []
    description = {"name": "hydrostatic_tank", "dim": args.dim, "cfl": args.cfl, "free_surface": args.free_surface, **scene.description}
    print(
        f"hydrostatic tank {args.dim}D: H = {args.depth} m, width {width} m, dx = {args.spacing} m, "
        f"{particles} particles ({fluid_particles} fluid), dt = {config.dt:.4g} s, {steps} steps, alpha = {args.relaxation}"
    )
    with RunWriter(h5_path, config, params, description, interval=interval) as writer:
        writer.snapshot(scene.state)

        def callback(state, diagnostics):
            writer.snapshot(state)
            energy.append((float(state.time), scenes.kinetic_energy(state, params, config)))

        simulate_started = time.perf_counter()
        state, config, history = sphjax.simulate(
            scene.state, params, config, steps=steps, chunk=chunk, callback=callback, progress=not args.no_progress
        )
        simulate_time = time.perf_counter() - simulate_started
        writer.snapshot(state, force=True)
        writer.diagnostics(history, config=config)
    metrics = scenes.hydrostatic_metrics(state, params, config, args.depth, width, energy)
    png = args.out / "hydrostatic.png"
    plot(state, params, config, args.depth, width, png)
    metrics.update(
        {
            "dim": args.dim,
            "spacing": args.spacing,
            "depth": args.depth,
            "width": width,
            "relaxation": args.relaxation,
            "free_surface": args.free_surface,
            "dt": config.dt,
            "time": float(state.time),
            "steps": steps,
            "particles": particles,
            "fluid_particles": fluid_particles,
            "ppe_iterations_mean": float(np.mean(history["ppe_iterations"])),
            "ppe_iterations_max": int(np.max(history["ppe_iterations"])),
            "ppe_unconverged_steps": int(np.sum(~history["ppe_converged"].astype(bool))),
            "simulate_time_s": simulate_time,
            "device": str(jax.devices()[0]),
            "files": {"hdf5": str(h5_path), "xdmf": str(h5_path.with_suffix(".xdmf")), "png": str(png)},
        }
    )
    metrics["wall_time_s"] = time.perf_counter() - started
    ke = metrics["kinetic_energy"]
    density = metrics["density_deviation"]
    print(
        "\n".join(
            [
                f"  simulated {metrics['time']:.3f} s in {steps} steps; simulate {simulate_time:.1f} s, "
                f"whole run {metrics['wall_time_s']:.1f} s",
                f"  pressure RMS error (deeper than 3 dx, / rho g H): {metrics['pressure_rms_error']:.4f} "
                f"(max {metrics['pressure_max_error']:.4f}, mean {metrics['pressure_mean_error']:+.4f}, "
                f"{metrics['pressure_error_particles']} particles)",
                f"  density deviation |rho - rho0| / rho0, interior: mean {density['mean']:.2e}, max {density['max']:.2e}; "
                f"deeper than 3 dx: mean {metrics['density_deviation_deep']['mean']:.2e}, "
                f"max {metrics['density_deviation_deep']['max']:.2e}",
                f"  fluid particles outside the tank: {metrics['particles_left_tank']}",
                f"  kinetic energy (J{'/m' if args.dim == 2 else ''}): first {ke['first']:.3g}, max {ke['max']:.3g} "
                f"at t = {ke['time_of_max']:.2f} s, last {ke['last']:.3g}",
                f"  PPE iterations: mean {metrics['ppe_iterations_mean']:.1f}, max {metrics['ppe_iterations_max']}, "
                f"unconverged steps {metrics['ppe_unconverged_steps']}",
                f"  wrote {h5_path} (+ .xdmf, {writer.snapshot_count} snapshots) and {png}",
            ]
        )
    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(metrics, indent=2) + "\n")
        print(f"  metrics in {args.json}")
    return metrics


if __name__ == "__main__":
    main()
