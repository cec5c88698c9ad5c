"""Speed against accuracy for the long-wave stage: ``python -m experiments.swe_tradeoff``.

Solitary-wave run-up on a plane beach (Synolakis 1987) for several grid spacings and Courant numbers:
run-up error against the run-up law and wall time; then the extremes — the Courant number at and above
the bound, a very gentle and a very steep beach, and the dry-cell threshold. Prints markdown tables,
writes ``tradeoff.png`` and ``tradeoff.json`` into ``--out``.
"""

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np

from swe import Boundaries, Grid, SWEConfig, SWEParams, check_inputs, initial_state, run, simulate, stable_time_step

matplotlib.use("Agg")
import matplotlib.pyplot as plt

GRAVITY = 9.81
DEPTH = 1.0


def synolakis(height: float, cotangent: float) -> float:
    """Synolakis (1987) run-up (m) of a non-breaking solitary wave: R/d = 2.831 sqrt(cot beta) (H/d)^(5/4)."""
    return DEPTH * 2.831 * math.sqrt(cotangent) * (height / DEPTH) ** 1.25


def breaking_limit(cotangent: float) -> float:
    """Synolakis' (1987) largest non-breaking H/d on a beach of ``cotangent``: 0.818 (cot beta)^(-10/9)."""
    return 0.8183 * cotangent ** (-10.0 / 9.0)


def solitary_case(height: float, cotangent: float, dx: float, courant: float, minimum_depth: float = 1e-4):
    """Config, params and state of a solitary wave of ``height`` (m) approaching a 1:``cotangent`` beach."""
    decay = math.sqrt(3.0 * height / (4.0 * DEPTH**3))
    toe = DEPTH * cotangent
    half_length = math.acosh(math.sqrt(20.0)) / decay
    centre = toe + half_length
    run_up_reach = 3.0 * synolakis(height, cotangent) * cotangent + 1.0
    x0 = -run_up_reach
    length = centre + 2.5 * half_length - x0
    grid = Grid(nx=int(round(length / dx)), dx=dx, x0=x0)
    x = grid.x_centres()
    faces = grid.x0 + np.arange(grid.nx + 1) * dx
    depth = np.minimum(x / cotangent, DEPTH)
    elevation = height / np.cosh(decay * (x - centre)) ** 2
    velocity = -math.sqrt(GRAVITY / DEPTH) * height / np.cosh(decay * (faces - centre)) ** 2
    params = SWEParams(depth=jnp.asarray(depth[None, :], jnp.float32), manning=jnp.asarray(0.0))
    fields = (jnp.asarray(elevation[None, :], jnp.float32), jnp.asarray(velocity[None, :], jnp.float32))
    probe = SWEConfig(
        grid=grid, time_step=1e-6, friction=False, minimum_depth=minimum_depth, boundaries=Boundaries(east="open")
    )
    bound = stable_time_step(probe, params, initial_state(probe, params, *fields))
    config = dataclasses.replace(probe, time_step=courant * bound)
    state = initial_state(config, params, *fields)
    duration = (centre / math.sqrt(GRAVITY * DEPTH) + 2.0 * cotangent * math.sqrt(DEPTH / GRAVITY)) * 1.6
    return config, params, state, int(duration / config.time_step), toe


def measure(height, cotangent, dx, courant, minimum_depth=1e-4) -> dict:
    """Run-up (m), its error against Synolakis, wall time (s, best of 3, compile excluded) and the largest
    Courant number the host driver saw at the ends of 40 chunks."""
    config, params, state, steps, toe = solitary_case(height, cotangent, dx, courant, minimum_depth)
    jax.block_until_ready(simulate(config, params, state, steps))
    wall = math.inf
    for _ in range(3):
        started = time.perf_counter()
        final, _ = simulate(config, params, state, steps)
        jax.block_until_ready(final)
        wall = min(wall, time.perf_counter() - started)
    chunk = max(1, steps // 40)
    result = run(config, params, state, steps=chunk * 40, chunk_steps=chunk, progress=False)
    x = config.grid.x_centres()
    depth = np.asarray(params.depth[0])
    highest = np.asarray(final.maximum_elevation[0])
    flooded = highest > -depth + minimum_depth
    run_up = float(highest[flooded & (x < toe)].max())
    expected = synolakis(height, cotangent)
    return {
        "height_over_depth": height / DEPTH,
        "cotangent": cotangent,
        "dx_over_depth": dx / DEPTH,
        "courant": courant,
        "minimum_depth": minimum_depth,
        "cells": config.grid.nx,
        "steps": steps,
        "wall_s": wall,
        "run_up": run_up,
        "synolakis": expected,
        "relative_error": run_up / expected - 1.0,
        "max_courant_seen": result.courant,
        "finite": result.failure is None,
        "breaking_limit": breaking_limit(cotangent),
    }


def _row(entry: dict) -> str:
    return (
        f"| {entry['height_over_depth']:.4g} | {entry['cotangent']:.4g} | {entry['dx_over_depth']:.4g} | {entry['courant']:.2f} | "
        f"{entry['minimum_depth']:.0e} | {entry['cells']} | {entry['steps']} | {entry['wall_s']:.2f} | {entry['run_up']:.4f} | "
        f"{entry['synolakis']:.4f} | {100 * entry['relative_error']:+.1f} % | {entry['max_courant_seen']:.2f} |"
    )


HEADER = (
    "| H/d | cot β | Δx/d | Courant | min depth (m) | cells | steps | wall (s) | R (m) | Synolakis R (m) | error | max Courant seen |\n"
    "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("output/swe_tradeoff"))
    parser.add_argument("--spacings", type=float, nargs="+", default=(0.1, 0.05, 0.025, 0.0125), help="dx / d")
    parser.add_argument("--courants", type=float, nargs="+", default=(0.25, 0.5, 0.9, 1.0))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    sweep = []
    print("Solitary wave H/d = 0.019 on a 1:19.85 beach")
    print(HEADER)
    for dx in args.spacings:
        for courant in args.courants:
            entry = measure(0.019, 19.85, dx * DEPTH, courant)
            sweep.append(entry)
            print(_row(entry), flush=True)

    print("\nExtremes")
    print(HEADER)
    extremes = []
    for label, kwargs in (
        (
            "gentle beach 1:100, H/d = 0.004 (non-breaking), dx = d/10",
            dict(height=0.004, cotangent=100.0, dx=0.1, courant=0.9),
        ),
        (
            "gentle beach 1:100, H/d = 0.004 (non-breaking), dx = d/40",
            dict(height=0.004, cotangent=100.0, dx=0.025, courant=0.9),
        ),
        (
            "gentle beach 1:100, H/d = 0.019 (beyond the breaking limit)",
            dict(height=0.019, cotangent=100.0, dx=0.1, courant=0.9),
        ),
        ("steep beach 1:2.75, dx = d/40", dict(height=0.019, cotangent=2.75, dx=0.025, courant=0.9)),
        ("steep beach 1:2.75, dx = d/160", dict(height=0.019, cotangent=2.75, dx=0.00625, courant=0.9)),
        ("dry threshold 1e-2 m", dict(height=0.019, cotangent=19.85, dx=0.025, courant=0.9, minimum_depth=1e-2)),
        ("dry threshold 1e-6 m", dict(height=0.019, cotangent=19.85, dx=0.025, courant=0.9, minimum_depth=1e-6)),
    ):
        entry = measure(**{**kwargs, "dx": kwargs["dx"] * DEPTH})
        entry["label"] = label
        extremes.append(entry)
        print(_row(entry) + f" {label}", flush=True)

    config, params, state, _, _ = solitary_case(0.019, 19.85, 0.05, 1.0)
    try:
        check_inputs(dataclasses.replace(config, time_step=1.05 * config.time_step), params, state)
        refusal = "accepted"
    except ValueError as error:
        refusal = str(error)
    print(f"\nCourant 1.05: refused before compiling: {refusal}")

    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for courant in args.courants:
        rows = [e for e in sweep if e["courant"] == courant]
        left.loglog(
            [e["dx_over_depth"] for e in rows],
            [abs(e["relative_error"]) for e in rows],
            "o-",
            label=f"Courant {courant}",
        )
        right.loglog(
            [e["wall_s"] for e in rows], [abs(e["relative_error"]) for e in rows], "o-", label=f"Courant {courant}"
        )
    left.set_xlabel("Δx / d")
    left.set_ylabel("|R / R_Synolakis − 1|")
    right.set_xlabel("wall time (s)")
    for axis in (left, right):
        axis.axhline(0.05, color="k", lw=0.6, ls="--")
        axis.grid(alpha=0.3, which="both")
        axis.legend(fontsize=8)
    figure.suptitle("Solitary-wave run-up, H/d = 0.019, 1:19.85 beach")
    figure.tight_layout()
    figure.savefig(args.out / "tradeoff.png", dpi=120)
    plt.close(figure)
    report = {"sweep": sweep, "extremes": extremes, "courant_above_bound": refusal}
    (args.out / "tradeoff.json").write_text(json.dumps(report, indent=2))
    print(f"\nwrote {args.out}/tradeoff.png and tradeoff.json")
    return report


if __name__ == "__main__":
    main()
