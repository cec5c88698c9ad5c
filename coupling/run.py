"""Run a scene through the stages it names, write its outputs and summarise it.

:func:`run` builds what a :class:`~coupling.scene_config.SceneConfig` names: the long-wave stage alone
(:func:`run_long_wave`), or one or two particle stages fed by the long-wave stage, by a constant inflow or by
nothing (water given at t = 0), with or without the deck. It writes into one directory ``utatsu_bridge.h5``
(:func:`write_main_file`: deck series, interface series, summary; schema in ``docs/output.md``), each particle
stage's snapshots in ``<stage>.h5`` with an XDMF sidecar, and the plots of :mod:`coupling.plots`; it returns a
:class:`RunResult`. :func:`print_summary` prints the summary on one screen.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import h5py
import jax
import numpy as np

from sphjax import RunWriter
from swe import run as run_swe
from swe.scenes import GAUGE_NAMES

from .deck import FORCE_WINDOW, running_mean, washed_away
from .interface import constant_inflow
from .pipeline import ChainStage, long_wave_scene, long_wave_series, run_particle_chain
from .plots import plot_deck, plot_gauges, plot_snapshots
from .scene_config import SceneConfig
from .stage import WaterBody

SNAPSHOT_INTERVAL = 0.25
"""Simulated time (s) between the particle snapshots a run writes."""

MAIN_FILE = "utatsu_bridge.h5"


@dataclasses.dataclass(frozen=True)
class RunResult:
    """What :func:`run` returns.

    ``summary``: the figures of the run (keys in ``docs/output.md``; JSON-serialisable), as written to
    the main file and printed by :func:`print_summary`; ``chain``: each particle stage as built and
    run (empty for a long-wave scene); ``series``: the deck's time series (:func:`deck_series`), or
    None without a deck; ``files``: the files written.
    """

    summary: dict
    chain: list[ChainStage]
    series: dict[str, np.ndarray] | None
    files: tuple[Path, ...]


def deck_series(chain: list[ChainStage]) -> dict[str, np.ndarray]:
    """Time series of the deck in the finest stage: time (s), displacement (m), rotation (°),
    velocity, angular velocity, the water's force (raw and its :data:`~coupling.deck.FORCE_WINDOW`
    running mean), the contact force (N per metre) and the water's moment."""
    final = chain[-1]
    result, stage = final.result, final.stage
    dt = stage.fluid_config.dt
    records = result.records
    time_s = (np.arange(result.steps) + 1) * dt
    start = np.asarray(stage.state.bodies.position[0])
    displacement = np.asarray(records["position"]) - start
    rotation = np.degrees(np.asarray(records["angle"]))
    fluid_force = np.asarray(result.diagnostics["fluid_force"])[:, 0, :]
    contact_force = np.asarray(result.diagnostics["rigid.contact_impulse"])[:, 0, :] / dt
    return {
        "time": time_s,
        "displacement": displacement,
        "rotation_deg": rotation,
        "velocity": np.asarray(records["velocity"]),
        "angular_velocity": np.asarray(records["angular_velocity"]),
        "fluid_force": fluid_force,
        "fluid_force_smoothed": running_mean(fluid_force, max(1, int(round(FORCE_WINDOW / dt)))),
        "contact_force": contact_force,
        "fluid_moment": np.asarray(result.diagnostics["fluid_moment"])[:, 0],
    }


def _particles(state):
    return state.fluid.particles if hasattr(state, "fluid") else state.particles


def summary(chain: list[ChainStage], series: dict | None, wall_time: float) -> dict:
    """The run's summary: per stage, and with a deck the deck's outcome (keys in docs/output.md)."""
    result = {
        "mode": None,
        "particles": int(sum(np.asarray(_particles(c.result.state).active).sum() for c in chain)),
        "steps": int(sum(c.result.steps for c in chain)),
        "stages": {
            c.name: {
                "spacing_m": c.stage.config.spacing,
                "steps": c.result.steps,
                "dt_s": c.stage.fluid_config.dt,
                "capacity": int(np.asarray(_particles(c.result.state).active).shape[0]),
                "wall_time_s": c.wall_time_s,
            }
            for c in chain
        },
        "wall_time_s": wall_time,
    }
    if series is None:
        return result
    final = chain[-1]
    span = final.stage.span
    smoothed = series["fluid_force_smoothed"]
    return {
        "max_rotation_deg": float(np.max(np.abs(series["rotation_deg"]))),
        "rotation_range_deg": [float(np.min(series["rotation_deg"])), float(np.max(series["rotation_deg"]))],
        "final_rotation_deg": float(series["rotation_deg"][-1]),
        "max_horizontal_force_N": float(np.max(np.abs(series["fluid_force"][:, 0]))),
        "max_vertical_force_N": float(np.max(np.abs(series["fluid_force"][:, 1]))),
        "max_horizontal_force_smoothed_N": float(np.max(np.abs(smoothed[:, 0]))),
        "max_vertical_force_smoothed_N": float(np.max(np.abs(smoothed[:, 1]))),
        "final_displacement_m": [float(v) for v in series["displacement"][-1]],
        "washed_away": washed_away(span, series["displacement"], series["rotation_deg"], final.result.ended is not None),
        "ended": final.result.ended,
        "simulated_s": float(series["time"][-1]),
        "forces_per": "metre of span (2D)",
        "deck_mass_kg_per_m": final.stage.deck_mass,
    } | result


def run(scene: SceneConfig, out: Path, *, progress: bool = True, first_series=None, water=None, mode: str = "scene") -> RunResult:
    """Run ``scene`` and write its outputs into the directory ``out`` (created if missing).

    ``first_series`` (an :class:`~coupling.interface.InflowSeries`) and ``water`` (moving water
    blocks) replace what the scene's ``[swe]`` or ``[inflow]`` sections would feed the first
    particle stage; ``mode`` is recorded in the summary. A failed step raises
    :class:`~sphjax.simulate.SimulationError`."""
    out.mkdir(parents=True, exist_ok=True)
    if not scene.particles:
        return run_long_wave(scene, out, progress=progress, mode=mode)
    began = time.perf_counter()
    stages = scene.particles
    durations = [scene.stage_duration(i) for i in range(len(stages))]
    long_wave = None
    if first_series is None and scene.swe is not None:
        first_series, long_wave, long_wave_time = long_wave_series(scene.swe, stages[0], durations[0])
        long_wave = (long_wave, first_series, long_wave_time)
    if first_series is None and scene.inflow is not None:
        first_series = constant_inflow(scene.inflow.surface, scene.inflow.velocity, durations[0])
        water = (WaterBody(x=(0.0, scene.inflow.front), z=(0.0, scene.inflow.surface), speed=scene.inflow.velocity),)
    frames = []
    writers = []

    def make_callback(index):
        def callback(state, records, diagnostics):
            writer = writers[index]
            if writer is not None:
                fluid_state = state.fluid if hasattr(state, "fluid") else state
                if writer.snapshot(fluid_state) and index == len(stages) - 1:
                    particles = fluid_state.particles
                    active = np.asarray(particles.active)
                    frames.append(
                        (
                            float(fluid_state.time),
                            np.asarray(particles.position)[active],
                            np.linalg.norm(np.asarray(particles.velocity)[active], axis=1),
                            np.asarray(particles.kind)[active],
                        )
                    )

        return callback

    chain = _run_with_writers(stages, first_series, durations, water or (), scene, out, writers, make_callback, progress)
    series = deck_series(chain) if scene.deck is not None else None
    wall = time.perf_counter() - began
    result = summary(chain, series, wall)
    result["mode"] = mode
    result["scene"] = scene.name
    if long_wave is not None:
        result["stages"] = {"swe": {"cell_size_m": scene.swe.cell_size, "dt_s": long_wave[0].config.time_step, "wall_time_s": long_wave[2]}} | result["stages"]
    files = [out / MAIN_FILE] + [path for writer in writers for path in (writer.path, writer.xdmf_path)]
    write_main_file(files[0], scene, chain, series, result, long_wave)
    if series is not None:
        files.append(out / "deck.png")
        plot_deck(series, files[-1], f"{scene.name}: deck of span 8")
    if frames:
        chosen = [frames[int(i)] for i in np.linspace(0, len(frames) - 1, min(6, len(frames)))]
        files.append(out / "snapshots.png")
        plot_snapshots(chosen, files[-1], chain[-1].stage)
    return RunResult(summary=result, chain=chain, series=series, files=tuple(files))


def _run_with_writers(stages, first_series, durations, water, scene, out, writers, make_callback, progress):
    """The particle chain with a :class:`~sphjax.RunWriter` per stage, opened when the stage is built
    (appended to ``writers``), its snapshots written by the chunk callbacks, closed at the end."""
    writers.extend([None] * len(stages))
    callbacks = [make_callback(index) for index in range(len(stages))]

    def opened(index, stage):
        params = getattr(stage.params, "inner", stage.params)
        params = getattr(params, "fluid", params)
        writer = RunWriter(out / f"{stages[index].name}.h5", stage.fluid_config, params, {"name": scene.name, "stage": stages[index].name}, interval=SNAPSHOT_INTERVAL)
        state = stage.state.fluid if hasattr(stage.state, "fluid") else stage.state
        writer.snapshot(state, force=True)
        return writer

    chain = run_particle_chain(
        stages,
        first_series,
        durations=durations,
        water=water,
        deck=scene.deck,
        progress=progress,
        callbacks=callbacks,
        on_build=lambda index, stage: writers.__setitem__(index, opened(index, stage)),
    )
    for index, link in enumerate(chain):
        writer = writers[index]
        history = {k.removeprefix("fluid."): v for k, v in link.result.diagnostics.items() if k.startswith("fluid.")}
        writer.diagnostics(history, config=link.result.fluid_config)
        writer.close()
    return chain


def run_long_wave(scene: SceneConfig, out: Path, *, progress: bool = True, mode: str = "scene") -> RunResult:
    """A scene of the long-wave stage alone: the bay scene's fault and gauges over ``swe.duration``;
    the point gauges and the interface series go into ``utatsu_bridge.h5`` (``/swe``), a plot of
    the gauges into ``gauges.png``. The result has no chain and no deck series."""
    swe = scene.swe
    began = time.perf_counter()
    bay = long_wave_scene(swe)
    cadence = bay.gauges.cadence
    steps = int(math.ceil(swe.duration / bay.config.time_step / cadence)) * cadence
    result = run_swe(bay.config, bay.params, bay.state, steps=steps, gauges=bay.gauges, progress=progress)
    result.raise_for_failure()
    wall = time.perf_counter() - began
    records = jax.tree_util.tree_map(np.asarray, result.records)
    with h5py.File(out / MAIN_FILE, "w") as f:
        f.attrs["format"] = "utatsu-bridge-run"
        f.attrs["format_version"] = 1
        f.attrs["scene"] = json.dumps(dataclasses.asdict(scene), default=str)
        group = f.create_group("swe")
        group.attrs["cell_size"] = swe.cell_size
        group.attrs["dt"] = bay.config.time_step
        group.attrs["fault"] = json.dumps(dataclasses.asdict(swe.fault))
        group.attrs["gauge_names"] = json.dumps(list(GAUGE_NAMES))
        group.attrs["gauge_points"] = json.dumps([list(p) for p in bay.gauges.points])
        group.create_dataset("time", data=result.times)
        for name in ("point_elevation", "line_elevation", "line_velocity_x", "line_velocity_y"):
            group.create_dataset(name, data=getattr(records, name))
    plot_gauges(result.times, records.point_elevation, GAUGE_NAMES, out / "gauges.png")
    figures = {
        "mode": mode,
        "scene": scene.name,
        "steps": steps,
        "stages": {"swe": {"cell_size_m": swe.cell_size, "dt_s": bay.config.time_step, "wall_time_s": wall}},
        "max_gauge_elevation_m": {name: float(records.point_elevation[:, k].max()) for k, name in enumerate(GAUGE_NAMES)},
        "wall_time_s": wall,
    }
    with h5py.File(out / MAIN_FILE, "a") as f:
        f.attrs["summary"] = json.dumps(figures)
    return RunResult(summary=figures, chain=[], series=None, files=(out / MAIN_FILE, out / "gauges.png"))


def write_main_file(path: Path, scene: SceneConfig, chain, series: dict | None, result: dict, long_wave=None) -> None:
    """The run's main HDF5 file (``docs/output.md``, ``utatsu_bridge.h5``): the scene and ``result``
    (the summary) as attributes, the deck's ``series``, each stage's inflow series and counts with
    an external link to its snapshot file, and with ``long_wave`` (the long-wave scene, the
    interface series, its wall time) the interface series in ``/swe``."""
    with h5py.File(path, "w") as f:
        if long_wave is not None:
            swe_scene, interface, wall = long_wave
            group = f.create_group("swe")
            group.attrs["cell_size"] = scene.swe.cell_size
            group.attrs["dt"] = swe_scene.config.time_step
            group.attrs["fault"] = json.dumps(dataclasses.asdict(scene.swe.fault))
            group.attrs["interface_start"] = scene.swe.interface.start
            group.attrs["wall_time_s"] = wall
            group.create_dataset("interface_time", data=np.asarray(interface.time) + scene.swe.interface.start)
            group.create_dataset("interface_depth", data=np.asarray(interface.surface)[:, 0] - float(scene.particles[0].bed_height(scene.particles[0].face)))
            group.create_dataset("interface_velocity", data=np.asarray(interface.velocity)[:, 0])
        f.attrs["format"] = "utatsu-bridge-run"
        f.attrs["format_version"] = 1
        f.attrs["scene"] = json.dumps(dataclasses.asdict(scene), default=str)
        f.attrs["summary"] = json.dumps(result)
        if series is not None:
            deck = f.create_group("deck")
            for name, values in series.items():
                deck.create_dataset(name, data=values)
            deck.attrs["geometry"] = json.dumps(chain[-1].stage.span.to_dict())
            deck.attrs["mass_kg_per_m"] = chain[-1].stage.deck_mass
        stages = f.create_group("stages")
        for link in chain:
            group = stages.create_group(link.name)
            if link.series is not None:
                feed = group.create_group("inflow")
                feed.create_dataset("time", data=np.asarray(link.series.time))
                feed.create_dataset("surface", data=np.asarray(link.series.surface))
                feed.create_dataset("velocity", data=np.asarray(link.series.velocity))
            for key in ("inflow.emitted", "inflow.absorbed", "inflow.outflow"):
                if key in link.result.diagnostics:
                    group.create_dataset(key.split(".")[1], data=link.result.diagnostics[key])
            group.attrs["spacing"] = link.stage.config.spacing
            group.attrs["dt"] = link.stage.fluid_config.dt
            group["snapshots"] = h5py.ExternalLink(f"{link.name}.h5", "/")


def print_summary(result: dict) -> None:
    """Print a run's summary (:attr:`RunResult.summary`) on one screen: the stages, and with a deck
    whether it was washed away, its rotation, displacement, the water's largest force and its weight."""
    print(f"scene {result['scene']} ({result['mode']})")
    for name, info in result["stages"].items():
        if name == "swe":
            print(f"  stage swe        cells {info['cell_size_m']:g} m, steps of {info['dt_s']:.3g} s, {info['wall_time_s']:.1f} s")
            continue
        print(f"  stage {name:10s} spacing {info['spacing_m']:g} m, {info['steps']} steps of {info['dt_s'] * 1e3:.3g} ms, {info['wall_time_s']:.1f} s")
    if "washed_away" not in result:
        print(f"  particles {result.get('particles', 0)} active at the end, steps {result.get('steps', 0)}, wall time {result['wall_time_s']:.1f} s")
        return
    print(f"  deck washed away      {result['washed_away']}" + (f" ({result['ended']} at t = {result['simulated_s']:.2f} s)" if result["ended"] else ""))
    low, high = result["rotation_range_deg"]
    print(f"  max rotation          {result['max_rotation_deg']:.1f}° (between {low:.1f}° and {high:.1f}°, final {result['final_rotation_deg']:.1f}°; landward < 0)")
    dx, dz = result["final_displacement_m"]
    print(f"  final displacement    {dx:.2f} m landward, {dz:.2f} m up")
    print(f"  max water force       {result['max_horizontal_force_N'] / 1e3:.0f} kN/m horizontal, {result['max_vertical_force_N'] / 1e3:.0f} kN/m vertical")
    print(f"  ({FORCE_WINDOW * 1e3:.0f} ms mean)       {result['max_horizontal_force_smoothed_N'] / 1e3:.0f} kN/m horizontal, {result['max_vertical_force_smoothed_N'] / 1e3:.0f} kN/m vertical")
    print(f"  deck weight           {result['deck_mass_kg_per_m'] * 9.81 / 1e3:.0f} kN/m")
    capacity = sum(info["capacity"] for name, info in result["stages"].items() if name != "swe")
    print(f"  particles {result['particles']} active at the end ({capacity} slots), steps {result['steps']}, wall time {result['wall_time_s']:.1f} s")
