"""Measured runs for the studies: a still-water tank's figures, a dam break's surge front, guarded runs.

* :func:`run_tank` runs a :func:`sphjax.scenes.hydrostatic_tank` scene and reports its hydrostatic pressure
  error, density deviation, settled level, spurious currents and solver statistics (:func:`tank_snapshot`
  measures one state), or the failure that stopped it;
* :class:`FrontRecorder` is a ``simulate`` callback that measures a dam break's surge front
  (``sphjax.martin_moyce.surge_front``) after every chunk, writes the run's snapshots and keeps the states
  of chosen times for figures;
* :func:`guarded_simulate` is ``sphjax.simulate`` with its warnings recorded and its refusals and failures
  returned as values; :func:`solver_statistics` and :func:`stepping_seconds` summarise a run's pressure
  solves and its wall time without compilation.
"""

from __future__ import annotations

import time
import warnings
from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np

from . import martin_moyce
from .isph import ISPHConfig
from .neighbors import build_neighbor_list
from .operators import make_pairs, summation_density
from .simulate import SimulationError, simulate

#: interior particles lie more than this many kernel supports (2h) below the nominal surface, so
#: that no truncated support near the free surface enters the pressure and density figures
INTERIOR_SUPPORTS = 2.0
#: seconds between the tank's samples (one chunk of steps)
SAMPLE_SECONDS = 0.02


@lru_cache(maxsize=16)
def _density_function(config: ISPHConfig):
    """Jitted summation density (kg/m^d) of all particles for ``config``."""
    neighbor_capacity, cell_capacity = config.capacities
    kernel, h = config.kernel_function, config.smoothing_length
    self_weight = float(kernel.value(jnp.zeros(()), h))

    @jax.jit
    def density(position, active, rho0):
        neighbors = build_neighbor_list(position, active, config.grid, neighbor_capacity, cell_capacity)
        pairs = make_pairs(position, neighbors, kernel, h)
        return summation_density(pairs, rho0 * config.particle_volume, self_weight)

    return density


def tank_snapshot(state, params, config, depth: float, width: float) -> dict:
    """Hydrostatic pressure error, density deviation, top speed and kinetic energy of one tank state
    (``depth`` and ``width`` of the water in m; the tank's floor is at 0 and its side walls at 0 and ``width``).

    Keys: ``pressure_error`` (RMS of p - rho0 g (H - y) over interior fluid, more than
    :data:`INTERIOR_SUPPORTS` kernel supports below H, relative to rho0 g H), ``density_deviation_mean`` and
    ``_max`` (|rho - rho0| / rho0 of the summation density over the same particles), ``level`` (99.5th
    percentile of fluid heights + dx/2), ``max_speed``, ``kinetic_energy`` (J, per metre of depth in 2D) and
    ``fluid_left_tank`` (fluid particles beyond a side wall or below the floor)."""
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
    """Run a ``hydrostatic_tank`` scene for ``duration`` s from rest and measure it.

    On success (``ok`` True): the :func:`tank_snapshot` figures averaged over the samples (every
    ``sample_seconds``) in the last quarter of the run (``pressure_error_mean``, ``density_deviation_mean``,
    ``density_deviation_max``) and at the end (``pressure_error_end``, ``level_end``, ``max_speed_end``,
    ``kinetic_energy_end``, ``fluid_left_tank``), with ``steps``, ``dt``, ``particles``, ``wall_s``,
    ``stepping_s`` (:func:`stepping_seconds`), ``warnings`` and the :func:`solver_statistics`. On failure
    (``ok`` False): ``steps``, ``dt``, ``particles`` and :func:`guarded_simulate`'s failure record.
    """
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
    where ``failure`` has ok=False, the error's type and message, the failing step, wall_s and warnings;
    ``warnings`` lists each warning category once with its count and first message.
    """
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            final, config_out, diagnostics = simulate(
                state, params, config, steps=steps, chunk=chunk, callback=callback, progress=progress
            )
        except (SimulationError, ValueError) as error:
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


class FrontRecorder:
    """A ``sphjax.simulate`` callback for a dam break: the surge front after every chunk, the snapshots, and
    the states nearest ``panel_times`` for figures.

    ``writer`` is a :class:`sphjax.RunWriter` (each call offers it a snapshot); ``dx`` the particle spacing,
    ``column`` the column's width a (m) and ``gravity`` g (m/s²). After the run, ``front`` holds (t, T, Z)
    per chunk, T = t √(2g/a) and Z = x / a (``sphjax.martin_moyce``), and ``panels`` maps each reached panel
    time to the first state at or after it (time, and position, pressure and kind of the active particles).
    """

    def __init__(self, writer, dx: float, column: float, gravity: float, panel_times=()):
        self.writer = writer
        self.dx, self.column, self.gravity = dx, column, gravity
        self.panel_times = tuple(panel_times)
        self.front: list[tuple[float, float, float]] = []
        self.panels: dict[float, dict] = {}

    def keep_panel(self, state) -> None:
        """Keep ``state`` for every panel time it is the first to reach (within half a step)."""
        t = float(state.time)
        dt = self.writer.config.dt
        for target in self.panel_times:
            if target not in self.panels and t >= target - 0.5 * dt:
                particles = state.particles
                active = np.asarray(particles.active)
                self.panels[target] = {
                    "time": t,
                    "position": np.asarray(particles.position)[active],
                    "pressure": np.asarray(particles.pressure)[active],
                    "kind": np.asarray(particles.kind)[active],
                }

    def __call__(self, state, diagnostics=None) -> None:
        position = np.asarray(state.particles.position)
        fluid = np.asarray(state.particles.is_fluid)
        z = martin_moyce.surge_front(position[:, 0], position[:, -1], fluid, self.dx, 0.0, self.column)
        t = float(state.time)
        self.front.append((t, float(martin_moyce.dimensionless_time(t, self.column, self.gravity)), z))
        self.writer.snapshot(state)
        self.keep_panel(state)
