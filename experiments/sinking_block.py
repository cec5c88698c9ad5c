"""A block denser than water released in the ISPH tank sinks onto the bed and comes to rest, two-way coupled.

    python -m experiments.sinking_block [--time 2] [--spacing 0.025] [--density 2000] [--gap-layers 2]
                                        [--float32] [--out DIR] [--json PATH]
    python -m experiments.sinking_block --extremes [--float32] [--json PATH]

The block (0.1 m × 0.1 m, concrete contact with Hunt–Crossley damping c = 100 s/m) starts at rest 2 dx above the
bed plane, at the centre of a 0.6 m wide tank of still water 0.3 m deep (`coupling.scenes.sinking_block`). The bed
plane lies ``--gap-layers`` particle layers above the face of the tank's bottom wall: the body rests on it as on
sparse supports, with that many layers of water beneath it (0: flush with the wall, no water under the body, and
the contact force is then W + ρ_w g (H − y_top) B, the weight and the water above: "flush_bed_reference").
Writes a PNG of the contact force and the water's vertical force against time and, with --json, the contact
force averaged over the second half of the run against the submerged weight (ρ_b − ρ_w) g V, the final speed and
the wall time. Runs in float64 unless --float32 (a resting concrete contact is below float32's resolution of the
position; see docs/accuracy.md). If a particle leaves the domain or the body's solve fails, it says so.

With --extremes it runs instead the stability cases of tests/coupling/test_body_extremes.py for 200 steps each —
density ratio 0.1 (the floating rectangle at 100 kg/m³), 10 (this block at 10 000 kg/m³), a 20 m/s impact on the
bed, the block touching a side wall and the bed at t = 0 — and prints each outcome (failed body solves, particles
out of the domain or past a wall's first layer, deepest indentation, largest body speed after the first step).
The runs are ``coupling.sinking.run`` and ``coupling.sinking.extreme``.
"""

import argparse
import json
import pathlib

import jax
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from coupling.sinking import EXTREMES, WATER_DENSITY, extreme, run


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time", type=float, default=2.0, help="physical time to simulate [s]")
    parser.add_argument("--spacing", type=float, default=0.025, help="particle spacing [m]")
    parser.add_argument("--density", type=float, default=2000.0, help="body density [kg/m^3], above 1000")
    parser.add_argument("--gap-layers", type=int, default=2, help="water layers between bed plane and tank floor")
    parser.add_argument("--float32", action="store_true", help="run in float32 instead of float64")
    parser.add_argument("--extremes", action="store_true", help="run the stability cases instead (200 steps each)")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("output/sinking_block"))
    parser.add_argument("--json", type=pathlib.Path, default=None)
    args = parser.parse_args(argv)
    if not args.density > WATER_DENSITY:
        parser.error(f"--density: must exceed {WATER_DENSITY:g} kg/m^3 for a sinking body, got {args.density}")
    if args.time <= 0:
        parser.error(f"--time: must be > 0 s, got {args.time}")
    if args.gap_layers < 0:
        parser.error(f"--gap-layers: must be >= 0, got {args.gap_layers}")
    jax.config.update("jax_enable_x64", not args.float32)
    if args.extremes:
        outcomes = []
        for name in EXTREMES:
            outcome = extreme(name)
            outcomes.append(outcome)
            print(
                f"{name} ({outcome['dtype']}): {outcome['failed_body_solves']} failed body solves, "
                f"{outcome['max_out_of_domain']} out of domain, {outcome['fluid_past_walls']} past a wall, "
                f"deepest indentation {outcome['max_indentation_over_dx']:.2g} dx, top speed "
                f"{outcome['max_speed_after_first_step_m_s']:.3g} m/s, final {outcome['final_speed_m_s']:.2g} m/s, "
                f"{outcome['wall_time_s']:.1f} s"
            )
        if args.json is not None:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(outcomes, indent=2))
        return
    metrics, series = run(spacing=args.spacing, density=args.density, gap_layers=args.gap_layers, seconds=args.time)

    args.out.mkdir(parents=True, exist_ok=True)
    figure, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    axes[0].plot(series["time"], series["contact"], label="contact (step mean)")
    axes[0].plot(series["time"], series["fluid"], label="water, vertical")
    axes[0].axhline(metrics["submerged_weight_N_per_m"], color="k", linestyle="--", label="(ρ_b − ρ_w) g V")
    axes[0].set_ylabel("force (N/m)")
    axes[0].set_ylim(-50, 4 * metrics["submerged_weight_N_per_m"])
    axes[0].legend()
    axes[1].plot(series["time"], series["contact"] / metrics["submerged_weight_N_per_m"] - 1.0)
    axes[1].set_ylim(-0.5, 0.5)
    axes[1].set_ylabel("contact / submerged weight − 1")
    axes[1].set_xlabel("t (s)")
    figure.tight_layout()
    figure.savefig(args.out / "sinking_block.png", dpi=100)
    plt.close(figure)

    flush = args.gap_layers == 0
    reference = metrics["flush_bed_reference_N_per_m" if flush else "submerged_weight_N_per_m"]
    print(
        f"sinking block: contact force {metrics['mean_contact_force_N_per_m']:.2f} N/m over the second half vs "
        + ("weight + water above" if flush else "submerged weight")
        + f" {reference:.2f} ({metrics['mean_contact_force_N_per_m'] / reference - 1:+.1%}), "
        f"final speed {metrics['final_speed_m_s']:.2g} m/s, {metrics['steps']} steps, {metrics['wall_time_s']:.1f} s"
    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(metrics, indent=2))
    if metrics["failure"]:
        raise SystemExit(f"sinking block: {metrics['failure']}")


if __name__ == "__main__":
    main()
