"""Peer benchmark: jax-sph 0.1.0 WCSPH on the project's 2D dam break (docs/benchmarks.md).

Run inside jax-sph's own environment (see install.sh / run.sh), never the project venv:

    output/peers/jaxsph-venv/bin/python experiments/peers/jaxsph/run_dambreak.py \
        --dx-divisor 40 --json output/peers/jaxsph_dambreak_40.json

Problem: a water column a = 1 m wide and 2a high at the left of a closed tank 4a x 2.5a, three layers
of wall particles on all four sides, g = 9.81, rho = 1000, hydrostatic rest at t = 0, run to
t = 0.68 s (T = t sqrt(2g/a) ~ 3). The case is written here against jax-sph's configuration API
(``jax_sph.defaults.set_defaults`` + a ``jax_sph.case_setup.SimulationSetup`` subclass, as its README
describes); jax-sph 0.1.0 ships no case files. Numerics follow jax-sph's own dam-break settings
(standard SPH, no transport velocity, density evolution, generalized wall BC of Adami et al. 2012,
artificial viscosity alpha = 0.1, quintic spline with h = dx, Tait EoS with gamma = 1), with the
artificial speed of sound c = 10 u_ref, u_ref = sqrt(2 g 2a), and dt from jax-sph's CFL rule.

The stepping loop mirrors jax-sph's ``simulate`` (one jitted ``si_euler`` step, a neighbour-list
reallocation and redo on overflow), so that its cost is what a jax-sph user pays, while recording
the surge front at a fixed cadence with sphjax/martin_moyce.py (NumPy only, loaded by path).
"""

from __future__ import annotations

import time

_T_PROCESS0 = time.time()  # before the heavy imports: "whole process" wall time starts here

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

os.environ.setdefault("JAX_PLATFORMS", "cpu")

ROOT = Path(__file__).resolve().parents[3]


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
    p.add_argument("--backend", default="matscipy", choices=["matscipy", "jaxmd_vmap", "jaxmd_scan"])
    p.add_argument("--artificial-alpha", type=float, default=0.1)
    p.add_argument("--viscosity", type=float, default=1.0e-3, help="dynamic viscosity, Pa s")
    p.add_argument("--c-factor", type=float, default=10.0, help="c_ref = factor * u_ref")
    p.add_argument("--cfl", type=float, default=0.25)
    p.add_argument("--float64", action="store_true", help="run in float64 (default float32)")
    p.add_argument("--json", type=Path, default=None, help="write the metrics JSON here")
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    if args.float64:
        os.environ["JAX_ENABLE_X64"] = "1"

    import jax
    import jax.numpy as jnp
    import numpy as np
    from omegaconf import OmegaConf

    from jax_sph import partition
    from jax_sph.case_setup import SimulationSetup
    from jax_sph.defaults import check_cfg, set_defaults
    from jax_sph.integrator import si_euler
    from jax_sph.jax_md.partition import Sparse
    from jax_sph.solver import WCSPH
    from jax_sph.utils import Tag, pos_box_2d, pos_init_cartesian_2d

    mm = _load_martin_moyce()

    # ---- physical problem (peer_dambreak.md) ----
    a, g, rho0 = 1.0, 9.81, 1000.0
    col_w, col_h = a, 2.0 * a
    tank_l, tank_h = 4.0 * a, 2.5 * a
    n_walls = 3
    dx = a / args.dx_divisor
    u_ref = float(np.sqrt(2.0 * g * col_h))  # free-fall speed from the column top

    class PeerDamBreak(SimulationSetup):
        """Dam break a x 2a in a 4a x 2.5a tank; wall particles fill [0, n_walls dx) outside it."""

        def __init__(self, cfg):
            super().__init__(cfg)
            self.offset_vec = np.full(2, n_walls * cfg.case.dx)  # tank corner in box coordinates

        def _box_size2D(self, n_walls_):
            d = self.case.dx
            # walls on both sides plus one kernel support of margin so that the periodic box
            # jax-sph always uses never brings opposite walls into interaction
            margin = 3.0 * d
            return np.array([tank_l + 2 * n_walls_ * d + margin, tank_h + 2 * n_walls_ * d + margin])

        def _box_size3D(self, n_walls_):
            raise NotImplementedError("this peer case is 2D")

        def _init_walls_2d(self, d, n):
            return pos_box_2d(np.array([tank_l, tank_h]), d, n)

        def _init_walls_3d(self, d, n):
            raise NotImplementedError("this peer case is 2D")

        def _init_pos2D(self, box_size, d, n):
            walls = np.asarray(self._init_walls_2d(d, n))
            fluid = n * d + np.asarray(pos_init_cartesian_2d(np.array([col_w, col_h]), d))
            r = np.concatenate([walls, fluid])
            tag = np.concatenate(
                [np.full(len(walls), Tag.SOLID_WALL, int), np.full(len(fluid), Tag.FLUID, int)]
            )
            return jnp.asarray(r), jnp.asarray(tag)

        def _init_velocity2D(self, r):
            return jnp.zeros_like(r)

        def _init_velocity3D(self, r):
            return jnp.zeros_like(r)

        def _external_acceleration_fn(self, r):
            return jnp.zeros_like(r).at[:, 1].set(-self.case.g_ext_magnitude)

        def _boundary_conditions_fn(self, state):
            wall = jnp.isin(state["tag"], jnp.array([Tag.SOLID_WALL, Tag.MOVING_WALL]))[:, None]
            for k in ("u", "v", "dudt", "dvdt"):
                state[k] = jnp.where(wall, 0.0, state[k])
            return state

    # ---- configuration through jax-sph's documented defaults ----
    cfg = set_defaults()
    cfg.config = "peer_dambreak.yaml"  # only its basename is used, as the case name
    cfg.case.source = "run_dambreak.py"
    cfg.dtype = "float64" if args.float64 else "float32"
    cfg.gpu = -1
    cfg.case.mode = "sim"
    cfg.case.dim = 2
    cfg.case.dx = float(dx)
    cfg.case.r0_type = "cartesian"
    cfg.case.g_ext_magnitude = g
    cfg.case.viscosity = args.viscosity
    cfg.case.u_ref = u_ref
    cfg.case.c_ref_factor = args.c_factor
    cfg.case.rho_ref = rho0
    cfg.solver.name = "SPH"
    cfg.solver.tvf = 0.0
    cfg.solver.cfl = args.cfl
    cfg.solver.density_evolution = True
    cfg.solver.artificial_alpha = args.artificial_alpha
    cfg.solver.is_bc_trick = True
    cfg.solver.free_slip = False
    cfg.solver.n_walls = n_walls
    cfg.solver.t_end = args.t_end
    cfg.solver.dt = None  # from jax-sph's CFL / viscous / body-force rule
    cfg.kernel.name = "QSK"
    cfg.kernel.h_factor = 1.0
    cfg.eos.name = "Tait"
    cfg.eos.gamma = 1.0
    cfg.eos.p_bg_factor = 0.0  # free surface: no background pressure
    cfg.nl.backend = args.backend
    cfg.io.write_type = []
    check_cfg(cfg)

    case = PeerDamBreak(cfg)
    (cfg, box_size, state, g_ext_fn, bc_fn, nw_fn, eos, _key, disp_fn, shift_fn) = case.initialize()
    dt = float(cfg.solver.dt)
    n_steps = int(cfg.solver.sequence_length)

    # hydrostatic rest: fluid density from the inverse EoS of p = rho0 g (2a - y), mass fixed
    tag_np = np.asarray(state["tag"])
    fluid = tag_np == Tag.FLUID
    y_floor = n_walls * dx
    x_left = n_walls * dx
    y_rel = np.asarray(state["r"])[:, 1] - y_floor
    p_hyd = np.where(fluid, rho0 * g * np.clip(col_h - y_rel, 0.0, None), 0.0)
    rho_hyd = np.asarray(eos.rho_fn(jnp.asarray(p_hyd)))
    state["rho"] = jnp.where(jnp.asarray(fluid), jnp.asarray(rho_hyd), state["rho"])
    state["p"] = eos.p_fn(state["rho"])

    solver = WCSPH(
        disp_fn, eos, g_ext_fn, cfg.case.dx, cfg.case.dim, dt, cfg.case.c_ref,
        cfg.solver.eta_limiter, cfg.solver.name, cfg.kernel.name, cfg.solver.is_bc_trick,
        cfg.solver.density_evolution, cfg.solver.artificial_alpha, cfg.solver.free_slip,
        cfg.solver.density_renormalize, cfg.solver.heat_conduction,
    )
    neighbor_fn = partition.neighbor_list(
        disp_fn, box_size, r_cutoff=solver._kernel_fn.cutoff, backend=cfg.nl.backend,
        capacity_multiplier=1.25, mask_self=False, format=Sparse,
        num_particles_max=state["r"].shape[0], num_partitions=cfg.nl.num_partitions,
        pbc=np.array(cfg.case.pbc),
    )
    n_particles = int((tag_np != Tag.PAD_VALUE).sum())
    neighbors = neighbor_fn.allocate(state["r"], num_particles=n_particles)
    advance = jax.jit(si_euler(cfg.solver.tvf, solver.forward_wrapper(), shift_fn, bc_fn, nw_fn))

    def front_of(st):
        r = np.asarray(st["r"])
        return mm.surge_front(r[:, 0], r[:, 1] - y_floor, fluid, dx, x_left=x_left, a=a)

    # compile and compute the initial accelerations (dt = 0), as jax-sph's simulate does
    t_c0 = time.time()
    state, neighbors = advance(0.0, state, neighbors)
    state["r"].block_until_ready()
    compile_s = time.time() - t_c0

    record_every = max(1, int(round(args.record_dt / dt)))
    front = [[0.0, front_of(state)]]
    reallocations = 0
    print(f"jax-sph {args.backend}: {n_particles} particles ({int(fluid.sum())} fluid), dx = a/"
          f"{args.dx_divisor}, dt = {dt:.4e} s, {n_steps} steps, compile {compile_s:.1f} s",
          flush=True)

    t_s0 = time.time()
    for step in range(1, n_steps + 1):
        state_, neighbors_ = advance(dt, state, neighbors)
        if neighbors_.did_buffer_overflow:
            reallocations += 1
            neighbors = neighbor_fn.allocate(state["r"], num_particles=n_particles)
            state, neighbors = advance(dt, state, neighbors)
        else:
            state, neighbors = state_, neighbors_
        if step % record_every == 0 or step == n_steps:
            t = step * dt
            front.append([float(mm.dimensionless_time(t, a, g)), front_of(state)])
            if step % (record_every * 40) == 0:
                print(f"  step {step}/{n_steps}  t = {t:.3f} s  Z = {front[-1][1]:.3f}  "
                      f"({time.time() - t_s0:.0f} s)", flush=True)
    state["r"].block_until_ready()
    stepping_s = time.time() - t_s0

    r_end = np.asarray(state["r"])
    finite = bool(np.all(np.isfinite(r_end)))
    T_f = np.array([f[0] for f in front])
    Z_f = np.array([f[1] for f in front])
    try:
        rms0, rms1 = mm.front_rms_pair(T_f, Z_f, mm.GATE_SHIFT)
    except ValueError as exc:  # e.g. a short --t-end: the history does not reach T = 2.96
        print(f"front RMS not computed: {exc}")
        rms0 = rms1 = None
    out = {
        "code": "jax-sph 0.1.0 WCSPH (standard SPH, density evolution, Adami wall BC)",
        "front": [[round(T, 6), round(Z, 6)] for T, Z in front],
        "front_rms_unshifted": rms0,
        "front_rms_shifted": rms1,
        "gate_shift": mm.GATE_SHIFT,
        "wall_time_s": None,  # filled just before writing
        "stepping_time_s": stepping_s,
        "compile_time_s": compile_s,
        "steps": n_steps,
        "particles": n_particles,
        "fluid_particles": int(fluid.sum()),
        "wall_particles": int((tag_np == Tag.SOLID_WALL).sum()),
        "dx": dx,
        "dx_divisor": args.dx_divisor,
        "dt": dt,
        "t_end": n_steps * dt,
        "finite": finite,
        "neighbour_reallocations": reallocations,
        "config": {
            "a": a, "g": g, "rho0": rho0, "tank": [tank_l, tank_h], "column": [col_w, col_h],
            "wall_layers": n_walls, "u_ref": u_ref, "c_ref": float(cfg.case.c_ref),
            "viscosity_Pa_s": args.viscosity, "artificial_alpha": args.artificial_alpha,
            "cfl": args.cfl, "kernel": "QSK (h = dx, cutoff 3 dx)", "eos": "Tait, gamma = 1",
            "neighbours": args.backend, "dtype": cfg.dtype, "record_dt_s": record_every * dt,
        },
        "jax_sph_cfg": OmegaConf.to_container(cfg, resolve=True),
        "machine": {
            "platform": platform.platform(), "python": platform.python_version(),
            "jax": jax.__version__, "device": str(jax.devices()[0]),
            "cpu_count": os.cpu_count(),
        },
    }
    out["wall_time_s"] = time.time() - _T_PROCESS0
    if rms0 is not None:
        print(f"front RMS vs Martin & Moyce: {rms0:.3f} unshifted / {rms1:.3f} with T + "
              f"{mm.GATE_SHIFT}")
    print(f"wall {out['wall_time_s']:.1f} s (stepping {stepping_s:.1f} s), Z(T={T_f[-1]:.2f}) = "
          f"{Z_f[-1]:.3f}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1, default=float))
        print(f"wrote {args.json}")
    return 0 if finite else 1


if __name__ == "__main__":
    sys.exit(main())
