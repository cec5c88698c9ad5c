"""Throughput of the stabilized-ISPH step on dam-break blocks of particles, 2D and 3D.

    python -m experiments.bench_isph [--sizes N ...] [--dim 2|3|both] [--steps 5] [--repeats 3]
                                     [--skin DX] [--adaptive CFL] [--preconditioner jacobi|multilevel]
                                     [--json PATH]

For each target particle count (fluid + wall; the dam-break resolution a/dx is chosen to come closest)
the script builds ``sphjax.scenes.dam_break``, compiles ``rollout(make_step(config), ...)`` over
``--steps`` steps, advances once so that the pressure warm start is realistic, then times the rollout
from that state (best of ``--repeats``, ``block_until_ready``). It reports

* particle-steps per second and neighbour interactions per second (sum of neighbour counts × steps / s),
* PPE (conjugate-gradient) iterations per step, and time per step per PPE iteration,
* the neighbour-list build alone (jitted calls), a bare density sum ``sum_j W(|x_i - x_j|)`` over the
  same list, and one PPE matvec ``row_sum * p - sum_j w_ij p_j`` (the operator of ``sphjax.isph``) over
  it (with the optimization barrier after the gather that ``sphjax.operators.gather`` uses; "fused ms"
  is the same matvec without it); these are chained in a jitted ``fori_loop`` (each application feeds
  the next, as in CG), so neither per-call dispatch nor hoisting distorts them,
* the share of the step spent in matvecs (PPE iterations × matvec time / step time),
* the ratio "PPE matvec interactions/s ÷ bare density-sum interactions/s" (the issue's target is ≥ 50 %),
* with ``--skin`` (spacings, ``ISPHConfig.neighbor_skin``) the neighbour builds per timed step and
  the build's share of the step (builds per step × build time / step time); with ``--adaptive`` the
  step is chosen at that CFL number (``ISPHConfig.adaptive_dt``),
* the bytes per particle XLA plans for one compiled step (arguments + outputs + temporaries,
  ``compiled.memory_analysis()``),
* per dimension, the cost growth exponent: the fitted log-log slope of time per step against N.

Defaults finish in a few minutes on 2 CPU cores; ``--sizes 10000 100000 1000000`` reaches 1e6 where
memory allows. Timings on a shared machine are upper bounds: the load average is printed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

import sphjax
from sphjax.scenes import dam_break

DEFAULT_SIZES = {2: (2_000, 5_000, 10_000, 20_000), 3: (5_000, 10_000, 20_000)}
WALL_LAYERS = 3


def machine() -> dict:
    """CPU model, cores, load, JAX version and backend of this run."""
    model = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    try:
        load = os.getloadavg()
    except OSError:
        load = (float("nan"),) * 3
    device = jax.devices()[0]
    return {
        "cpu": model,
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "load_average_1_5_15min": [round(x, 2) for x in load],
        "python": platform.python_version(),
        "jax": jax.__version__,
        "backend": jax.default_backend(),
        "device": getattr(device, "device_kind", str(device)),
    }


def particle_count(dim: int, resolution: int, layers: int = WALL_LAYERS) -> int:
    """Fluid + wall particles of ``dam_break(dim=dim, resolution=resolution)`` (without building it)."""
    r = resolution
    if dim == 2:
        fluid = r * 2 * r
        inner = (4 * r, round(2.5 * r))
    else:
        b = round(0.5 * r)
        fluid = r * b * 2 * r
        inner = (4 * r, b, round(2.5 * r))
    outer = [m + 2 * layers for m in inner]
    return fluid + math.prod(outer) - math.prod(inner)


def resolution_for(dim: int, target: int) -> int:
    """The dam-break resolution a/dx whose particle count lies closest (in log) to ``target``."""
    best, best_err = 2, math.inf
    for r in range(2, 4000):
        n = particle_count(dim, r)
        err = abs(math.log(n / target))
        if err < best_err:
            best, best_err = r, err
        if n > 2 * target:
            break
    return best


def best_time(fn, repeats: int) -> float:
    """Best wall time (s) of ``fn()`` over ``repeats`` runs; ``fn`` must block until its result is ready."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def loop_time(fn, args, repeats: int, min_seconds: float = 0.2) -> float:
    """Best mean time (s) of one call of jitted ``fn(*args)``, calls pipelined in loops of >= ``min_seconds``."""
    jax.block_until_ready(fn(*args))
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    single = max(time.perf_counter() - t0, 1e-6)
    calls = max(1, int(min_seconds / single))
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = None
        for _ in range(calls):
            out = fn(*args)
        jax.block_until_ready(out)
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


def chained_time(body, init, operands: tuple, repeats: int, min_seconds: float = 0.2) -> float:
    """Best time (s) per application of ``body(y, *operands)`` chained ``k`` times in one jitted ``fori_loop``.

    Each application takes the previous one's output, as the conjugate-gradient iterations do, so
    nothing can be hoisted out of the loop and no per-call dispatch is counted. ``operands`` are
    passed as arguments (not closed over, which would embed them in the program as constants).
    """

    def chain(k):
        return jax.jit(lambda x, ops: jax.lax.fori_loop(0, k, lambda _, y: body(y, *ops), x))

    one = chain(1)
    jax.block_until_ready(one(init, operands))
    t0 = time.perf_counter()
    jax.block_until_ready(one(init, operands))
    k = max(2, int(min_seconds / max(time.perf_counter() - t0, 1e-6)))
    run = chain(k)
    jax.block_until_ready(run(init, operands))
    return best_time(lambda: jax.block_until_ready(run(init, operands)), repeats) / k


def step_options(skin: float, cfl: float | None, spacing: float, preconditioner: str = "jacobi") -> dict:
    """Config overrides for a skin of ``skin`` spacings, the pressure solve's preconditioner and, with
    ``cfl``, the adaptive step at that CFL number."""
    options = {"neighbor_skin": skin * spacing, "ppe_preconditioner": preconditioner}
    if cfl is not None:
        options.update(adaptive_dt=True, cfl_limit=cfl, dt=1.0)
    return options


def bytes_per_particle(step, state, params) -> float:
    """Arguments + outputs + temporaries XLA plans for one compiled step, per particle slot."""
    compiled = jax.jit(lambda s, p: sphjax.rollout(step, s, p, 1)).lower(state, params).compile()
    m = compiled.memory_analysis()
    return (m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes) / state.particles.capacity


def bench_one(
    dim: int,
    target: int,
    steps: int,
    repeats: int,
    skin: float = 0.0,
    cfl: float | None = None,
    preconditioner: str = "jacobi",
) -> dict:
    resolution = resolution_for(dim, target)
    base = dam_break(dim=dim, resolution=resolution, layers=WALL_LAYERS)
    options = step_options(skin, cfl, base.config.spacing, preconditioner)
    scene = dam_break(dim=dim, resolution=resolution, layers=WALL_LAYERS, **options)
    config, params = scene.config, scene.params
    particles = scene.state.particles
    n = particles.capacity
    neighbor_capacity, cell_capacity = config.capacities
    sphjax.check_inputs(scene.state, params, config)

    step = sphjax.make_step(config)
    first = sphjax.with_neighbor_list(scene.state, config)
    memory = bytes_per_particle(step, first, params)
    run = jax.jit(lambda state, p: sphjax.rollout(step, state, p, steps))
    t0 = time.perf_counter()
    warmed, _, _ = jax.block_until_ready(run(first, params))
    compile_s = time.perf_counter() - t0
    start = warmed
    _final, diagnostics, _ = jax.block_until_ready(run(start, params))
    if bool(np.any(np.asarray(diagnostics.neighbor_overflow))):
        raise RuntimeError(f"neighbour list overflowed at {n} particles (capacities {config.capacities})")
    rollout_s = best_time(lambda: jax.block_until_ready(run(start, params)), repeats)
    per_step = rollout_s / steps
    iterations = np.asarray(diagnostics.ppe_iterations)

    builds = float(np.mean(np.asarray(diagnostics.neighbor_build)))
    steps_dt = np.asarray(diagnostics.dt)
    # The same neighbour list, for the bare sums: built at the timed rollout's starting positions.
    position, active = start.particles.position, start.particles.active
    grid = config.list_grid
    build = jax.jit(lambda x, a: sphjax.build_neighbor_list(x, a, grid, neighbor_capacity, cell_capacity))
    neighbors = jax.block_until_ready(build(position, active))
    build_s = loop_time(build, (position, active), repeats)
    interactions = int(np.sum(np.asarray(neighbors.count)))

    kernel = config.kernel_function
    h = config.smoothing_length
    self_weight = float(kernel.value(jnp.zeros(()), h))

    indices, mask = neighbors.indices, neighbors.mask

    def density_sum(x, indices, mask):
        r = jnp.sqrt(jnp.sum((x[:, None, :] - x[indices]) ** 2, axis=-1))
        return self_weight + jnp.sum(jnp.where(mask, kernel.value(r, h), 0.0), axis=1)

    # positions nudged by 1e-30 * density so that every application depends on the last
    density_s = chained_time(
        lambda x, indices, mask: x + 1e-30 * density_sum(x, indices, mask)[:, None], position, (indices, mask), repeats
    )

    pairs = sphjax.make_pairs(position, neighbors, kernel, h)
    surface = sphjax.free_surface(pairs, start.particles, config.particle_volume, config.free_surface_threshold)
    held = sphjax.held_at_zero(pairs, start.particles, surface)
    weight = config.particle_volume * pairs.laplacian_weight
    row_sum = jnp.sum(weight, axis=1)
    scale = 1.0 / jnp.max(row_sum)

    def matvec(p, weight, row_sum, indices, held, barrier=True):
        """The PPE operator of sphjax.isph.make_step; like sphjax.operators.gather, the gather is kept out of
        the fusion with the sum by an optimization barrier (``barrier=False``: the plain fused form)."""
        free = jnp.where(held, 0.0, p)
        neighbour = free[indices]
        if barrier:
            neighbour = jax.lax.optimization_barrier(neighbour)
        applied = row_sum * p - jnp.sum(weight * neighbour, axis=1)
        return jnp.where(held, p, applied)

    # scaled so that the chained products stay finite
    operands = (weight, row_sum, indices, held)
    ones = jnp.ones(n, dtype=position.dtype)
    matvec_s = chained_time(lambda p, *ops: scale * matvec(p, *ops), ones, operands, repeats)
    fused_s = chained_time(lambda p, *ops: scale * matvec(p, *ops, barrier=False), ones, operands, repeats)

    return {
        "dim": dim,
        "resolution": resolution,
        "neighbor_skin_spacings": skin,
        "adaptive_cfl": cfl,
        "ppe_preconditioner": preconditioner,
        "dt_mean_s": float(steps_dt.mean()),
        "bytes_per_particle": memory,
        "neighbor_builds_per_step": builds,
        "particles": n,
        "fluid_particles": int(np.sum(np.asarray(particles.is_fluid))),
        "neighbor_capacity": neighbor_capacity,
        "cell_capacity": cell_capacity,
        "interactions": interactions,
        "mean_neighbors": interactions / n,
        "slot_use": interactions / (n * neighbor_capacity),
        "steps_timed": steps,
        "compile_and_first_rollout_s": compile_s,
        "time_per_step_s": per_step,
        "particle_steps_per_s": n / per_step,
        "step_interactions_per_s": interactions / per_step,
        "ppe_iterations_mean": float(iterations.mean()),
        "ppe_iterations_max": int(iterations.max()),
        "time_per_step_per_ppe_iteration_s": per_step / max(float(iterations.mean()), 1.0),
        "neighbor_build_s": build_s,
        "density_sum_s": density_s,
        "density_interactions_per_s": interactions / density_s,
        "matvec_s": matvec_s,
        "matvec_interactions_per_s": interactions / matvec_s,
        "matvec_over_density": density_s / matvec_s,
        "matvec_fused_s": fused_s,
        "matvec_fused_interactions_per_s": interactions / fused_s,
        "ppe_share_of_step": float(iterations.mean()) * matvec_s / per_step,
        "neighbor_share_of_step": builds * build_s / per_step,
    }


def slope(ns, ts) -> float:
    """Least-squares slope of log t against log n."""
    if len(ns) < 2:
        return float("nan")
    return float(np.polyfit(np.log(ns), np.log(ts), 1)[0])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", help="target particle counts (default: a few per dim)")
    parser.add_argument("--dim", choices=("2", "3", "both"), default="both")
    parser.add_argument("--steps", type=int, default=5, help="steps per timed rollout")
    parser.add_argument("--repeats", type=int, default=3, help="timings taken; the best is kept")
    parser.add_argument("--skin", type=float, default=0.0, help="neighbour-list skin in spacings (0: rebuilt every step)")
    parser.add_argument("--adaptive", type=float, default=None, metavar="CFL", help="adaptive step at this CFL number")
    parser.add_argument("--preconditioner", choices=sphjax.PRECONDITIONERS, default="jacobi", help="of the PPE solve")
    parser.add_argument("--json", help="write the measurements to this JSON file")
    args = parser.parse_args(argv)
    dims = (2, 3) if args.dim == "both" else (int(args.dim),)

    info = machine()
    print(
        f"machine: {info['cpu']}, {info['cores']} cores ({info['usable_cores']} usable), "
        f"load average {info['load_average_1_5_15min']}; Python {info['python']}, "
        f"jax {info['jax']}, backend {info['backend']} ({info['device']}), float32"
    )
    print("cores shared with other jobs when the load average exceeds the core count: timings are upper bounds")
    results, fits = [], {}
    header = (
        f"{'d':>1} {'a/dx':>5} {'N':>8} {'nbrs':>5} {'ms/step':>9} {'part-steps/s':>12} {'inter/s':>9} "
        f"{'PPE it':>6} {'ms/it':>7} {'build ms':>8} {'dens ms':>8} {'mv ms':>7} {'dens i/s':>9} {'mv i/s':>9} "
        f"{'mv/dens':>7} {'PPE%':>5} {'fused ms':>8} {'builds':>6} {'nbr%':>5} {'B/part':>7}"
    )
    for dim in dims:
        sizes = args.sizes or DEFAULT_SIZES[dim]
        stepping = "fixed dt" if args.adaptive is None else f"adaptive dt at CFL {args.adaptive}"
        print(
            f"\n{dim}D dam break, {args.steps}-step rollouts, best of {args.repeats}, {stepping}, "
            f"neighbour skin {args.skin} dx, {args.preconditioner} preconditioner"
        )
        print(header)
        rows = []
        for target in sizes:
            r = bench_one(dim, target, args.steps, args.repeats, args.skin, args.adaptive, args.preconditioner)
            rows.append(r)
            print(
                f"{dim:>1} {r['resolution']:>5} {r['particles']:>8} {r['mean_neighbors']:>5.1f} "
                f"{1e3 * r['time_per_step_s']:>9.2f} {r['particle_steps_per_s']:>12.3g} "
                f"{r['step_interactions_per_s']:>9.3g} {r['ppe_iterations_mean']:>6.1f} "
                f"{1e3 * r['time_per_step_per_ppe_iteration_s']:>7.3f} {1e3 * r['neighbor_build_s']:>8.2f} "
                f"{1e3 * r['density_sum_s']:>8.3f} {1e3 * r['matvec_s']:>7.3f} "
                f"{r['density_interactions_per_s']:>9.3g} {r['matvec_interactions_per_s']:>9.3g} "
                f"{100 * r['matvec_over_density']:>6.0f}% {100 * r['ppe_share_of_step']:>4.0f}% "
                f"{1e3 * r['matvec_fused_s']:>8.3f} {r['neighbor_builds_per_step']:>6.2f} "
                f"{100 * r['neighbor_share_of_step']:>4.0f}% {r['bytes_per_particle']:>7.0f}",
                flush=True,
            )
        results.extend(rows)
        ns = [r["particles"] for r in rows]
        fits[f"{dim}d"] = {
            "time_per_step": slope(ns, [r["time_per_step_s"] for r in rows]),
            "time_per_step_per_ppe_iteration": slope(ns, [r["time_per_step_per_ppe_iteration_s"] for r in rows]),
            "ppe_iterations": slope(ns, [max(r["ppe_iterations_mean"], 1.0) for r in rows]),
            "neighbor_build": slope(ns, [r["neighbor_build_s"] for r in rows]),
            "density_sum": slope(ns, [r["density_sum_s"] for r in rows]),
        }
        f = fits[f"{dim}d"]
        print(
            f"{dim}D cost growth, fitted log-log slope vs N: time/step {f['time_per_step']:.2f}, "
            f"PPE iterations {f['ppe_iterations']:.2f}, time/step/iteration {f['time_per_step_per_ppe_iteration']:.2f}, "
            f"neighbour build {f['neighbor_build']:.2f}, density sum {f['density_sum']:.2f}"
        )
        ratios = [r["matvec_over_density"] for r in rows]
        print(
            f"{dim}D PPE matvec throughput / bare density-sum throughput (interactions/s, same list): "
            f"{100 * min(ratios):.0f}% to {100 * max(ratios):.0f}% (target >= 50%)"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "machine": info,
                    "steps": args.steps,
                    "repeats": args.repeats,
                    "results": results,
                    "growth_exponents": fits,
                },
                f,
                indent=2,
            )
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
