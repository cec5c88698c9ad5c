"""A square moved through still water on the SPHERIC test 6 velocity law: the coupled force sum on a prescribed motion.

    python -m experiments.moving_body [--duration 5] [--spacing 0.025] [--reynolds 100] [--speed 1] [--depth 5]
                                      [--out DIR] [--json PATH]

The square (`coupling.scenes.moving_square`: side D = 0.2 m, tank 10 D long, water ``--depth`` D deep under gravity
with a free surface, the square's centre 1.5 D from the left wall and 2.5 D above the bed, ν = U D / Re) is
accelerated from rest to U = ``--speed`` m/s by SPHERIC test 6's law — the acceleration
a(t*) = (U²/D) · 2.8209512 exp(−(t* − 0.5256522)² / (2 · 0.1414215²)), t* = t U / D, a fit to the benchmark's
Motion.dat that reaches U at t* ≈ 1 — and then held at U, to ``--duration`` D/U. The motion is prescribed: the body
has `coupling.scenes.PRESCRIBED_DENSITY` and its rigid "gravity" is set to a(t) at every step, so the force the
coupled step sums (pressure only; no viscous force on the body) changes nothing. Writes a PNG of C_d against t*
and, with --json, the mean and range of C_d = −F_x / (½ ρ U² D) after start-up (t* ≥ 1.5), the number of steps
after start-up (t* ≥ 0.25) where the force does not oppose the motion, the largest and RMS step-to-step change
of F_x relative to its mean, the mean lift against the buoyancy ρ g D², and the wall time. The run is
:func:`coupling.prescribed_motion.run_moving_square`.
"""

import argparse
import json
import pathlib

import matplotlib

from coupling.prescribed_motion import SPEED, STARTED, run_moving_square

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0, help="run length in D/U (SPHERIC runs to 8)")
    parser.add_argument("--spacing", type=float, default=0.025, help="particle spacing [m]; D = 0.2 m")
    parser.add_argument("--reynolds", type=float, default=100.0, help="U D / ν")
    parser.add_argument("--speed", type=float, default=SPEED, help="top speed U [m/s]")
    parser.add_argument("--depth", type=float, default=5.0, help="water depth in D (SPHERIC's box: 5)")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("output/moving_body"))
    parser.add_argument("--json", type=pathlib.Path, default=None)
    args = parser.parse_args(argv)
    if args.duration <= STARTED:
        parser.error(f"--duration: must exceed the start-up, {STARTED} D/U, got {args.duration}")
    for name in ("reynolds", "speed"):
        if getattr(args, name) <= 0:
            parser.error(f"--{name}: must be > 0, got {getattr(args, name)}")
    if args.depth < 3.5:
        parser.error(f"--depth: must be at least 3.5 D to cover the square, got {args.depth}")
    metrics, series = run_moving_square(
        duration=args.duration, spacing=args.spacing, reynolds=args.reynolds, speed=args.speed, depth=args.depth
    )

    args.out.mkdir(parents=True, exist_ok=True)
    figure, axis = plt.subplots(figsize=(7, 4))
    shown = series["t_star"] >= 0.25
    axis.plot(series["t_star"][shown], series["drag_coefficient"][shown], lw=0.8, label="this code (pressure)")
    axis.axhspan(1.5, 2.0, color="k", alpha=0.1, label="SPHERIC test 6, Re = 100")
    axis.set_ylim(0, 6)
    axis.set_xlabel("t U / D")
    axis.set_ylabel("C_d")
    axis.legend()
    figure.tight_layout()
    figure.savefig(args.out / "moving_body.png", dpi=100)
    plt.close(figure)

    print(
        f"moving body: C_d {metrics['mean_drag_coefficient']:.2f} (range {metrics['min_drag_coefficient']:.2f}–"
        f"{metrics['max_drag_coefficient']:.2f}) for t* ≥ {STARTED}, {metrics['steps_not_opposing_motion']} steps "
        f"not opposing the motion, largest step change {metrics['max_step_change_over_mean_drag']:.2f} of the mean "
        f"drag, {metrics['steps']} steps, {metrics['wall_time_s']:.1f} s"
    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(metrics, indent=2))
    if metrics["failure"]:
        raise SystemExit(f"moving body: {metrics['failure']}")


if __name__ == "__main__":
    main()
