"""The seed's stage as the 3D span and as the 2D slice: one run of each, their figures and the comparison.

:func:`run_one` builds one stage of :func:`coupling.bridge_scenes.build_seed_stage` ("3d", "2d" or
"2d_cfl<number>") and runs it; :func:`compare` runs several, writes ``bridge_3d.png``,
``snapshots_3d.png`` and ``bridge_3d.h5`` and returns the figures of each run, the ratios of the 3D
span's to the 2D slice's (:func:`comparison`) and the slice's spread over CFL numbers (:func:`spread`).
Rotations are about the span axis y with the 2D sign (+ from x towards z); forces are per metre of span.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import h5py
import numpy as np

from .bridge_scenes import build_seed_stage
from .deck import FORCE_WINDOW, running_mean, washed_away
from .pipeline import deck_observer, run_stage
from .plots import plot_span_comparison, plot_span_snapshots
from .rigid import rotation_matrix

RUNS = ("3d", "2d")


def deck_series(stage, result, steps: int) -> dict[str, np.ndarray]:
    """The deck's series: time (s), displacement (m; x landward, z up, and y along the span in 3D),
    rotation about y (°, 2D sign), the tilt of the span axis (3D, °) and the water's and the
    contacts' forces per metre of span (N/m; x, z)."""
    dim = stage.config.dim
    dt = stage.fluid_config.dt
    records = result.records
    start = np.asarray(stage.state.bodies.position[0])
    displacement = np.asarray(records["position"]) - start
    fluid = np.asarray(result.diagnostics["fluid_force"])[:, 0, :]
    contact = np.asarray(result.diagnostics["rigid.contact_impulse"])[:, 0, :] / dt
    series = {"time": (np.arange(steps) + 1) * dt}
    if dim == 3:
        rotation = np.asarray(rotation_matrix(np.asarray(records["angle"]), 3))
        series["rotation_deg"] = np.degrees(np.unwrap(np.arctan2(rotation[:, 2, 0], rotation[:, 0, 0])))
        series["span_axis_tilt_deg"] = np.degrees(np.arccos(np.clip(rotation[:, 1, 1], -1.0, 1.0)))
        series["lateral_displacement"] = displacement[:, 1]
        length = stage.span.span_length
        displacement, fluid, contact = displacement[:, [0, 2]], fluid[:, [0, 2]] / length, contact[:, [0, 2]] / length
    else:
        series["rotation_deg"] = np.degrees(np.asarray(records["angle"]))
    series["displacement"] = displacement
    series["fluid_force"] = fluid
    series["fluid_force_smoothed"] = running_mean(fluid, max(1, round(FORCE_WINDOW / dt)))
    series["contact_force"] = contact
    return series


def summary(stage, result, series, steps: int, wall: float, build_time: float) -> dict:
    """One run's figures: the deck's outcome (per metre of span), the particles, steps and times (s)."""
    dim = stage.config.dim
    per_metre = stage.deck_mass / (stage.span.span_length if dim == 3 else 1.0)
    smoothed = series["fluid_force_smoothed"]
    particles = stage.state.fluid.particles
    out = {
        "dim": dim,
        "spacing_m": stage.config.spacing,
        "max_rotation_deg": float(np.max(np.abs(series["rotation_deg"]))),
        "final_rotation_deg": float(series["rotation_deg"][-1]),
        "final_displacement_m": [float(v) for v in series["displacement"][-1]],
        "max_horizontal_force_N_per_m": float(np.max(np.abs(series["fluid_force"][:, 0]))),
        "max_vertical_force_N_per_m": float(np.max(np.abs(series["fluid_force"][:, 1]))),
        "max_horizontal_force_smoothed_N_per_m": float(np.max(np.abs(smoothed[:, 0]))),
        "max_vertical_force_smoothed_N_per_m": float(np.max(np.abs(smoothed[:, 1]))),
        "washed_away": washed_away(stage.span, series["displacement"], series["rotation_deg"]),
        "deck_mass_kg_per_m": per_metre,
        "particles": int(particles.capacity),
        "fluid_particles_end": int(np.sum(np.asarray(result.state.fluid.particles.is_fluid))),
        "steps": steps,
        "dt_s": stage.fluid_config.dt,
        "ppe_iterations_mean": float(np.mean(result.diagnostics["fluid.ppe_iterations"])),
        "wall_time_s": wall,
        "build_time_s": build_time,
    }
    end = result.state.fluid.particles
    water = np.asarray(end.position)[np.asarray(end.is_fluid)]
    out["highest_water_end_m"] = float(water[:, -1].max()) if len(water) else None
    if dim == 3:
        outside = (water[:, 1] < 0.0) | (water[:, 1] > stage.config.width)
        out["water_particles_past_side_walls_end"] = int(np.sum(outside))
        out["max_span_axis_tilt_deg"] = float(np.max(series["span_axis_tilt_deg"]))
        out["final_lateral_displacement_m"] = float(series["lateral_displacement"][-1])
        out["channel_width_m"] = stage.config.width
    return out


def run_one(run: str, spacing: float, duration: float, width: float, length: float, *, progress=True, frames=None):
    """Build and run the stage of ``run`` for ``duration`` s; returns (its :func:`summary` with the
    CPU time, its :func:`deck_series`, the built stage). Appends (time, positions, kinds) of the
    active particles at half the duration and at its end to ``frames`` if given."""
    began, cpu = time.perf_counter(), time.process_time()
    stage = build_seed_stage(run, spacing, duration, width, length)
    built = time.perf_counter()
    steps = max(1, round(duration / stage.fluid_config.dt))
    targets = [0.5 * duration, duration]

    def keep_frame(state, records, diagnostics):
        fluid_state = state.fluid
        t = float(fluid_state.time)
        if frames is not None and targets and t >= targets[0] - 0.5 * stage.fluid_config.dt:
            targets.pop(0)
            particles = fluid_state.particles
            active = np.asarray(particles.active)
            frames.append((t, np.asarray(particles.position)[active], np.asarray(particles.kind)[active]))

    result = run_stage(
        stage.make_step,
        stage.state,
        stage.params,
        stage.fluid_config,
        steps=steps,
        chunk=25,
        observe=deck_observer,
        callback=keep_frame,
        progress=progress,
        label=run,
    )
    done = time.perf_counter()
    series = deck_series(stage, result, steps)
    info = summary(stage, result, series, steps, done - began, built - began)
    info["cpu_time_s"] = time.process_time() - cpu
    return info, series, stage


def comparison(results: dict) -> dict:
    """Ratios of the 3D span's figures to the 2D slice's (same pads)."""
    three, two = results["3d"], results["2d"]
    out = {}
    for key in (
        "max_rotation_deg",
        "max_horizontal_force_N_per_m",
        "max_vertical_force_N_per_m",
        "max_horizontal_force_smoothed_N_per_m",
        "max_vertical_force_smoothed_N_per_m",
    ):
        out[f"{key}_3d_over_2d"] = three[key] / two[key] if two[key] else None
    out["final_horizontal_displacement_3d_over_2d"] = (
        three["final_displacement_m"][0] / two["final_displacement_m"][0] if two["final_displacement_m"][0] else None
    )
    out["wall_time_3d_over_2d"] = three["wall_time_s"] / two["wall_time_s"]
    out["particles_3d_over_2d"] = three["particles"] / two["particles"]
    return out


SPREAD_KEYS = (
    "max_rotation_deg",
    "final_rotation_deg",
    "max_horizontal_force_N_per_m",
    "max_vertical_force_N_per_m",
    "max_horizontal_force_smoothed_N_per_m",
    "max_vertical_force_smoothed_N_per_m",
)


def spread(results: dict) -> dict:
    """[min, max] of each figure over the 2D slice at the seed's CFL and the other CFL numbers'
    runs ("2d_cfl<number>"): how far the slice's answer moves when only the time step changes."""
    runs = [info for run, info in results.items() if run == "2d" or run.startswith("2d_cfl")]
    out = {key: [min(r[key] for r in runs), max(r[key] for r in runs)] for key in SPREAD_KEYS}
    for axis, name in ((0, "final_horizontal_displacement_m"), (1, "final_vertical_displacement_m")):
        values = [r["final_displacement_m"][axis] for r in runs]
        out[name] = [min(values), max(values)]
    out["runs"] = len(runs)
    return out


def write(path: Path, results: dict, all_series: dict, settings: dict) -> None:
    """``bridge_3d.h5``: the settings and ``results`` as JSON attributes, one group of series per run."""
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "bridge-3d-comparison"
        f.attrs["settings"] = json.dumps(settings)
        f.attrs["summary"] = json.dumps(results)
        for run, series in all_series.items():
            group = f.create_group(run)
            for name, values in series.items():
                group.create_dataset(name, data=values)


def compare(
    runs, spacing: float, duration: float, width: float, length: float, out: Path, *, spread_cfl=(), progress=True
) -> dict:
    """Run each of ``runs`` ("3d", "2d") and the 2D slice at each CFL number of ``spread_cfl``, at
    ``spacing`` (m) for ``duration`` (s) on a stage ``length`` m long (3D: ``width`` m wide); write
    the plots and ``bridge_3d.h5`` into ``out``. Returns {"settings", "runs": figures per run, and
    where the runs allow "spread_2d" (:func:`spread`) and "comparison" (:func:`comparison`)}."""
    out.mkdir(parents=True, exist_ok=True)
    settings = {"spacing": spacing, "duration": duration, "width": width, "length": length}
    results = {"settings": settings, "runs": {}}
    all_series = {}
    frames = []
    stage_3d = None
    for run in runs:
        info, series, stage = run_one(
            run, spacing, duration, width, length, progress=progress, frames=frames if run == "3d" else None
        )
        results["runs"][run] = info
        all_series[run] = series
        if run == "3d":
            stage_3d = stage
    for cfl in spread_cfl:
        run = f"2d_cfl{cfl:g}"
        info, series, _ = run_one(run, spacing, duration, width, length, progress=progress)
        results["runs"][run] = info
        all_series[run] = series
    if "2d" in results["runs"] and spread_cfl:
        results["spread_2d"] = spread(results["runs"])
    if "3d" in results["runs"] and "2d" in results["runs"]:
        results["comparison"] = comparison(results["runs"])
    plot_span_comparison(all_series, out / "bridge_3d.png", f"Seed inflow at {spacing:g} m: the 3D span against the 2D slice")
    if frames:
        plot_span_snapshots(frames, stage_3d, out / "snapshots_3d.png")
    write(out / "bridge_3d.h5", results, all_series, settings)
    return results


def print_summary(results: dict) -> None:
    """Print :func:`compare`'s figures as a table, one column per run, then the 3D span's drift, the
    2D slice's spread and the ratios."""
    print(f"{'':32s}" + "".join(f"{run:>14s}" for run in results["runs"]))
    rows = (
        ("particles", "particles", "{:.0f}"),
        ("steps", "steps", "{:.0f}"),
        ("wall time (s)", "wall_time_s", "{:.1f}"),
        ("CPU time (s)", "cpu_time_s", "{:.1f}"),
        ("final displacement x (m)", ("final_displacement_m", 0), "{:.2f}"),
        ("final displacement z (m)", ("final_displacement_m", 1), "{:.2f}"),
        ("max rotation about y (°)", "max_rotation_deg", "{:.1f}"),
        ("final rotation (°)", "final_rotation_deg", "{:.1f}"),
        ("max horizontal force (kN/m)", "max_horizontal_force_N_per_m", "{:.0f}"),
        ("max vertical force (kN/m)", "max_vertical_force_N_per_m", "{:.0f}"),
        ("  50 ms mean, horizontal", "max_horizontal_force_smoothed_N_per_m", "{:.0f}"),
        ("  50 ms mean, vertical", "max_vertical_force_smoothed_N_per_m", "{:.0f}"),
        ("washed away", "washed_away", "{}"),
    )
    for label, key, form in rows:
        cells = []
        for run in results["runs"]:
            info = results["runs"][run]
            value = info[key[0]][key[1]] if isinstance(key, tuple) else info[key]
            if "force" in label or "kN" in label or label.startswith("  50"):
                value = value / 1e3
            cells.append(f"{form.format(value):>14s}")
        print(f"{label:32s}" + "".join(cells))
    if "3d" in results["runs"]:
        three = results["runs"]["3d"]
        print(
            f"3D: span-axis tilt up to {three['max_span_axis_tilt_deg']:.2f}°, lateral drift "
            f"{three['final_lateral_displacement_m']:.3f} m, {three['water_particles_past_side_walls_end']} water "
            "particles past the side walls at the end"
        )
    if "spread_2d" in results:
        print(f"2D slice over {results['spread_2d']['runs']} CFL numbers (min, max):")
        for key, value in results["spread_2d"].items():
            if key != "runs":
                print(f"  {key:48s} {value[0]:.4g} .. {value[1]:.4g}")
    for key, value in results.get("comparison", {}).items():
        print(f"  {key:48s} {value:.3g}" if value is not None else f"  {key:48s} -")
