"""Drop a concrete block on a concrete plate (no fluid) and compare the impact with Hertz's analytic solution.

    python -m experiments.hertz_drop [--out DIR] [--json PATH] [--dimension 3] [--spacing 0.05]
                                     [--height 0.02] [--rtol 1e-6] [--x64] [--sweep]

The block's bottom layer of N particles meets the plate together, so the impact is that of a mass m on a spring
N k δ^(3/2) (per metre of depth in 2D: N k δ^(3/2) / dx) at the speed v0 = √(2 g h) gained in the fall:
δ_max = (5 m v0² / (4 N k))^(2/5), F_max = N k δ_max^(3/2), contact time 2.9433 δ_max / v0.  Writes an HDF5
file with the trajectory and force time series, a PNG of indentation and force against time with the analytic
values marked, and with --json the measured and analytic values and their errors.  --sweep instead prints a
table of the errors against the diffrax tolerance and the particle spacing, with wall times.
"""

import argparse
import dataclasses
import json
import pathlib
import time

import h5py
import jax
import matplotlib
import numpy as np
from scipy.integrate import solve_ivp

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from coupling import (
    RigidConfig,
    box_particles,
    make_bodies,
    mass_properties,
    particle_stiffness,
    rigid_params,
    simulate_bodies,
)

CONTACT_TIME_FACTOR = 2.9433
BLOCK_SIZE = {2: (0.4, 0.2), 3: (0.4, 0.4, 0.2)}
SERIES = ("position", "orientation", "velocity", "angular_velocity")
DIAGNOSTICS = ("contact_force", "contact_moment", "contact_impulse", "indentation", "substeps")


def build(dimension: int, spacing: float, height: float, relative_tolerance: float):
    """Block, plate, parameters and the analytic Hertz impact for a drop from `height` [m] (gap above the plate)."""
    counts = tuple(round(side / spacing) for side in BLOCK_SIZE[dimension])
    config = RigidConfig(
        dimension=dimension,
        body_count=1,
        particle_spacing=spacing,
        plane_count=1,
        relative_tolerance=relative_tolerance,
        absolute_tolerance=1e-3 * relative_tolerance,
    )
    lower = np.zeros(dimension)
    lower[-1] = height
    positions = box_particles(lower, counts, spacing)
    bodies = make_bodies(positions, np.zeros(len(positions), int), config)
    up = np.zeros(dimension)
    up[-1] = 1.0
    params = rigid_params(config, plane_point=[np.zeros(dimension)], plane_normal=[up])
    bottom = int(np.prod(counts[:-1]))
    plane_k, _ = particle_stiffness(params, config)
    stiffness = bottom * float(plane_k[0]) / (spacing if dimension == 2 else 1.0)
    mass = float(mass_properties(bodies, params, config).mass[0])
    gravity = float(-params.gravity[-1])
    speed = np.sqrt(2.0 * gravity * height)
    deepest = (5.0 * mass * speed**2 / (4.0 * stiffness)) ** 0.4
    analytic = {
        "impact_speed": speed,
        "max_indentation": deepest,
        "peak_force": stiffness * deepest**1.5,
        "contact_time": CONTACT_TIME_FACTOR * deepest / speed,
        "fall_time": speed / gravity,
        "face_stiffness": stiffness,
        "mass": mass,
        "gravity": gravity,
        "contact_particles": bottom,
    }
    analytic.update(_reference_with_gravity(mass, stiffness, gravity, speed))
    return bodies, params, config, analytic


def _reference_with_gravity(mass, stiffness, gravity, speed):
    """The same impact as a 1-DOF ODE m δ'' = m g − K δ^(3/2) solved tightly with scipy (gravity included)."""

    def oscillator(_, state):
        return [state[1], gravity - stiffness * max(state[0], 0.0) ** 1.5 / mass]

    def separation(_, state):
        return state[0]

    separation.terminal, separation.direction = True, -1
    horizon = 20.0 * (mass / stiffness) ** 0.4 * speed ** (-0.2)
    solution = solve_ivp(
        oscillator,
        (0.0, horizon),
        [0.0, speed],
        events=separation,
        rtol=1e-11,
        atol=1e-16,
        dense_output=True,
        first_step=1e-3 * horizon / 20.0,
    )
    (time_end,) = solution.t_events[0][-1:]
    samples = solution.sol(np.linspace(0.0, time_end, 20001))[0]
    deepest = samples.max()
    return {
        "gravity_max_indentation": deepest,
        "gravity_peak_force": stiffness * deepest**1.5,
        "gravity_contact_time": time_end,
    }


def measure(trajectory, dt: float) -> dict:
    """Peak indentation and force, first contact's duration (interpolated zero crossings), restitution."""
    indentation = np.asarray(trajectory.diagnostics.indentation[:, 0], dtype=float)
    force = np.linalg.norm(np.asarray(trajectory.diagnostics.contact_force[:, 0], dtype=float), axis=-1)
    first = int(np.argmax(indentation > 0.0))
    last = first + int(np.argmax(indentation[first:] <= 0.0)) - 1
    if first < 2 or last < first or last + 2 >= len(indentation):
        raise RuntimeError("the block did not complete its first contact inside the run; lengthen it")

    def crossing(a, b):
        return (a + 1 + indentation[a] / (indentation[a] - indentation[b]) * (b - a)) * dt

    start, end = crossing(first - 1, first), crossing(last, last + 1)
    vertical = np.asarray(trajectory.velocity[:, 0, -1], dtype=float)
    sample_time = dt * np.arange(1, len(vertical) + 1)

    def extrapolate(a, b, to):
        return vertical[a] + (vertical[b] - vertical[a]) * (to - sample_time[a]) / (sample_time[b] - sample_time[a])

    return {
        "max_indentation": float(indentation[first : last + 1].max()),
        "peak_force": float(force[first : last + 1].max()),
        "contact_time": float(end - start),
        "contact_start": float(start),
        "restitution": float(-extrapolate(last + 1, last + 2, end) / extrapolate(first - 2, first - 1, start)),
        "max_substeps_per_step": int(np.max(trajectory.diagnostics.substeps)),
    }


def momentum_check(trajectory, analytic, initial_height) -> dict:
    """Total contact impulse against 2 m v0 + m g T_c and the mechanical energy left after the bounce."""
    mass, speed, gravity = analytic["mass"], analytic["impact_speed"], analytic["gravity"]
    impulse = float(np.sum(np.asarray(trajectory.diagnostics.contact_impulse[:, 0, -1], dtype=float)))
    reference = 2.0 * mass * speed + mass * gravity * analytic["gravity_contact_time"]
    velocity = np.asarray(trajectory.velocity[-1, 0], dtype=float)
    rise = float(trajectory.position[-1, 0, -1]) - initial_height
    energy = 0.5 * mass * velocity @ velocity + mass * gravity * rise
    return {
        "contact_impulse": impulse,
        "contact_impulse_reference": reference,
        "contact_impulse_error": impulse / reference - 1.0,
        "energy_error": energy / (0.5 * mass * speed**2),
        "max_substeps_per_step": int(np.max(trajectory.diagnostics.substeps)),
    }


def run(dimension, spacing, height, relative_tolerance, *, dt=None, out=None, progress=True):
    """One drop; returns (summary dict, trajectory).  Writes HDF5 chunk by chunk when `out` is given.

    With dt None the step is a hundredth of the contact time, so indentation, force and contact time are sampled
    finely; a larger dt (e.g. a fluid step of 1 ms) leaves the impact to the adaptive sub-steps and only the
    impulse and energy are checked.
    """
    bodies, params, config, analytic = build(dimension, spacing, height, relative_tolerance)
    resolved = dt is None
    dt = analytic["contact_time"] / 100.0 if resolved else dt
    steps = int(np.ceil((analytic["fall_time"] + 2.0 * analytic["contact_time"]) / dt)) + (0 if resolved else 2)
    handle = None
    if out is not None:
        handle = h5py.File(out / "hertz_drop.h5", "w")
        handle.attrs["config"] = json.dumps(dataclasses.asdict(config))
        for field in dataclasses.fields(params):
            handle.attrs[f"params.{field.name}"] = np.asarray(getattr(params, field.name))
        handle.attrs["dt"] = dt
        for name, value in analytic.items():
            handle.attrs[f"analytic.{name}"] = value
        handle.create_dataset("time", data=dt * np.arange(1, steps + 1))

    def write(first, chunk):
        length = len(chunk.diagnostics.substeps)
        for name in SERIES + DIAGNOSTICS:
            source = getattr(chunk, name) if name in SERIES else getattr(chunk.diagnostics, name)
            if name not in handle:
                handle.create_dataset(name, shape=(steps,) + source.shape[1:], dtype=source.dtype)
            handle[name][first : first + length] = source

    clock = time.perf_counter()
    _, trajectory = simulate_bodies(
        bodies,
        params,
        config,
        dt=dt,
        steps=steps,
        chunk_steps=1000,
        progress=progress,
        on_chunk=write if handle is not None else None,
    )
    wall = time.perf_counter() - clock
    if handle is not None:
        handle.close()
    measured = momentum_check(trajectory, analytic, float(bodies.position[0, -1]))
    errors = {"contact_impulse": measured["contact_impulse_error"], "energy": measured["energy_error"]}
    if resolved:
        measured.update(measure(trajectory, dt))
        for key in ("max_indentation", "peak_force", "contact_time"):
            errors[key] = measured[key] / analytic[key] - 1.0
            errors[f"gravity_{key}"] = measured[key] / analytic[f"gravity_{key}"] - 1.0
        errors["restitution"] = measured["restitution"] - 1.0
    summary = {
        "dimension": dimension,
        "spacing": spacing,
        "height": height,
        "relative_tolerance": relative_tolerance,
        "dt": dt,
        "resolved": resolved,
        "steps": steps,
        "wall_time_s": wall,
        "analytic": analytic,
        "measured": measured,
        "relative_error": errors,
    }
    return summary, trajectory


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
        summary, _ = run(dimension, spacing, height, 1e-6, progress=False)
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
        summary, _ = run(dimension, 0.05, height, tolerance, dt=1e-3, progress=False)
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
        result, trajectory = run(args.dimension, args.spacing, args.height, args.rtol, out=args.out)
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
