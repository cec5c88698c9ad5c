"""Pressure-solve iterations and time: Jacobi against the multilevel preconditioner, across resolutions.

    python -m experiments.bench_ppe [--dim 2|3] [--sizes N ...] [--rtol 1e-3] [--repeats 3]
                                    [--sweeps 1] [--cycle 2] [--steps 1]

For each target particle count (fluid + wall; the dam-break resolution a/dx chosen to come closest)
the script builds ``sphjax.scenes.dam_break``, advances it ``--steps`` steps and takes the pressure
Poisson system of the next step exactly as ``sphjax.isph`` forms it (held free surface, wetted
walls, the step's right-hand side), then solves it from a zero start with ``sphjax.solver.solve_spd``
preconditioned by Jacobi and by :func:`sphjax.multilevel.multilevel_preconditioner` on the step's
neighbour grid. It prints per size the particles, both iteration counts, and both times per solve
(jitted; multilevel includes building the preconditioner; best of ``--repeats``,
``block_until_ready``), then the fitted log-log growth exponents of iterations against N, over all
sizes and from the first size >= 1e4 on.
"""

from __future__ import annotations

import argparse
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np

from experiments.bench_isph import best_time, machine, resolution_for
from sphjax import make_step, rollout
from sphjax.boundary import free_surface, held_at_zero
from sphjax.multilevel import multilevel_preconditioner
from sphjax.neighbors import build_neighbor_list
from sphjax.operators import divergence, gather, make_pairs, summation_density
from sphjax.scenes import dam_break
from sphjax.solver import solve_spd


def pressure_system(state, params, config):
    """The step's pressure matrix data and right-hand side at ``state`` (held free surface, no inflow)."""
    particles = state.particles
    volume, dt, rho0 = config.particle_volume, config.dt, params.density
    kernel, h = config.kernel_function, config.smoothing_length
    neighbors = build_neighbor_list(particles.position, particles.active, config.grid, *config.capacities)
    pairs = make_pairs(particles.position, neighbors, kernel, h)
    fluid = particles.is_fluid
    density = summation_density(pairs, rho0 * volume, kernel.value(jnp.zeros(()), h))
    predicted = jnp.where(fluid[:, None], particles.velocity + dt * params.gravity[None, :], particles.velocity)
    surface = free_surface(pairs, particles, volume, config.free_surface_threshold)
    held = held_at_zero(pairs, particles, surface)
    compression = jnp.where(fluid, rho0 - density, 0.0)
    source = rho0 / dt * divergence(pairs, predicted, volume) + params.relaxation * compression / dt**2
    weight = volume * pairs.laplacian_weight
    return {
        "position": particles.position,
        "indices": pairs.indices,
        "mask": pairs.mask,
        "weight": weight,
        "row_sum": jnp.sum(weight, axis=1),
        "held": held,
        "rhs": jnp.where(held, 0.0, -source),
    }


def operator_of(system):
    """The step's pressure operator (``sphjax.isph``), with the step's gather."""
    weight, row_sum, held = system["weight"], system["row_sum"], system["held"]
    pairs = SimpleNamespace(indices=system["indices"])

    def operator(p):
        neighbours = gather(pairs, jnp.where(held, 0.0, p))
        return jnp.where(held, p, row_sum * p - jnp.sum(weight * neighbours, axis=1))

    return operator


def make_solvers(config, rtol, max_iterations, sweeps, cycle):
    """Jitted ``solve(system) -> (pressure, SolveInfo)`` for Jacobi and for the multilevel preconditioner."""

    def jacobi(system):
        diagonal = jnp.where(system["held"] | (system["row_sum"] <= 0), 1.0, system["row_sum"])
        x0 = jnp.zeros_like(system["rhs"])
        return solve_spd(
            operator_of(system), system["rhs"], diagonal=diagonal, x0=x0, rtol=rtol, max_iterations=max_iterations
        )

    def multilevel(system):
        diagonal = jnp.where(system["held"] | (system["row_sum"] <= 0), 1.0, system["row_sum"])
        preconditioner = multilevel_preconditioner(
            system["position"],
            system["indices"],
            system["mask"],
            system["weight"],
            system["row_sum"],
            system["held"],
            config.grid,
            sweeps=sweeps,
            cycle=cycle,
        )
        x0 = jnp.zeros_like(system["rhs"])
        return solve_spd(
            operator_of(system),
            system["rhs"],
            diagonal=diagonal,
            x0=x0,
            rtol=rtol,
            max_iterations=max_iterations,
            preconditioner=preconditioner,
        )

    return jax.jit(jacobi), jax.jit(multilevel)


def bench_one(dim, target, args) -> dict:
    scene = dam_break(dim=dim, resolution=resolution_for(dim, target))
    state, params, config, _ = scene
    if args.steps:
        state, _, _ = rollout(make_step(config), state, params, args.steps)
    system = jax.block_until_ready(pressure_system(state, params, config))
    jacobi, multilevel = make_solvers(config, args.rtol, 5000, args.sweeps, args.cycle)
    row = {"particles": int(np.sum(np.asarray(state.particles.active)))}
    solutions = {}
    for name, solve in (("jacobi", jacobi), ("multilevel", multilevel)):
        pressure, info = jax.block_until_ready(solve(system))
        solutions[name] = np.asarray(pressure)
        row[f"{name}_iterations"] = int(info.iterations)
        row[f"{name}_residual"] = float(info.residual)
        row[f"{name}_ms"] = 1e3 * best_time(lambda s=solve: jax.block_until_ready(s(system)), args.repeats)
    scale = np.max(np.abs(solutions["jacobi"]))
    row["max_difference"] = float(np.max(np.abs(solutions["multilevel"] - solutions["jacobi"])) / scale)
    return row


def slope(ns, values) -> float:
    return float(np.polyfit(np.log(ns), np.log(values), 1)[0])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dim", type=int, choices=(2, 3), default=2)
    parser.add_argument("--sizes", type=int, nargs="+", default=[2_000, 10_000, 50_000])
    parser.add_argument("--rtol", type=float, default=1e-3)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--sweeps", type=int, default=1)
    parser.add_argument("--cycle", type=int, choices=(1, 2), default=2)
    parser.add_argument("--steps", type=int, default=1, help="steps advanced before the measured system")
    args = parser.parse_args(argv)
    print(machine())
    print(f"dim {args.dim}, rtol {args.rtol:g}, sweeps {args.sweeps}, cycle {args.cycle}")
    columns = ("particles", 10), ("jacobi it", 10), ("jacobi ms", 10), ("multi it", 9), ("multi ms", 9), ("residual", 9)
    print(" ".join(f"{name:>{width}}" for name, width in columns + (("diff", 9),)))
    rows = []
    for target in args.sizes:
        row = bench_one(args.dim, target, args)
        rows.append(row)
        print(
            f"{row['particles']:>10} {row['jacobi_iterations']:>10} {row['jacobi_ms']:>10.1f} "
            f"{row['multilevel_iterations']:>9} {row['multilevel_ms']:>9.1f} {row['multilevel_residual']:>9.2e} "
            f"{row['max_difference']:>9.1e}"
        )
    if len(rows) >= 2:
        ns = [r["particles"] for r in rows]
        for label, chosen in (("all sizes", rows), ("N >= 1e4", [r for r in rows if r["particles"] >= 10_000])):
            if len(chosen) < 2:
                continue
            n = [r["particles"] for r in chosen]
            print(
                f"iteration growth exponent ({label}, N {min(n)}..{max(n)}): "
                f"jacobi {slope(n, [r['jacobi_iterations'] for r in chosen]):.3f}, "
                f"multilevel {slope(n, [r['multilevel_iterations'] for r in chosen]):.3f}"
            )
        print(
            f"time growth exponent (all sizes, N {min(ns)}..{max(ns)}): "
            f"jacobi {slope(ns, [r['jacobi_ms'] for r in rows]):.3f}, "
            f"multilevel {slope(ns, [r['multilevel_ms'] for r in rows]):.3f}"
        )
    return rows


if __name__ == "__main__":
    main()
