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
printed beside it), next to ``sphjax.DEFAULT_RELAXATION``.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np

import sphjax
from sphjax.scenes import GRAVITY, hydrostatic_tank

ALPHAS = (0.0, 0.001, 0.005, 0.01, 0.02, 0.05, 0.1, 0.5)
DENSITY_LIMIT = 0.01
#: interior particles lie more than this many kernel supports (2h) below the nominal surface, so
#: that no truncated support near the free surface enters the pressure and density figures
INTERIOR_SUPPORTS = 2.0
SAMPLE_SECONDS = 0.02


@lru_cache(maxsize=16)
def _density_function(config: sphjax.ISPHConfig):
    """Jitted summation density (kg/m^d) of all particles for ``config``."""
    neighbor_capacity, cell_capacity = config.capacities
    kernel, h = config.kernel_function, config.smoothing_length
    self_weight = float(kernel.value(jnp.zeros(()), h))

    @jax.jit
    def density(position, active, rho0):
        neighbors = sphjax.build_neighbor_list(position, active, config.grid, neighbor_capacity, cell_capacity)
        pairs = sphjax.make_pairs(position, neighbors, kernel, h)
        return sphjax.summation_density(pairs, rho0 * config.particle_volume, self_weight)

    return density


def tank_snapshot(state, params, config, depth: float, width: float) -> dict:
    """Hydrostatic pressure error, density deviation, top speed and kinetic energy of one tank state
    (``depth`` and ``width`` of the water in m; the tank's floor is at 0 and its side walls at 0 and ``width``)."""
    particles = state.particles
    position = particles.position
    rho0 = float(params.density)
    density = np.asarray(_density_function(config)(position, particles.active, params.density))
    x = np.asarray(position, dtype=np.float64)
    v = np.asarray(particles.velocity, dtype=np.float64)
    p = np.asarray(particles.pressure, dtype=np.float64)
    fluid = np.asarray(particles.is_fluid)
    g = float(np.linalg.norm(np.asarray(params.gravity)))
    y = x[:, -1]
    interior = fluid & (y < depth - INTERIOR_SUPPORTS * config.cutoff)
    exact = rho0 * g * (depth - y[interior])
    pressure_error = float(np.sqrt(np.mean((p[interior] - exact) ** 2)) / (rho0 * g * depth))
    deviation = np.abs(density[interior] - rho0) / rho0
    speed = np.linalg.norm(v[fluid], axis=1)
    mass = rho0 * config.particle_volume
    return {
        "pressure_error": pressure_error,
        "density_deviation_mean": float(deviation.mean()),
        "density_deviation_max": float(deviation.max()),
        "level": float(np.percentile(y[fluid], 99.5) + 0.5 * config.spacing),
        "max_speed": float(speed.max()),
        "kinetic_energy": float(0.5 * mass * np.sum(speed**2)),
        "fluid_left_tank": int(np.sum(fluid & ((x < 0).any(axis=1) | (x[:, :-1] > width).any(axis=1)))),
    }


def run_tank(scene, duration: float, sample_seconds: float = SAMPLE_SECONDS, progress: bool = False) -> dict:
    """Run a ``hydrostatic_tank`` scene for ``duration`` s; metrics as in the module docstring, or the failure."""
    state, params, config = scene.state, scene.params, scene.config
    depth, width = scene.description["depth"], scene.description["width"]
    steps = max(1, round(duration / config.dt))
    chunk = max(1, round(sample_seconds / config.dt))
    samples = []
    stamps = []

    def record(current, diagnostics):
        stamps.append((time.perf_counter(), int(current.step)))
        if float(current.time) >= 0.75 * steps * config.dt - 1e-12:
            samples.append(tank_snapshot(current, params, config, depth, width))

    result = {"steps": steps, "dt": config.dt, "particles": int(state.particles.capacity)}
    outcome, failure = guarded_simulate(
        state, params, config, steps=steps, chunk=chunk, callback=record, progress=progress
    )
    if failure:
        result.update(failure)
        return result
    final, config_out, diagnostics, result["wall_s"], result["warnings"] = outcome
    result["stepping_s"] = stepping_seconds(stamps, steps, result["wall_s"])
    end = tank_snapshot(final, params, config_out, depth, width)
    mean = {k: float(np.mean([s[k] for s in samples])) for k in samples[0]} if samples else end
    result.update(
        ok=True,
        pressure_error_mean=mean["pressure_error"],
        pressure_error_end=end["pressure_error"],
        density_deviation_mean=mean["density_deviation_mean"],
        density_deviation_max=mean["density_deviation_max"],
        level_end=end["level"],
        max_speed_end=end["max_speed"],
        kinetic_energy_end=end["kinetic_energy"],
        fluid_left_tank=end["fluid_left_tank"],
        **solver_statistics(diagnostics, config.ppe_rtol),
    )
    return result


def guarded_simulate(state, params, config, *, steps, chunk, callback, progress=False):
    """``sphjax.simulate`` with its warnings recorded and its refusals and failures returned as values.

    Returns ((final, config, diagnostics, wall_s, warnings), None) on success and (None, failure) otherwise,
    where ``failure`` has ok=False, the error's type and message, the failing step, wall_s and warnings.
    """
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            final, config_out, diagnostics = sphjax.simulate(
                state, params, config, steps=steps, chunk=chunk, callback=callback, progress=progress
            )
        except (sphjax.SimulationError, ValueError) as error:
            return None, {
                "ok": False,
                "error": type(error).__name__,
                "message": str(error),
                "failed_step": getattr(error, "step", None),
                "wall_s": time.perf_counter() - t0,
                "warnings": _warnings(caught),
            }
    return (final, config_out, diagnostics, time.perf_counter() - t0, _warnings(caught)), None


def solver_statistics(diagnostics: dict, rtol: float) -> dict:
    """Pressure-solve iterations and residuals over a run, from ``sphjax.simulate``'s diagnostics."""
    return {
        "ppe_iterations_mean": float(np.mean(diagnostics["ppe_iterations"])),
        "ppe_iterations_max": int(np.max(diagnostics["ppe_iterations"])),
        "ppe_unconverged_steps": int(np.sum(~diagnostics["ppe_converged"])),
        "ppe_residual_max": float(np.max(diagnostics["ppe_residual"])),
        "ppe_residual_above_rtol_steps": int(np.sum(diagnostics["ppe_residual"] > rtol)),
    }


def stepping_seconds(stamps: list[tuple[float, int]], steps: int, wall: float) -> float:
    """Wall time of ``steps`` steps estimated from the chunks after the first (which includes compilation).

    ``stamps`` are (perf_counter, step count) pairs taken at the end of each chunk.
    """
    if len(stamps) < 2 or stamps[-1][1] == stamps[0][1]:
        return wall
    (t_first, s_first), (t_last, s_last) = stamps[0], stamps[-1]
    return (t_last - t_first) / (s_last - s_first) * steps


def _warnings(caught) -> list[dict]:
    """Distinct warning categories with their count and first message."""
    out: dict[str, dict] = {}
    for w in caught:
        name = w.category.__name__
        entry = out.setdefault(name, {"category": name, "count": 0, "first": str(w.message)})
        entry["count"] += 1
    return list(out.values())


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
