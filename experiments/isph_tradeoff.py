"""Speed against accuracy of the stabilized-ISPH solver: one factor at a time around a default.

    python -m experiments.isph_tradeoff [--quick] [--factors F ...] [--json PATH] [--plot PATH]

Default run: dam-break resolution a/20 (dx = 0.05 m), CFL 0.2, PPE tolerance 1e-4, alpha
``sphjax.DEFAULT_RELAXATION``, float32.
Each factor is varied alone:

* spacing: a/10, a/20, a/40, a/80 (``--quick`` drops a/80, which takes most of the run's time);
* CFL number: 0.1, 0.2, 0.25 (the default ``cfl_limit``), 0.4 (refused by the default limit), 0.4 and
  1.0 with ``cfl_limit`` raised to 0.5 and 1.0, and 1.5 with ``cfl_limit = 1`` (refused);
* PPE relative tolerance: 1e-2, 1e-3 (the library default since a309c50), 1e-4, 1e-6;
* relaxation coefficient alpha: 0, 0.01, 0.1, 1;
* precision: float32, float64 (``jax.enable_x64``), and both again at PPE tolerance 1e-6;
* free-surface condition (``ISPHConfig.free_surface``): held, deficit.

Each setting runs two scenes through ``sphjax.simulate``:

* the 2D dam break (``sphjax.scenes.dam_break``, column a = 1 m × 2a) to t = 0.68 s (T = t√(2g/a) ≈ 3),
  its surge front sampled every 0.01 s with ``sphjax.martin_moyce.surge_front`` and compared with
  Martin & Moyce: relative RMS over 0.4 ≤ T ≤ 3, unshifted and with simulated T shifted by +0.175;
* the still-water tank (``sphjax.scenes.hydrostatic_tank``, depth 0.5 m, spacing 0.5 m / resolution,
  i.e. the same number of particles across the tank's depth as across the column's width) for 1 s:
  RMS of p - rho0 g (H - y) over interior fluid particles relative to rho0 g H, averaged over the
  last quarter of the run (``sphjax.studies.run_tank``).

Wall times are of the whole ``simulate`` call, compilation included ("wall s"; a setting that changes
only params, such as alpha, reuses the compiled step of an earlier one), and an estimate of the stepping
alone (the chunks after the first, scaled to all steps: "step s"), which the plot uses. A setting that fails is part of the
result: ``ValueError`` (refused before compiling) and ``sphjax.SimulationError`` (stopped while running)
are caught and their message recorded, as are warnings (``sphjax.ConvergenceWarning``, CFL warnings)
and the steps whose true PPE residual (``StepDiagnostics.ppe_residual``) ended above the tolerance.
Writes JSON and a PNG (error against wall time, one marker per factor).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import jax
import matplotlib
import matplotlib.ticker
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import sphjax
from sphjax import martin_moyce
from sphjax.scenes import dam_break, hydrostatic_tank
from sphjax.studies import guarded_simulate, run_tank, solver_statistics, stepping_seconds

T_END = 0.68
FRONT_EVERY = 0.01
TANK_SECONDS = 1.0
TANK_DEPTH = 0.5
DEFAULT = {"resolution": 20, "cfl": 0.2, "rtol": 1e-4, "alpha": sphjax.DEFAULT_RELAXATION, "precision": "float32"}


def settings(quick: bool) -> list[tuple[str, str, dict]]:
    """(factor, label, changes to DEFAULT) for every run of the study."""
    spacing = (10, 20, 40) if quick else (10, 20, 40, 80)
    out = [("spacing", f"a/{r}", {"resolution": r}) for r in spacing]
    out += [("cfl", f"{c:g}", {"cfl": c}) for c in (0.1, 0.2, 0.25, 0.4)]
    out += [
        ("cfl", "0.4 (limit 0.5)", {"cfl": 0.4, "cfl_limit": 0.5}),
        ("cfl", "1.0 (limit 1.0)", {"cfl": 1.0, "cfl_limit": 1.0}),
        ("cfl", "1.5 (limit 1.0)", {"cfl": 1.5, "cfl_limit": 1.0}),
    ]
    out += [("rtol", f"{t:g}", {"rtol": t}) for t in (1e-2, 1e-3, 1e-4, 1e-6)]
    out += [("alpha", f"{a:g}", {"alpha": a}) for a in (0.0, 0.01, 0.1, 1.0)]
    out += [("precision", p, {"precision": p}) for p in ("float32", "float64")]
    out += [("precision", f"{p}, rtol 1e-6", {"precision": p, "rtol": 1e-6}) for p in ("float32", "float64")]
    out += [("free_surface", name, {"free_surface": name}) for name in sphjax.FREE_SURFACE_CONDITIONS]
    return out


def _key(values: dict) -> tuple:
    return tuple(sorted(values.items()))


def _scene_kwargs(values: dict) -> dict:
    kwargs = {"cfl": values["cfl"], "relaxation": values["alpha"], "ppe_rtol": values["rtol"]}
    for name in ("cfl_limit", "free_surface"):
        if name in values:
            kwargs[name] = values[name]
    return kwargs


def run_dam_break(values: dict) -> dict:
    """The 2D dam break to T_END with ``values``; front metrics, wall time, or what broke."""
    t_build = time.perf_counter()
    try:
        scene = dam_break(dim=2, resolution=values["resolution"], **_scene_kwargs(values))
    except ValueError as error:
        return {"ok": False, "error": "ValueError", "message": str(error), "wall_s": time.perf_counter() - t_build}
    state, params, config = scene.state, scene.params, scene.config
    dx, a = config.spacing, scene.description["column"]
    steps = math.ceil(T_END / config.dt - 1e-9)
    chunk = max(1, round(FRONT_EVERY / config.dt))
    fluid = np.asarray(state.particles.is_fluid)
    x0 = np.asarray(state.particles.position)
    times = [0.0]
    fronts = [martin_moyce.surge_front(x0[:, 0], x0[:, 1], fluid, dx, a=a)]
    stamps = []

    def record(current, diagnostics):
        stamps.append((time.perf_counter(), int(current.step)))
        x = np.asarray(current.particles.position)
        times.append(float(current.time))
        fronts.append(martin_moyce.surge_front(x[:, 0], x[:, 1], np.asarray(current.particles.is_fluid), dx, a=a))

    result = {"particles": int(state.particles.capacity), "dt": config.dt, "steps": steps}
    outcome, failure = guarded_simulate(state, params, config, steps=steps, chunk=chunk, callback=record)
    if failure:
        result.update(failure, failed_time=float(times[-1]))
        return result
    _, _, diagnostics, wall, caught = outcome
    T = martin_moyce.dimensionless_time(np.asarray(times), a=a)
    unshifted, shifted = martin_moyce.front_rms_pair(T, np.asarray(fronts))
    stepping = stepping_seconds(stamps, steps, wall)
    result.update(
        ok=True,
        wall_s=wall,
        stepping_s=stepping,
        front_rms_unshifted=unshifted,
        front_rms_shifted=shifted,
        front=[[float(t), float(z)] for t, z in zip(T, fronts)],
        **solver_statistics(diagnostics, values["rtol"]),
        density_error_max=float(np.max(diagnostics["density_error"])),
        cfl_max=float(np.max(diagnostics["cfl"])),
        warnings=caught,
    )
    return result


def run_tank_setting(values: dict) -> dict:
    """The still-water tank for TANK_SECONDS with ``values``; pressure error, wall time, or what broke."""
    t0 = time.perf_counter()
    try:
        scene = hydrostatic_tank(
            dim=2, spacing=TANK_DEPTH / values["resolution"], depth=TANK_DEPTH, **_scene_kwargs(values)
        )
    except ValueError as error:
        return {"ok": False, "error": "ValueError", "message": str(error), "wall_s": time.perf_counter() - t0}
    return run_tank(scene, TANK_SECONDS)


def run_setting(values: dict) -> dict:
    if values["precision"] == "float64":
        with jax.enable_x64(True):
            return {"dam_break": run_dam_break(values), "tank": run_tank_setting(values)}
    return {"dam_break": run_dam_break(values), "tank": run_tank_setting(values)}


def _outcome(r: dict, rtol: float) -> str:
    if not r["ok"]:
        return f"{r['error']}: {r['message']}"
    notes = [f"{w['count']} {w['category']} (first: {w['first']})" for w in r.get("warnings", [])]
    above = r.get("ppe_residual_above_rtol_steps", 0)
    if above:
        notes.append(
            f"true PPE residual above rtol = {rtol:g} on {above} of {r['steps']} steps (max {r['ppe_residual_max']:.2e}) "
            f"with {r['ppe_unconverged_steps']} steps flagged unconverged"
        )
    return "; ".join(notes) or "ok"


def print_table(rows: list[dict]) -> None:
    print(
        f"\n{'factor':<9} {'value':<16} {'N':>6} {'steps':>5} {'front rms':>9} {'T+0.175':>7} {'PPE it':>6} "
        f"{'resid':>7} {'wall s':>7} {'step s':>7} | {'p err':>7} {'wall s':>6} {'step s':>6}"
    )
    for row in rows:
        d, t = row["dam_break"], row["tank"]
        if d["ok"]:
            dam = (
                f"{d['particles']:>6} {d['steps']:>5} {d['front_rms_unshifted']:>9.3f} {d['front_rms_shifted']:>7.3f} "
                f"{d['ppe_iterations_mean']:>6.1f} {d['ppe_residual_max']:>7.1e} {d['wall_s']:>7.1f} "
                f"{d['stepping_s']:>7.1f}"
            )
        else:
            dam = (
                f"{d.get('particles', ''):>6} {d.get('steps', ''):>5} {'—':>9} {'—':>7} {'':>6} {'':>7} "
                f"{d['wall_s']:>7.1f} {'':>7}"
            )
        tank = (
            f"{t['pressure_error_mean']:>7.4f} {t['wall_s']:>6.1f} {t['stepping_s']:>6.1f}"
            if t["ok"]
            else f"{'—':>7} {t['wall_s']:>6.1f}"
        )
        print(f"{row['factor']:<9} {row['label']:<16} {dam} | {tank}")
    print("\noutcomes (dam break / tank):")
    for row in rows:
        rtol = row["values"]["rtol"]
        d, t = _outcome(row["dam_break"], rtol), _outcome(row["tank"], rtol)
        if d != "ok" or t != "ok":
            print(f"  {row['factor']} {row['label']}:\n    dam break: {d}\n    tank: {t}")


def _tag(row: dict) -> str:
    """A point's label: the varied value, or "default" (drawn once, by the spacing factor)."""
    if row["values"] == DEFAULT:
        return "default" if row["factor"] == "spacing" else ""
    return row["label"]


def plot(rows: list[dict], path: str) -> None:
    """Error against wall time: front RMS (filled: T + 0.175, hollow: unshifted) and tank pressure error."""
    markers = {"spacing": "o", "cfl": "s", "rtol": "^", "alpha": "D", "precision": "v", "free_surface": "P"}
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for k, (factor, marker) in enumerate(markers.items()):
        colour = f"C{k}"
        sel = [r for r in rows if r["factor"] == factor]
        dam = [r for r in sel if r["dam_break"]["ok"]]
        tank = [r for r in sel if r["tank"]["ok"]]
        if dam:
            xs = [r["dam_break"]["stepping_s"] for r in dam]
            shifted = [r["dam_break"]["front_rms_shifted"] for r in dam]
            unshifted = [r["dam_break"]["front_rms_unshifted"] for r in dam]
            axes[0].scatter(xs, shifted, marker=marker, color=colour, label=f"{factor} (T + 0.175)")
            axes[0].scatter(xs, unshifted, marker=marker, facecolors="none", edgecolors=colour)
            for r, x, y in zip(dam, xs, shifted):
                axes[0].annotate(_tag(r), (x, y), fontsize=6, xytext=(3, 3), textcoords="offset points")
        if tank:
            xs = [r["tank"]["stepping_s"] for r in tank]
            ys = [r["tank"]["pressure_error_mean"] for r in tank]
            axes[1].scatter(xs, ys, marker=marker, color=colour, label=factor)
            for r, x, y in zip(tank, xs, ys):
                axes[1].annotate(_tag(r), (x, y), fontsize=6, xytext=(3, 3), textcoords="offset points")
    axes[0].set(
        xscale="log",
        yscale="log",
        xlabel="stepping wall time, compilation excluded (s)",
        ylabel="surge-front RMS vs Martin & Moyce (hollow: unshifted)",
        title=f"2D dam break to t = {T_END} s (T = 3)",
    )
    axes[1].set(
        xscale="log",
        yscale="log",
        xlabel="stepping wall time, compilation excluded (s)",
        ylabel="hydrostatic pressure RMS / (rho0 g H)",
        title=f"still-water tank, {TANK_SECONDS:g} s",
    )
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
            axis.set_minor_locator(matplotlib.ticker.LogLocator(base=10, subs=(2.0, 5.0)))
            axis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        ax.legend(fontsize=7)
    fig.suptitle(
        f"sphjax ISPH, one factor at a time around a/20, CFL 0.2, rtol 1e-4, alpha {DEFAULT['alpha']:g}, float32"
        " (2 shared CPU cores)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="spacing a/10 to a/40 only")
    parser.add_argument(
        "--factors", nargs="+", choices=("spacing", "cfl", "rtol", "alpha", "precision", "free_surface"),
        help="run only these factors",
    )
    parser.add_argument("--json", default="output/isph_tradeoff.json")
    parser.add_argument("--plot", default="output/isph_tradeoff.png")
    args = parser.parse_args(argv)
    for path in (args.json, args.plot):
        if os.path.dirname(path):
            os.makedirs(os.path.dirname(path), exist_ok=True)

    chosen = [s for s in settings(args.quick) if args.factors is None or s[0] in args.factors]
    print(f"{len(chosen)} settings, each a 2D dam break to t = {T_END} s and a still-water tank for {TANK_SECONDS} s")
    print("(wall times on 2 CPU cores shared with other jobs: upper bounds)")
    cache: dict[tuple, dict] = {}
    rows = []
    start = time.perf_counter()
    for factor, label, change in chosen:
        values = {**DEFAULT, **change}
        key = _key(values)
        if key not in cache:
            cache[key] = run_setting(values)
        rows.append({"factor": factor, "label": label, "values": values, **cache[key]})
        d, t = cache[key]["dam_break"], cache[key]["tank"]
        summary = (
            f"front rms {d['front_rms_unshifted']:.3f} / {d['front_rms_shifted']:.3f}"
            if d["ok"]
            else f"dam break {d['error']}"
        )
        summary += f", tank p err {t['pressure_error_mean']:.4f}" if t["ok"] else f", tank {t['error']}"
        print(f"  {factor} {label}: {summary}  [{time.perf_counter() - start:.0f} s elapsed]", flush=True)
    print_table(rows)
    with open(args.json, "w") as f:
        json.dump({"default": DEFAULT, "t_end": T_END, "tank_seconds": TANK_SECONDS, "rows": rows}, f, indent=2)
    plot(rows, args.plot)
    print(f"wrote {args.json} and {args.plot}")


if __name__ == "__main__":
    main()
