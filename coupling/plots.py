"""The bridge runs' figures, written as PNG files (matplotlib figures without pyplot: no backend is chosen or changed).

- :func:`plot_deck`, :func:`plot_snapshots`, :func:`plot_gauges`: a scene run (:func:`coupling.run.run`);
- :func:`plot_span_comparison`, :func:`plot_span_snapshots`: the 3D span against the 2D slice (:mod:`coupling.run3d`);
- :func:`plot_threshold_runs`: the runs of a washaway-threshold search (:mod:`coupling.threshold`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from sphjax import BODY, FLUID

from .deck import FORCE_WINDOW


def _save(figure: Figure, path: Path, dpi: int) -> None:
    figure.tight_layout()
    figure.savefig(path, dpi=dpi)


def plot_deck(series: dict, path: Path, title: str) -> None:
    """The deck's displacement, rotation and water force (raw and running mean, kN/m) against time."""
    t = series["time"]
    figure = Figure(figsize=(7, 8))
    axes = figure.subplots(3, 1, sharex=True)
    axes[0].plot(t, series["displacement"][:, 0], label="horizontal (landward +)")
    axes[0].plot(t, series["displacement"][:, 1], label="vertical (up +)")
    axes[0].set_ylabel("deck displacement (m)")
    axes[0].legend()
    axes[1].plot(t, series["rotation_deg"])
    axes[1].set_ylabel("rotation (°, + anticlockwise)")
    for k, name in enumerate(("horizontal", "vertical")):
        axes[2].plot(t, series["fluid_force"][:, k] / 1e3, lw=0.5, alpha=0.4, color=f"C{k}")
        axes[2].plot(t, series["fluid_force_smoothed"][:, k] / 1e3, color=f"C{k}", label=f"{name} ({FORCE_WINDOW * 1e3:.0f} ms mean)")
    axes[2].set_ylabel("water force (kN/m)")
    axes[2].set_xlabel("time (s)")
    axes[2].legend()
    figure.suptitle(title)
    _save(figure, path, 120)


def plot_snapshots(frames: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]], path: Path, stage) -> None:
    """Snapshots of a 2D stage, three to a row: ``frames`` of (time, positions, speeds, kinds) of the
    active particles; water coloured by speed, walls grey, the body red."""
    count = len(frames)
    top_speed = 0.5 * stage.fluid_config.velocity_scale
    columns = min(3, count)
    rows = math.ceil(count / columns)
    figure = Figure(figsize=(5 * columns, 3 * rows))
    axes = figure.subplots(rows, columns, squeeze=False)
    for axis, (t, position, speed, kind) in zip(axes.ravel(), frames):
        fluid = kind == FLUID
        axis.scatter(
            position[fluid, 0], position[fluid, 1], c=speed[fluid], s=1, cmap="viridis", vmin=0, vmax=top_speed
        )
        axis.scatter(position[~fluid & (kind != BODY), 0], position[~fluid & (kind != BODY), 1], s=1, c="0.5")
        axis.scatter(position[kind == BODY, 0], position[kind == BODY, 1], s=2, c="C3")
        axis.set_title(f"t = {t:.2f} s")
        axis.set_aspect("equal")
        axis.set_xlim(stage.fluid_config.domain_lo[0], stage.fluid_config.domain_hi[0])
        axis.set_ylim(stage.fluid_config.domain_lo[1], min(stage.fluid_config.domain_hi[1], 0.75 * stage.config.height))
    for axis in axes.ravel()[count:]:
        axis.axis("off")
    _save(figure, path, 110)


def plot_gauges(times: np.ndarray, elevation: np.ndarray, names, path: Path) -> None:
    """The long-wave stage's point gauges: elevation (m) against minutes after the rupture."""
    figure = Figure(figsize=(7, 3.5))
    axis = figure.subplots()
    for index, name in enumerate(names):
        axis.plot(times / 60.0, elevation[:, index], label=name)
    axis.set_xlabel("time after the rupture (min)")
    axis.set_ylabel("elevation (m)")
    axis.legend()
    _save(figure, path, 120)


def _panels(series: dict) -> list[np.ndarray]:
    """What each panel shows: landward and upward displacement, rotation, smoothed forces (kN/m)."""
    force = series["fluid_force_smoothed"] / 1e3
    return [series["displacement"][:, 0], series["displacement"][:, 1], series["rotation_deg"], force[:, 0], force[:, 1]]


def plot_span_comparison(all_series: dict, path: Path, title: str) -> None:
    """The deck's series of the 3D span and the 2D slice; the 2D runs at other CFL numbers as a
    shaded band (their range at each time, on the slice's time grid)."""
    figure = Figure(figsize=(11, 7))
    axes = figure.subplots(2, 2, sharex=True)
    where = [(axes[0, 0], "-"), (axes[0, 0], ":"), (axes[0, 1], "-"), (axes[1, 0], "-"), (axes[1, 1], "-")]
    spread = [run for run in all_series if run == "2d" or run.startswith("2d_cfl")]
    if len(spread) > 1:
        t = all_series["2d"]["time"]
        curves = [
            [np.interp(t, all_series[run]["time"], values) for values in _panels(all_series[run])] for run in spread
        ]
        for k, (axis, _) in enumerate(where):
            stack = np.stack([c[k] for c in curves])
            label = f"2D slice, CFL {', '.join(r.removeprefix('2d_cfl') for r in spread if r != '2d')}, 0.2"
            axis.fill_between(t, stack.min(axis=0), stack.max(axis=0), color="C1", alpha=0.2, lw=0, label=label if k == 2 else None)
    for run, color, label in (("3d", "C0", "3D span"), ("2d", "C1", "2D slice")):
        if run not in all_series:
            continue
        t = all_series[run]["time"]
        for k, ((axis, style), values) in enumerate(zip(where, _panels(all_series[run]))):
            axis.plot(t, values, color=color, ls=style, lw=1.6 if style == "-" else 1.0, label=label if k == 2 else None)
    axes[0, 0].set_ylabel("deck displacement (m)\nlandward (solid), up (dotted)")
    axes[0, 1].set_ylabel("rotation about y (°, + anticlockwise)")
    axes[1, 0].set_ylabel(f"horizontal water force (kN/m, {FORCE_WINDOW * 1e3:.0f} ms mean)")
    axes[1, 1].set_ylabel(f"vertical water force (kN/m, {FORCE_WINDOW * 1e3:.0f} ms mean)")
    for axis in axes[1]:
        axis.set_xlabel("time (s)")
    axes[0, 1].legend(fontsize=8)
    figure.suptitle(title)
    _save(figure, path, 120)


def plot_span_snapshots(frames, stage, path: Path) -> None:
    """Side view of the water within 2 m of mid-span and top view of all of it (piers in grey), at
    each of ``frames`` (time, positions, kinds) of a 3D stage."""
    figure = Figure(figsize=(13, 3.2 * len(frames)))
    axes = figure.subplots(len(frames), 2, squeeze=False)
    mid = float(np.asarray(stage.state.bodies.position[0])[1])
    for row, (t, position, kind) in zip(axes, frames):
        fluid, body = kind == FLUID, kind == BODY
        near = np.abs(position[:, 1] - mid) < 2.0
        wall = ~fluid & ~body & near & (position[:, 1] >= 0) & (position[:, 1] <= stage.config.width)
        row[0].scatter(position[fluid & near, 0], position[fluid & near, 2], s=2, c="C0")
        row[0].scatter(position[wall, 0], position[wall, 2], s=2, c="0.5")
        row[0].scatter(position[body, 0], position[body, 2], s=2, c="C3")
        row[0].set_title(f"t = {t:.2f} s, |y − {mid:.0f} m| < 2 m (side)")
        row[0].set_aspect("equal")
        row[1].scatter(stage.structure[:, 0], stage.structure[:, 1], s=2, c="0.5")
        row[1].scatter(position[fluid, 0], position[fluid, 1], s=1, c=position[fluid, 2], cmap="viridis", vmin=0, vmax=20)
        row[1].scatter(position[body, 0], position[body, 1], s=2, c="C3")
        row[1].set_title(f"t = {t:.2f} s (top, colour: z)")
        row[1].set_aspect("equal")
    _save(figure, path, 100)


def plot_threshold_runs(runs: list[dict], bracket, path: Path, title: str, criterion: str = "washed_away") -> None:
    """Final horizontal displacement and maximum rotation of the deck against inflow velocity, each
    run (:func:`coupling.threshold.deck_run`) marked washed away, dislodged (off its bearings, still
    on the cap) or kept, with the threshold's ``bracket`` (m/s) shaded."""
    order = np.argsort([r["velocity_m_s"] for r in runs])
    velocity = np.array([runs[i]["velocity_m_s"] for i in order])
    shift = np.array([runs[i]["final_displacement_m"][0] for i in order])
    rotation = np.array([runs[i]["max_rotation_deg"] for i in order])
    washed = np.array([runs[i]["washed_away"] for i in order])
    loose = np.array([runs[i]["dislodged"] for i in order]) & ~washed
    kept = ~washed & ~loose
    figure = Figure(figsize=(6.5, 6))
    axes = figure.subplots(2, 1, sharex=True)
    panels = ((axes[0], shift, "final horizontal\ndisplacement (m, landward +)"), (axes[1], rotation, "max |rotation| (°)"))
    for axis, values, label in panels:
        axis.plot(velocity, values, color="0.6", lw=0.8)
        axis.plot(velocity[kept], values[kept], "o", color="C0", label="kept")
        axis.plot(velocity[loose], values[loose], "^", color="C1", ms=7, label="dislodged, on the cap")
        axis.plot(velocity[washed], values[washed], "x", color="C3", ms=8, mew=2, label="washed away")
        axis.axvspan(*bracket, color="C2", alpha=0.2, label=f"threshold bracket ({criterion})")
        axis.set_ylabel(label)
    axes[0].axhline(4.3, color="0.3", ls=":", lw=0.8, label="half the pier cap (4.3 m)")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("inflow velocity (m/s)")
    figure.suptitle(title)
    _save(figure, path, 120)
