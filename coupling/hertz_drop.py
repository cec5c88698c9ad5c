"""A concrete block dropped on a concrete plate (no fluid), against Hertz's analytic impact.

The block's bottom layer of N particles meets the plate together, so the impact is that of a mass m on a spring
N k δ^(3/2) (per metre of depth in 2D: N k δ^(3/2) / dx) at the speed v0 = √(2 g h) gained in the fall:
δ_max = (5 m v0² / (4 N k))^(2/5), F_max = N k δ_max^(3/2), contact time 2.9433 δ_max / v0 (:func:`build`), and
the same impact with gravity during the contact as a tightly solved 1-DOF ODE. :func:`run_drop` simulates one
drop and measures it (:func:`measure`, :func:`momentum_check`).
"""

import dataclasses
import json
import time

import h5py
import numpy as np
from scipy.integrate import solve_ivp

from .contact import particle_stiffness
from .lattice import box_particles
from .motion import simulate_bodies
from .rigid import RigidConfig, make_bodies, mass_properties, rigid_params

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


def run_drop(dimension, spacing, height, relative_tolerance, *, dt=None, out=None, progress=True):
    """One drop; returns (summary dict, trajectory).  Writes ``hertz_drop.h5`` into the directory `out`
    chunk by chunk when it is given.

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
