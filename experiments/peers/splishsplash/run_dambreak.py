"""Peer benchmark: SPlisHSPlasH 2.19 DFSPH on the project's 2D dam break (docs/benchmarks.md).

Run inside SPlisHSPlasH's own environment (see install.sh / run.sh), never the project venv:

    LD_PRELOAD=$(cat output/peers/splishsplash-venv/.gldispatch) \\
    output/peers/splishsplash-venv/bin/python experiments/peers/splishsplash/run_dambreak.py \\
        --dx-divisor 40 --json output/peers/splishsplash_dambreak_40.json

(without LD_PRELOAD the driver re-executes itself with it, from the path install.sh recorded.)

Problem: a water column a = 1 m wide and 2a high at the left of a closed tank 4a x 2.5a, g = 9.81,
rho0 = 1000, at rest at t = 0, run to t = 0.68 s (T = t sqrt(2g/a) ~ 3), particle spacing
dx = a / N (SPlisHSPlasH's particle radius dx / 2), fluid particles on the cell centres of the
column. The scene is written as a SPlisHSPlasH JSON scene (with the tank as a box mesh) into a
temporary directory and run through pysplishsplash's ``Exec.SimulatorBase`` without GUI in 2D mode
(``sim2D``): DFSPH, the 2D cubic spline kernel (support 4 particle radii = 2 dx), the tank as a
static wall with SPlisHSPlasH's volume-map boundary (Bender et al. 2019, boundaryHandlingMethod 2,
as in its DamBreakModel scenes), the standard CFL time step (cflMethod 1, cflFactor 1, at most
5 ms) and the solver tolerances of its DamBreakModel_2D scene (0.1 % density, 0.1 % divergence, at
most 100 iterations each), its standard viscosity 0.01, no surface tension or vorticity model.

Two settings the peer scene needs that SPlisHSPlasH's own scenes leave implicit: the volume map
treats a layer in front of the mesh as solid, so the box mesh is placed 1.2 particle radii
outside the nominal walls (--wall-offset), the distance at which the wall-adjacent rows start at
the rest density (measured: 997 against 1001 kg/m^3 inside at a/40; with the mesh on the nominal
walls they start at 1677 at a/20 and the column blows apart). The box is 20 support radii (40 dx) deep and its
map has 3 cells across z, so that the plane z = 0 lies far from the box's front and back faces;
in x and y the map cells are 1.5 support radii (--map-cell), about the DamBreakModel scenes'
ratio. The map is built afresh in every run (no cache), as in a first run of a new scene.
OMP_NUM_THREADS = 2 and, by default, OMP_WAIT_POLICY = PASSIVE (see --omp-wait-policy).

The front is measured from a time-step callback with sphjax/martin_moyce.py (NumPy only, loaded
by path), on a 0.0025 s grid: 99.5th percentile of x of the fluid particles within 2 dx of the
floor, plus dx / 2, from the column's left edge, over a.
"""

from __future__ import annotations

import time

_T_PROCESS0 = time.perf_counter()

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import platform  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
DEFAULT_VENV = ROOT / "output" / "peers" / "splishsplash-venv"

BOUNDARY_METHODS = {0: "Akinci et al. 2012 (boundary particles)", 1: "Koschier & Bender 2017 (density maps)",
                    2: "Bender et al. 2019 (volume maps)"}

BOX_OBJ = """# unit cube centred at the origin, outward normals
v -0.5 -0.5 -0.5
v 0.5 -0.5 -0.5
v 0.5 0.5 -0.5
v -0.5 0.5 -0.5
v -0.5 -0.5 0.5
v 0.5 -0.5 0.5
v 0.5 0.5 0.5
v -0.5 0.5 0.5
f 1 4 3
f 1 3 2
f 5 6 7
f 5 7 8
f 1 2 6
f 1 6 5
f 4 8 7
f 4 7 3
f 1 5 8
f 1 8 4
f 2 3 7
f 2 7 6
"""


def _ensure_preload():
    """Re-execute with libGLdispatch preloaded (pysplishsplash segfaults on import without it)."""
    if "libGLdispatch" in os.environ.get("LD_PRELOAD", ""):
        return
    venv = Path(sys.prefix)
    hint = venv / ".gldispatch"
    if not hint.is_file():
        hint = DEFAULT_VENV / ".gldispatch"
    lib = hint.read_text().strip() if hint.is_file() else ""
    if not lib:
        sys.exit("error: libGLdispatch.so.0 is not preloaded and install.sh recorded no path for it; "
                 "set LD_PRELOAD to the system libGLdispatch.so.0 (package libglvnd0)")
    env = dict(os.environ)
    env["LD_PRELOAD"] = (lib + " " + env.get("LD_PRELOAD", "")).strip()
    os.execve(sys.executable, [sys.executable, *sys.argv], env)


def _load_martin_moyce():
    path = ROOT / "sphjax" / "martin_moyce.py"
    spec = importlib.util.spec_from_file_location("martin_moyce", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dx-divisor", type=int, default=40, help="dx = a / N (default 40)")
    p.add_argument("--t-end", type=float, default=0.68, help="physical end time in s (0.68)")
    p.add_argument("--record-dt", type=float, default=0.0025, help="front sampling interval, s")
    p.add_argument("--threads", type=int, default=2, help="OpenMP threads (OMP_NUM_THREADS, default 2)")
    p.add_argument("--omp-wait-policy", default="passive", choices=["passive", "active", "default"],
                   help="OMP_WAIT_POLICY for libgomp (default passive: idle threads sleep instead of "
                        "spinning, which a 2-core machine shared with other jobs needs; 'default' leaves "
                        "the variable as it is)")
    p.add_argument("--boundary", type=int, default=2, choices=sorted(BOUNDARY_METHODS),
                   help="boundaryHandlingMethod: 0 particles, 1 density maps, 2 volume maps (default)")
    p.add_argument("--map-cell", type=float, default=1.5,
                   help="volume/density map cell size in support radii (default 1.5, about the "
                        "DamBreakModel scenes' 1.4-1.9)")
    p.add_argument("--wall-offset", type=float, default=1.2,
                   help="tank mesh placed this many particle radii outside the nominal walls, so that "
                        "the wall rows start at rest density (default 1.2)")
    p.add_argument("--max-error", type=float, default=0.1, help="DFSPH density error tolerance, %% (0.1)")
    p.add_argument("--max-error-v", type=float, default=0.1, help="DFSPH divergence tolerance, %% (0.1)")
    p.add_argument("--cfl-factor", type=float, default=1.0, help="cflFactor (1)")
    p.add_argument("--cfl-max-dt", type=float, default=0.005, help="cflMaxTimeStepSize, s (0.005)")
    p.add_argument("--viscosity", type=float, default=0.01,
                   help="SPlisHSPlasH's standard viscosity coefficient (0.01, its DamBreak value)")
    p.add_argument("--json", type=Path, default=None, help="write the metrics JSON here")
    return p.parse_args(argv)


def scene_dict(args, a, col_h, tank_l, tank_h, g, rho0, dx, map_res, depth):
    wall_gap = args.wall_offset * 0.5 * dx
    return {
        "Configuration": {
            "sim2D": True,
            "particleRadius": 0.5 * dx,
            "density0": rho0,
            "gravitation": [0.0, -g, 0.0],
            "simulationMethod": 4,
            "cflMethod": 1,
            "cflFactor": args.cfl_factor,
            "cflMaxTimeStepSize": args.cfl_max_dt,
            "maxIterations": 100,
            "maxError": args.max_error,
            "maxIterationsV": 100,
            "maxErrorV": args.max_error_v,
            "enableDivergenceSolver": True,
            "boundaryHandlingMethod": args.boundary,
            "stopAt": args.t_end,
            "numberOfStepsPerRenderUpdate": 1,
        },
        "Materials": [
            {"id": "Fluid", "viscosity": args.viscosity, "viscosityMethod": 1,
             "surfaceTensionMethod": 0, "vorticityMethod": 0, "dragMethod": 0}
        ],
        "RigidBodies": [
            {
                "geometryFile": "box.obj",
                "translation": [0.5 * tank_l, 0.5 * tank_h, 0.0],
                "rotationAxis": [1, 0, 0],
                "rotationAngle": 0,
                "scale": [tank_l + 2.0 * wall_gap, tank_h + 2.0 * wall_gap, depth],
                "isDynamic": False,
                "isWall": True,
                "mapInvert": True,
                "mapThickness": 0.0,
                "mapResolution": map_res,
            }
        ],
        "FluidBlocks": [
            {
                "denseMode": 0,
                "start": [-0.5 * dx, -0.5 * dx, -1.5 * dx],
                "end": [a + 0.5 * dx, col_h + 0.5 * dx, 1.5 * dx],
                "translation": [0.0, 0.0, 0.0],
                "scale": [1, 1, 1],
            }
        ],
    }


def main(argv=None):
    args = parse_args(argv)
    os.environ["OMP_NUM_THREADS"] = str(args.threads)
    if args.omp_wait_policy != "default":
        os.environ["OMP_WAIT_POLICY"] = args.omp_wait_policy.upper()
    _ensure_preload()

    import numpy as np
    import pysplishsplash as sph
    from pysplishsplash import Exec

    mm = _load_martin_moyce()
    t_imported = time.perf_counter()

    a, g, rho0 = 1.0, 9.81, 1000.0
    col_w, col_h = a, 2.0 * a
    tank_l, tank_h = 4.0 * a, 2.5 * a
    dx = a / args.dx_divisor
    support = 2.0 * dx
    margin = 16.0 * support
    cell = args.map_cell * support
    depth = 20.0 * support
    map_res = [int(np.ceil((tank_l + margin) / cell)), int(np.ceil((tank_h + margin) / cell)), 3]

    workdir = Path(tempfile.mkdtemp(prefix="splishsplash_dambreak_"))
    (workdir / "box.obj").write_text(BOX_OBJ)
    scene = scene_dict(args, col_w, col_h, tank_l, tank_h, g, rho0, dx, map_res, depth)
    scene_file = workdir / "dambreak_2d.json"
    scene_file.write_text(json.dumps(scene, indent=1))

    base = Exec.SimulatorBase()
    base.init(sceneFile=str(scene_file), programName="peer_dambreak", useCache=False,
              outputDir=str(workdir / "out"), initialPause=False, useGui=False, stopAt=args.t_end)
    base.initSimulation()
    sim = sph.Simulation.getCurrent()
    tm = sph.TimeManager.getCurrent()
    model = sim.getFluidModel(0)
    n_fluid = int(model.numActiveParticles())
    timestep = sim.getTimeStep()

    def positions():
        return np.asarray(model.getFieldBuffer("position")).reshape(-1, 3)[:n_fluid]

    is_fluid = np.ones(n_fluid, dtype=bool)

    def front_now():
        r = positions()
        return mm.surge_front(r[:, 0], r[:, 1], is_fluid, dx, x_left=0.0, a=a)

    front = [[0.0, front_now()]]
    dts, iters, iters_v, t_step_end = [], [], [], []
    next_sample = [args.record_dt]

    def on_step():
        t_step_end.append(time.perf_counter())
        t = float(tm.getTime())
        dts.append(float(tm.getTimeStepSize()))
        iters.append(int(timestep.getValueInt(sph.TimeStepDFSPH.SOLVER_ITERATIONS)))
        iters_v.append(int(timestep.getValueInt(sph.TimeStepDFSPH.SOLVER_ITERATIONS_V)))
        if t >= next_sample[0] - 1e-9 or t >= args.t_end:
            front.append([float(mm.dimensionless_time(t, a, g)), front_now()])
            while next_sample[0] <= t + 1e-9:
                next_sample[0] += args.record_dt

    base.setTimeStepCB(on_step)
    print(f"SPlisHSPlasH DFSPH 2D: {n_fluid} fluid particles, dx = a/{args.dx_divisor}, boundary "
          f"{args.boundary} ({BOUNDARY_METHODS[args.boundary]}), map {map_res}, "
          f"{args.threads} threads", flush=True)
    t_run0 = time.perf_counter()
    base.runSimulation()
    t_run1 = time.perf_counter()
    steps = len(dts)
    first_step_end = t_step_end[0]
    stepping_s = t_step_end[-1] - first_step_end
    t_final = float(tm.getTime())
    r_end = positions().copy()
    base.cleanup()
    shutil.rmtree(workdir, ignore_errors=True)

    finite = bool(np.all(np.isfinite(r_end)))
    inside = bool(np.all((r_end[:, 0] > -dx) & (r_end[:, 0] < tank_l + dx)
                         & (r_end[:, 1] > -dx) & (r_end[:, 1] < tank_h + dx)))
    T_f = np.array([f[0] for f in front])
    Z_f = np.array([f[1] for f in front])
    try:
        rms0, rms1 = mm.front_rms_pair(T_f, Z_f, mm.GATE_SHIFT)
    except ValueError as exc:
        print(f"front RMS not computed: {exc}")
        rms0 = rms1 = None
    out = {
        "code": "SPlisHSPlasH 2.19 DFSPH (pysplishsplash), 2D",
        "front": [[round(T, 6), round(Z, 6)] for T, Z in front],
        "front_rms_unshifted": rms0,
        "front_rms_shifted": rms1,
        "gate_shift": mm.GATE_SHIFT,
        "wall_time_s": None,
        "stepping_time_s": stepping_s,
        "stepping_steps": steps - 1,
        "setup_and_first_step_s": first_step_end - t_run0,
        "init_time_s": t_run0 - t_imported,
        "import_time_s": t_imported - _T_PROCESS0,
        "run_simulation_s": t_run1 - t_run0,
        "steps": steps,
        "particles": n_fluid,
        "fluid_particles": n_fluid,
        "dx": dx,
        "dx_divisor": args.dx_divisor,
        "dt_mean": float(np.mean(dts)),
        "dt_min": float(np.min(dts)),
        "dt_max": float(np.max(dts)),
        "pressure_iterations_mean": float(np.mean(iters)),
        "divergence_iterations_mean": float(np.mean(iters_v)),
        "pressure_iterations": iters,
        "dt_history": [round(x, 7) for x in dts],
        "t_end": t_final,
        "finite": finite,
        "inside_tank": inside,
        "config": {
            "a": a, "g": g, "rho0": rho0, "tank": [tank_l, tank_h], "column": [col_w, col_h],
            "particle_radius": 0.5 * dx, "support_radius": support,
            "kernel": "cubic spline 2D (support 4 particle radii = 2 dx)",
            "boundary": BOUNDARY_METHODS[args.boundary], "map_resolution": map_res,
            "map_cell_support_radii": args.map_cell, "threads": args.threads,
            "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
            "wall_offset_particle_radii": args.wall_offset,
            "max_error_percent": args.max_error, "max_error_v_percent": args.max_error_v,
            "cfl_method": "standard (1)", "cfl_factor": args.cfl_factor,
            "cfl_max_dt": args.cfl_max_dt, "viscosity_standard": args.viscosity,
            "precision": "float32 (the wheel's Real)", "record_dt_s": args.record_dt,
        },
        "scene": scene,
        "machine": {
            "platform": platform.platform(), "python": platform.python_version(),
            "cpu_count": os.cpu_count(),
        },
    }
    out["wall_time_s"] = time.perf_counter() - _T_PROCESS0
    if rms0 is not None:
        print(f"front RMS vs Martin & Moyce: {rms0:.3f} unshifted / {rms1:.3f} with T + {mm.GATE_SHIFT}")
    print(f"{steps} steps (dt {out['dt_min']:.2e}-{out['dt_max']:.2e} s), wall {out['wall_time_s']:.2f} s "
          f"(set-up + first step {out['setup_and_first_step_s']:.2f} s, stepping {stepping_s:.2f} s), "
          f"Z(T={T_f[-1]:.2f}) = {Z_f[-1]:.3f}", flush=True)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1, default=float))
        print(f"wrote {args.json}")
    return 0 if (finite and inside) else 1


if __name__ == "__main__":
    sys.exit(main())
