"""Throughput of the long-wave step: ``python -m experiments.bench_swe``.

Cell updates per second (cells x steps / wall time of a jitted ``lax.scan`` rollout, compile excluded) for
1D transects and 2D planes, float32 and float64, nonlinear (friction, wet/dry, advection) and linear.
Prints a markdown table; ``--json PATH`` writes the rows.
"""

import argparse
import json
import math
import os
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from swe import Grid, SWEConfig, SWEParams, initial_state, simulate

DEFAULT_SIZES = (10_000, 100_000, 1_000_000, 4_000_000, 10_000_000)


def _scene(cells: int, dimension: int, nonlinear: bool, dtype):
    """A basin of 100 m water with a Gaussian hump, ``cells`` cells in a transect or a square plane."""
    if dimension == 1:
        grid = Grid(nx=cells, dx=10.0)
    else:
        side = int(round(math.sqrt(cells)))
        grid = Grid(nx=side, ny=side, dx=10.0)
    x, y = grid.mesh()
    centre_x, centre_y = 0.5 * grid.nx * grid.dx, 0.5 * grid.ny * grid.dy
    radius = 0.1 * grid.nx * grid.dx
    hump = np.exp(-((x - centre_x) ** 2 + (y - centre_y) ** 2) / radius**2).astype(dtype)
    depth = jnp.full(grid.shape, 100.0, dtype)
    params = SWEParams(depth=depth, manning=jnp.asarray(0.025, dtype))
    celerity = math.sqrt(9.81 * 101.0)
    inverse = 1.0 / grid.dx if dimension == 1 else math.sqrt(2.0) / grid.dx
    config = SWEConfig(grid=grid, time_step=0.5 / (celerity * inverse), nonlinear=nonlinear)
    return config, params, initial_state(config, params, jnp.asarray(hump))


def measure(cells: int, dimension: int, nonlinear: bool, precision: str, budget_s: float) -> dict:
    """Best-of-3 cell updates per second for one configuration, each timed run lasting about ``budget_s``."""
    dtype = np.float64 if precision == "float64" else np.float32
    with jax.enable_x64(precision == "float64"):
        config, params, state = _scene(cells, dimension, nonlinear, dtype)
        actual = config.grid.nx * config.grid.ny
        probe_steps = 4
        started = time.perf_counter()
        jax.block_until_ready(simulate(config, params, state, probe_steps))
        compile_s = time.perf_counter() - started
        started = time.perf_counter()
        jax.block_until_ready(simulate(config, params, state, probe_steps))
        per_step = (time.perf_counter() - started) / probe_steps
        steps = max(probe_steps, int(budget_s / max(per_step, 1e-9)))
        jax.block_until_ready(simulate(config, params, state, steps))
        best = math.inf
        for _ in range(3):
            started = time.perf_counter()
            final, _ = simulate(config, params, state, steps)
            jax.block_until_ready(final)
            best = min(best, time.perf_counter() - started)
        assert np.isfinite(np.asarray(final.elevation)).all()
    return {
        "dimension": dimension,
        "scheme": "nonlinear" if nonlinear else "linear",
        "precision": precision,
        "cells": actual,
        "steps": steps,
        "seconds": best,
        "compile_s": compile_s,
        "cell_updates_per_s": actual * steps / best,
    }


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=float, nargs="+", default=DEFAULT_SIZES, help="cell counts")
    parser.add_argument("--dimensions", type=int, nargs="+", default=(1, 2), choices=(1, 2))
    parser.add_argument("--precisions", nargs="+", default=("float32", "float64"), choices=("float32", "float64"))
    parser.add_argument("--schemes", nargs="+", default=("nonlinear",), choices=("nonlinear", "linear"))
    parser.add_argument("--budget", type=float, default=1.0, help="seconds per timed run")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    rows = []
    print(f"devices: {jax.devices()}; CPU cores visible: {os.cpu_count()}")
    print("| dim | scheme | precision | cells | steps | wall (s) | cell updates/s |")
    print("| --- | --- | --- | ---: | ---: | ---: | ---: |")
    for dimension in args.dimensions:
        for scheme in args.schemes:
            for precision in args.precisions:
                for cells in args.sizes:
                    row = measure(int(cells), dimension, scheme == "nonlinear", precision, args.budget)
                    rows.append(row)
                    print(
                        f"| {dimension}D | {scheme} | {precision} | {row['cells']:.2e} | {row['steps']} | "
                        f"{row['seconds']:.2f} | {row['cell_updates_per_s']:.3g} |",
                        flush=True,
                    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))
    return rows


if __name__ == "__main__":
    main()
