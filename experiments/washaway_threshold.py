"""The inflow velocity at which the seed's deck is lost: ``python -m experiments.washaway_threshold``.

Seed mode of :mod:`experiments.utatsu_bridge` (a water body ``--surface`` m high, 15 m by default,
entering at a variable velocity), 2D slice, at a coarse ``--spacing``. The velocity is bisected
between one that keeps the deck on its piers (``--low``) and one that loses it (``--high``) until
the bracket is narrower than ``--tolerance`` (m/s); both ends are run first and must behave as
claimed (the runs and the search: :mod:`coupling.threshold`). ``--criterion`` says what "lost" means:

- ``washed_away`` (default): :func:`coupling.deck.washed_away` at the end of the run,
  the deck's centre has left the pier cap (more than half the cap's width, 4.3 m, from where it
  started) or it has turned past 90°;
- ``dislodged``: the deck has left its bearings at some time in the run
  (:func:`coupling.deck.dislodged`): it slid by more than half a bearing pad (0.3 m), rose by more
  than the shear keys' reach above the girder bottoms (0.25 m) or tilted by more than it can while
  resting on its outer bearings (atan(0.25 / 8.2) = 1.7°). The contact has no friction, so what holds a deck that has slid to
  its shear keys is their being rigid walls, and a deck tipped over its landward keys is carried
  off later under a flow that keeps coming: this threshold depends little on how long the run
  lasts, once the water has reached the deck.

``--duration`` (s, default 3.5, the seed's own) must give a lost deck time to show it: at 10 m/s
and 0.5 m the water reaches the deck at 0.44 s, the deck tips landward about its landward
shear keys, clears them near 2 s and its centre passes 4.3 m at 2.3 s (at 7–8 m/s: 2.9–3.1 s); a
slower inflow reaches it later, so a deck that is lost only after 3.5 s counts as kept (the
threshold is one for this duration, an upper bound on the one for a longer flood).

Bisection, not a vmap sweep: ``--vmap-probe STEPS`` times one pure run
(:func:`coupling.pipeline.stage_runner`) against one ``jax.vmap`` of it over ``--probe-velocities``,
built for the fastest of them. On 2 CPU cores a vmapped member costs about 1.5 single runs (the
batch runs at the fastest member's time step, and every iterative solve, PPE and body ODE, runs
until its slowest member converges), and a sweep needs one member per tolerance step (17 for
0.5 m/s over 2–10 m/s) where bisection needs 6 runs; a batch also skips the host's chunk checks
(neighbour overflow, NaN, pool). A sweep pays where a GPU runs the members side by side.

Writes into ``--out``: one seed-run directory per velocity (``v_<velocity>``: HDF5, plots), and
``washaway_threshold.png`` (final displacement and maximum rotation of every run against velocity);
prints one line per run and the result, and writes it with ``--json PATH`` (bracket history,
threshold, runs, wall time).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from coupling.plots import plot_threshold_runs
from coupling.threshold import CRITERIA, bisect, deck_run, vmap_probe


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing", type=float, default=0.5, help="particle spacing (m)")
    parser.add_argument("--duration", type=float, default=3.5, help="simulated time of each run (s)")
    parser.add_argument("--surface", type=float, default=15.0, help="height of the water body (m)")
    parser.add_argument("--low", type=float, default=2.0, help="a velocity that keeps the deck (m/s)")
    parser.add_argument("--high", type=float, default=10.0, help="a velocity that loses the deck (m/s)")
    parser.add_argument("--tolerance", type=float, default=0.5, help="width of the final bracket (m/s)")
    parser.add_argument("--criterion", choices=CRITERIA, default="washed_away", help="what counts as lost")
    parser.add_argument("--out", type=Path, default=Path("output/washaway_threshold"))
    parser.add_argument("--json", type=Path)
    parser.add_argument(
        "--vmap-probe",
        type=int,
        metavar="STEPS",
        help="instead of bisecting, time STEPS steps of one run against one vmap over --probe-velocities",
    )
    parser.add_argument("--probe-velocities", type=float, nargs="+", default=[2.0, 4.0, 6.0, 8.0])
    args = parser.parse_args(argv)
    if args.vmap_probe is not None:
        probe = vmap_probe(
            args.probe_velocities, spacing=args.spacing, duration=args.duration, surface=args.surface, steps=args.vmap_probe
        )
        if args.json:
            args.json.write_text(json.dumps(probe, indent=2))
        return probe
    args.out.mkdir(parents=True, exist_ok=True)
    began = time.perf_counter()
    print(
        f"washaway threshold: seed scene, {args.surface:g} m water, spacing {args.spacing:g} m, "
        f"{args.duration:g} s per run, bracket [{args.low:g}, {args.high:g}] m/s to {args.tolerance:g} m/s, "
        f"lost = {args.criterion}"
    )
    found = bisect(
        args.low,
        args.high,
        args.tolerance,
        lambda v: deck_run(v, spacing=args.spacing, duration=args.duration, surface=args.surface, out=args.out),
        criterion=args.criterion,
    )
    wall = time.perf_counter() - began
    low, high = found["bracket_m_s"]
    plot_threshold_runs(
        found["runs"],
        (low, high),
        args.out / "washaway_threshold.png",
        f"seed deck, {args.surface:g} m water, {args.spacing:g} m, {args.duration:g} s",
        args.criterion,
    )
    result = {
        "threshold_m_s": found["threshold_m_s"],
        "bracket_m_s": [low, high],
        "brackets": found["brackets"],
        "criterion": args.criterion,
        "spacing_m": args.spacing,
        "duration_s": args.duration,
        "surface_m": args.surface,
        "tolerance_m_s": args.tolerance,
        "runs": found["runs"],
        "wall_time_s": wall,
    }
    print(f"deck lost ({args.criterion}) between {low:.3f} and {high:.3f} m/s: threshold {result['threshold_m_s']:.3f} ± {0.5 * (high - low):.3f} m/s")
    print(f"{len(found['runs'])} runs, wall time {wall:.0f} s; plot {args.out / 'washaway_threshold.png'}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
