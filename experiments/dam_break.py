"""Collapse of a water column (dam break) against Martin & Moyce (1952): the surge front Z(T).

    python -m experiments.dam_break [--dim 2|3] [--resolution N] [--time 0.68] [--out output/dam_break]
                                    [--json PATH] [--relaxation ALPHA]
                                    [--free-surface held|deficit]

A column a = 1 m wide and 2a high (3D: a/2 across) collapses in a closed tank 4a long
(sphjax.scenes.dam_break); ``--resolution`` is a / dx (default 40 in 2D, 10 in 3D). The front is
measured after every chunk of steps (about every 0.015 s) with sphjax.martin_moyce.surge_front,
as T = t sqrt(2 g / a) and Z = x / a, and compared with Martin & Moyce by front_rms, without and
with the usual T + 0.175 gate shift, over 0.4 <= T <= 3 (the default 0.68 s reaches T = 3.0).

Writes OUT/run.h5 (snapshots after every chunk unless --snapshot-interval; + run.xdmf for ParaView), OUT/snapshots.png (t = 0, 0.2, 0.4, 0.6 s, coloured by
pressure, walls grey), OUT/front.png (Z against T with the data), prints a summary and with --json
the metrics (keys in docs/output.md, "Particle runs"). ``stepping_time_s`` times the simulation after
its first chunk, which carries the compilation (``first_chunk_time_s``; ``compile_time_s`` is that
less the mean time of a chunk). The front is recorded by ``sphjax.studies.FrontRecorder`` and scored by
``sphjax.martin_moyce.front_figures``.
"""

from __future__ import annotations

import time

_STARTED = time.perf_counter()  # reported as import_time_s; wall_time_s starts at main's first line

import argparse
import json
import math
from pathlib import Path

import jax
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import sphjax
from sphjax import martin_moyce
from sphjax import scenes
from sphjax.io import RunWriter
from sphjax.studies import FrontRecorder

PANEL_TIMES = (0.0, 0.2, 0.4, 0.6)
FRONT_INTERVAL = 0.015  # seconds between front samples (one chunk)
ADAPTIVE_CALL_STEPS = 32  # the most adaptive steps one compiled call takes


def parse_args(argv=None):
    parser = argparse.ArgumentParser(prog="python -m experiments.dam_break", description=__doc__.split("\n")[0])
    parser.add_argument("--dim", type=int, choices=(2, 3), default=2)
    parser.add_argument("--resolution", type=int, default=None, help="a / dx (default 40 in 2D, 10 in 3D)")
    parser.add_argument("--column", type=float, default=1.0, help="column width a (m); height 2a")
    parser.add_argument("--time", type=float, default=0.68, help="physical time (s); 0.68 s is T = 3 for a = 1 m")
    parser.add_argument("--relaxation", type=float, default=sphjax.DEFAULT_RELAXATION, help="alpha of Asai et al.")
    parser.add_argument(
        "--cfl",
        type=float,
        default=None,
        help="fixed step: dt = cfl h / sqrt(4 g a) (default 0.2); adaptive: the CFL number at the largest "
        "particle speed of each step (default 0.4)",
    )
    parser.add_argument(
        "--max-dt",
        type=float,
        default=FRONT_INTERVAL,
        help="adaptive: the largest step (s; ISPHConfig.dt), default one output interval",
    )
    parser.add_argument(
        "--skin",
        type=float,
        default=0.0,
        help="neighbour-list skin in particle spacings (ISPHConfig.neighbor_skin / dx); 0 rebuilds every step",
    )
    parser.add_argument(
        "--preconditioner",
        choices=sphjax.PRECONDITIONERS,
        default="jacobi",
        help="of the pressure solve (ISPHConfig.ppe_preconditioner)",
    )
    parser.add_argument(
        "--time-step",
        choices=("fixed", "adaptive"),
        default="fixed",
        help="a fixed dt, or one chosen at every step inside the compiled loop (ISPHConfig.adaptive_dt)",
    )
    parser.add_argument(
        "--snapshot-interval",
        type=float,
        default=None,
        help="seconds between HDF5 snapshots (default: every chunk, about 0.015 s)",
    )
    parser.add_argument(
        "--free-surface",
        choices=sphjax.FREE_SURFACE_CONDITIONS,
        default="held",
        help="free-surface condition of the pressure solve (ISPHConfig.free_surface)",
    )
    parser.add_argument(
        "--compilation-cache",
        default="output/jax_cache",
        help="directory of JAX's persistent compilation cache, so that a repeated run skips compiling its "
        "step ('none': compile every time)",
    )
    parser.add_argument("--out", type=Path, default=Path("output/dam_break"))
    parser.add_argument("--json", type=Path, default=None, help="write the metrics here")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    if args.resolution is None:
        args.resolution = 40 if args.dim == 2 else 10
    if args.cfl is None:
        args.cfl = 0.4 if args.time_step == "adaptive" else 0.2
    if args.resolution < 2:
        parser.error(f"--resolution: a / dx must be >= 2, got {args.resolution}")
    for name in ("column", "time", "cfl", "max_dt", "snapshot_interval"):
        value = getattr(args, name)
        if value is None:
            continue
        if not (math.isfinite(value) and value > 0):
            parser.error(f"--{name.replace('_', '-')}: must be > 0, got {value}")
    if not 0.0 <= args.relaxation <= 1.0:
        parser.error(f"--relaxation: alpha must lie in [0, 1], got {args.relaxation}")
    if not 0.0 <= args.skin <= 2.0:
        parser.error(f"--skin: must lie in [0, 2] spacings, got {args.skin}")
    return args


def plot_snapshots(panels: dict, column: float, dim: int, breadth: float | None, dx: float, path: Path) -> None:
    figure, axes = plt.subplots(1, len(PANEL_TIMES), figsize=(4.2 * len(PANEL_TIMES), 3.4), sharey=True)
    pressures = np.concatenate([p["pressure"][p["kind"] == sphjax.FLUID] for p in panels.values()])
    vmax = float(np.percentile(pressures, 99.5)) if pressures.size else 1.0
    size = 6.0 * (40.0 / (column / dx)) ** 2 if dim == 2 else 4.0
    points = None
    for ax, target in zip(axes, PANEL_TIMES):
        if target not in panels:
            ax.set_title(f"t = {target:.1f} s not reached")
            continue
        panel = panels[target]
        position, kind = panel["position"], panel["kind"]
        wall = kind == sphjax.WALL
        if dim == 3:  # walls of the middle plane only (the side walls would hide the water)
            wall &= np.abs(position[:, 1] - breadth / 2) <= 0.5 * dx + 1e-9
        fluid = kind == sphjax.FLUID
        ax.scatter(position[wall, 0], position[wall, -1], s=size, c="0.6", marker="s", linewidths=0)
        points = ax.scatter(
            position[fluid, 0],
            position[fluid, -1],
            s=size,
            c=panel["pressure"][fluid],
            cmap="viridis",
            vmin=0.0,
            vmax=vmax,
            linewidths=0,
        )
        ax.set_title(f"t = {panel['time']:.3f} s")
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("height (m)")
    if points is not None:
        figure.colorbar(points, ax=list(axes), label="pressure (Pa)", shrink=0.8)
    figure.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(figure)


def plot_front(T, Z, path: Path, label: str, rms: dict) -> None:
    T_exp, Z_exp = martin_moyce.load_martin_moyce()
    figure, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(T_exp, Z_exp, "ko", ms=5, mfc="none", label="Martin & Moyce (1952), n² = 2")
    ax.plot(
        T,
        Z,
        "-",
        color="C0",
        label=f"{label}, T (RMS {rms['unshifted']:.3f})" if rms["unshifted"] is not None else f"{label}, T",
    )
    shift = martin_moyce.GATE_SHIFT
    ax.plot(
        np.asarray(T) + shift,
        Z,
        "--",
        color="C1",
        label=f"{label}, T + {shift} (RMS {rms['shifted']:.3f})"
        if rms["shifted"] is not None
        else f"{label}, T + {shift}",
    )
    lo, hi = martin_moyce.T_RANGE
    ax.axvspan(lo, hi, color="0.92", zorder=0, label=f"compared: {lo} ≤ T ≤ {hi}")
    ax.set_xlabel("T = t √(2g/a)")
    ax.set_ylabel("Z = x / a")
    ax.set_xlim(0, max(3.3, float(np.max(T)) + shift))
    ax.set_ylim(1, 4.1)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=130)
    plt.close(figure)


def main(argv=None) -> dict:
    started = time.perf_counter()
    args = parse_args(argv)
    if args.compilation_cache != "none":
        jax.config.update("jax_compilation_cache_dir", str(Path(args.compilation_cache).resolve()))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    a = args.column
    adaptive = args.time_step == "adaptive"
    stepping = {"adaptive_dt": True, "cfl_limit": args.cfl, "dt": args.max_dt} if adaptive else {}
    stepping["neighbor_skin"] = args.skin * args.column / args.resolution
    stepping["ppe_preconditioner"] = args.preconditioner
    scene = scenes.dam_break(
        dim=args.dim,
        column=a,
        resolution=args.resolution,
        relaxation=args.relaxation,
        cfl=min(args.cfl, 0.2),
        free_surface=args.free_surface,
        **stepping,
    )
    config, params = scene.config, scene.params
    gravity = float(-np.asarray(params.gravity)[-1])
    dx = config.spacing
    breadth = a / 2 if args.dim == 3 else None
    if adaptive:
        chunk = ADAPTIVE_CALL_STEPS
        chunks = math.ceil(args.time / FRONT_INTERVAL - 1e-9)
        first_span = {"until": FRONT_INTERVAL, "interval": FRONT_INTERVAL}
        rest_span = {"until": args.time, "interval": FRONT_INTERVAL}
        schedule = f"dt adaptive at CFL {args.cfl} (at most {config.dt:.4g} s), output every {FRONT_INTERVAL} s"
    else:
        chunk = max(1, round(FRONT_INTERVAL / config.dt))
        chunks = math.ceil(args.time / config.dt / chunk)
        first_span = {"steps": chunk}
        rest_span = {"steps": chunk * (chunks - 1)}
        schedule = f"dt = {config.dt:.4g} s, {chunk * chunks} steps in chunks of {chunk} ({chunk * config.dt:.4f} s)"
    particles = int(np.asarray(scene.state.particles.active).sum())
    fluid_particles = int(np.asarray(scene.state.particles.is_fluid).sum())
    args.out.mkdir(parents=True, exist_ok=True)
    h5_path = args.out / "run.h5"
    description = {
        "name": "dam_break",
        "dim": args.dim,
        "resolution": args.resolution,
        "cfl": args.cfl,
        "free_surface": args.free_surface,
        "breadth": breadth,
        **scene.description,
    }
    print(
        f"dam break {args.dim}D: a = {a} m, a/dx = {args.resolution}, dx = {dx:.4g} m, {particles} particles "
        f"({fluid_particles} fluid), {schedule}, alpha = {args.relaxation}"
    )
    with RunWriter(h5_path, config, params, description, interval=args.snapshot_interval) as writer:
        recorder = FrontRecorder(writer, dx, a, gravity, PANEL_TIMES)
        writer.snapshot(scene.state)
        recorder.keep_panel(scene.state)
        progress = not args.no_progress
        # the first chunk alone: it carries the compilation
        t0 = time.perf_counter()
        state, config, first = sphjax.simulate(
            scene.state, params, config, **first_span, chunk=chunk, callback=recorder, progress=False
        )
        first_chunk_time = time.perf_counter() - t0
        writer.diagnostics(first, config=config)
        stepping_time = 0.0
        if chunks > 1:
            t0 = time.perf_counter()
            state, config, rest = sphjax.simulate(
                state, params, config, **rest_span, chunk=chunk, callback=recorder, progress=progress
            )
            stepping_time = time.perf_counter() - t0
            writer.diagnostics(rest, config=config)
            history = {name: np.concatenate([first[name], rest[name]]) for name in first}
        else:
            history = first
        steps = len(history["dt"])
        first_steps = len(first["dt"])
        writer.snapshot(state, force=True)
        snapshot_count = writer.snapshot_count
    front = [(0.0, 0.0, 1.0)] + recorder.front
    T = np.array([f[1] for f in front])
    Z = np.array([f[2] for f in front])
    rms, problems = martin_moyce.front_figures(T, Z)
    label = f"sphjax ISPH {args.dim}D a/{args.resolution}"
    snapshots_png, front_png = args.out / "snapshots.png", args.out / "front.png"
    plot_snapshots(recorder.panels, a, args.dim, breadth, dx, snapshots_png)
    plot_front(T, Z, front_png, label, rms)
    mean_chunk = stepping_time / (chunks - 1) if chunks > 1 else float("nan")
    metrics = {
        "front": [[float(t), float(z)] for t, z in zip(T, Z)],
        "front_time_s": [float(f[0]) for f in front],
        "front_rms_unshifted": rms["unshifted"],
        "front_rms_shifted": rms["shifted"],
        "front_rms_problems": problems,
        "gate_shift": martin_moyce.GATE_SHIFT,
        "dim": args.dim,
        "resolution": args.resolution,
        "column": a,
        "breadth": breadth,
        "dx": dx,
        "dt": config.dt,
        "time_step": args.time_step,
        "neighbor_skin": config.neighbor_skin,
        "ppe_preconditioner": config.ppe_preconditioner,
        "neighbor_builds": int(np.sum(history["neighbor_build"])),
        "dt_min": float(np.min(history["dt"])),
        "dt_mean": float(np.mean(history["dt"])),
        "relaxation": args.relaxation,
        "free_surface": args.free_surface,
        "time": float(state.time),
        "steps": steps,
        "chunk": chunk,
        "particles": particles,
        "fluid_particles": fluid_particles,
        "ppe_iterations_mean": float(np.mean(history["ppe_iterations"])),
        "ppe_iterations_max": int(np.max(history["ppe_iterations"])),
        "ppe_unconverged_steps": int(np.sum(~history["ppe_converged"].astype(bool))),
        "max_speed": float(np.max(history["max_speed"])),
        "max_cfl": float(np.max(history["cfl"])),
        "first_chunk_time_s": first_chunk_time,
        "compile_time_s": first_chunk_time - mean_chunk if chunks > 1 else None,
        "stepping_time_s": stepping_time,
        "stepping_steps": steps - first_steps,
        "steps_per_second": (steps - first_steps) / stepping_time if stepping_time > 0 else None,
        "import_time_s": started - _STARTED,
        "device": str(jax.devices()[0]),
        "files": {
            "hdf5": str(h5_path),
            "xdmf": str(h5_path.with_suffix(".xdmf")),
            "snapshots_png": str(snapshots_png),
            "front_png": str(front_png),
        },
    }
    metrics["wall_time_s"] = time.perf_counter() - started

    def show(value):
        return "n/a" if value is None else f"{value:.4f}"

    lines = [
        f"  simulated {metrics['time']:.3f} s (T = {T[-1]:.3f}) in {steps} steps",
        f"  surge front vs Martin & Moyce, relative RMS over {martin_moyce.T_RANGE[0]} <= T <= "
        f"{martin_moyce.T_RANGE[1]}: unshifted {show(rms['unshifted'])}, T + {martin_moyce.GATE_SHIFT}: "
        f"{show(rms['shifted'])}",
        *(f"    ({key}: {message})" for key, message in problems.items()),
        "  front Z at T = 1, 2, 3: "
        + ", ".join(f"{np.interp(x, T, Z):.3f}" if x <= T[-1] else "n/a" for x in (1.0, 2.0, 3.0)),
        f"  PPE iterations: mean {metrics['ppe_iterations_mean']:.1f}, max {metrics['ppe_iterations_max']}, "
        f"unconverged steps {metrics['ppe_unconverged_steps']}; max speed {metrics['max_speed']:.3f} m/s, "
        f"max CFL {metrics['max_cfl']:.3f}; neighbour list built in {metrics['neighbor_builds']} of {steps} steps",
        f"  times: first chunk (compile + {first_steps} steps) {first_chunk_time:.1f} s, stepping {stepping_time:.1f} s "
        f"for {steps - first_steps} steps ({show(metrics['steps_per_second'])} steps/s), whole run "
        f"{metrics['wall_time_s']:.1f} s (+ {metrics['import_time_s']:.1f} s imports) on {metrics['device']}",
        f"  wrote {h5_path} (+ .xdmf, {snapshot_count} snapshots), {snapshots_png}, {front_png}",
    ]
    print("\n".join(lines))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(metrics, indent=2) + "\n")
        print(f"  metrics in {args.json}")
    return metrics


if __name__ == "__main__":
    main()
