"""A tsunami from an offshore thrust fault into the synthetic ria: ``python -m experiments.okada_bay``.

The default (200 m cells, 30 minutes of tsunami) finishes in about a minute on two CPU cores. Writes
``okada_bay.h5`` (gauges, interface series across the bay, maximum-elevation map), ``max_elevation.png``
and ``gauges.png`` into ``--out`` and, with ``--json PATH``, the run's metrics
(:func:`swe.scenes.bay_metrics`; the scene is :func:`swe.scenes.okada_bay_scene`).
"""

import argparse
import json
import time
from pathlib import Path

import matplotlib
import numpy as np

from swe import GaugeFile, run
from swe.scenes import ARRIVAL_THRESHOLD, GAUGE_NAMES, GAUGE_POINTS, bay_metrics, okada_bay_scene

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def plot_maximum(config, params, state, path: Path):
    """Map of the maximum elevation (m) with the coastline and gauges."""
    grid = config.grid
    depth = np.asarray(params.depth)
    highest = np.asarray(state.maximum_elevation)
    flooded = depth + highest > config.minimum_depth
    shown = np.where(flooded, highest, np.nan)
    extent = [v / 1e3 for v in grid.extent]
    figure, axis = plt.subplots(figsize=(9, 4.8))
    image = axis.imshow(
        shown, origin="lower", extent=extent, cmap="viridis", vmin=0.0, vmax=max(np.nanpercentile(shown, 99.5), 0.1)
    )
    axis.contour(grid.x_centres() / 1e3, grid.y_centres() / 1e3, depth, levels=[0.0], colors="k", linewidths=0.8)
    for (x, y), name in zip(GAUGE_POINTS, GAUGE_NAMES):
        axis.plot(x / 1e3, y / 1e3, "r^", ms=5)
        axis.annotate(name, (x / 1e3, y / 1e3), textcoords="offset points", xytext=(3, 4), fontsize=7, color="r")
    axis.set_xlabel("x (km, east)")
    axis.set_ylabel("y (km, north)")
    axis.set_title("maximum elevation (m); black: coastline")
    figure.colorbar(image, ax=axis, label="m")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def plot_gauges(times, records, path: Path):
    """Elevation (m) at the point gauges against time (min)."""
    figure, axis = plt.subplots(figsize=(8, 4))
    for index, name in enumerate(GAUGE_NAMES):
        axis.plot(times / 60.0, records.point_elevation[:, index], label=name, lw=1.0)
    axis.set_xlabel("time (min)")
    axis.set_ylabel("elevation (m)")
    axis.legend(fontsize=8)
    axis.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("output/okada_bay"), help="output folder")
    parser.add_argument("--json", type=Path, default=None, help="write the metrics to this JSON file")
    parser.add_argument("--cell-size", type=float, default=200.0, help="grid spacing (m)")
    parser.add_argument("--duration", type=float, default=1800.0, help="simulated time (s)")
    parser.add_argument("--slip", type=float, default=5.0, help="fault slip (m)")
    parser.add_argument("--manning", type=float, default=0.025, help="Manning n (s m^-1/3)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    args = parser.parse_args(argv)

    scene = okada_bay_scene(args.cell_size, args.slip, args.manning)
    config, params, state, gauges = scene.config, scene.params, scene.state, scene.gauges
    chunk = gauges.cadence * 60
    steps = int(np.ceil(args.duration / config.time_step / chunk)) * chunk
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    with GaugeFile(
        args.out / "okada_bay.h5", config, gauges, params, extra={"scene": "okada_bay", "fault_slip": args.slip}
    ) as output:
        result = run(
            config,
            params,
            state,
            steps=steps,
            gauges=gauges,
            chunk_steps=chunk,
            output=output,
            progress=not args.no_progress,
            description="okada_bay",
        )
        output.finish(result.state, params)
    wall = time.perf_counter() - started
    result.raise_for_failure()
    metrics = bay_metrics(scene, result, steps, wall)
    plot_maximum(config, params, result.state, args.out / "max_elevation.png")
    plot_gauges(result.times, result.records, args.out / "gauges.png")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(metrics, indent=2))

    print(
        f"okada_bay: {metrics['cells']} cells of {args.cell_size:g} m, {steps} steps of {config.time_step:.3f} s, "
        f"{metrics['simulated_s']:.0f} s simulated in {wall:.1f} s ({metrics['cell_updates_per_s']:.3g} cell updates/s)"
    )
    print(
        f"  initial uplift {metrics['initial_uplift_max_m']:.2f} m; max run-up in the bay {metrics['max_run_up_in_bay_m']:.2f} m; "
        f"{metrics['flooded_land_cells']} land cells flooded; max Courant {result.courant:.2f}"
    )
    for name, gauge in metrics["gauges"].items():
        arrival = "none" if gauge["arrival_s"] is None else f"{gauge['arrival_s'] / 60:.1f} min"
        print(f"  gauge {name:10s}: max {gauge['max_elevation_m']:.2f} m, arrival (> {ARRIVAL_THRESHOLD} m) {arrival}")
    print(
        f"  interface across the bay: max elevation {metrics['interface_max_elevation_m']:.2f} m, "
        f"max speed {metrics['interface_max_speed_m_s']:.2f} m/s"
    )
    print(f"  outputs in {args.out}/: okada_bay.h5, max_elevation.png, gauges.png")
    return metrics


if __name__ == "__main__":
    main()
