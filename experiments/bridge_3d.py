"""The 3D span against the 2D slice in the seed's inflow: ``python -m experiments.bridge_3d``.

The seed's case (:func:`coupling.bridge_scenes.seed_scene`: a reservoir 15 m high moving at 10 m/s
whose front is 30 m past the inflow face, fed at 10 m/s through the face, the deck centred 40 m
past it) at one coarse spacing, two ways, from the same stage (a shorter one than the seed's,
``--length``):

- ``3d``: the whole 30 m span between its two piers (walls to the water) in a channel ``--width``
  wide closed by side walls (:func:`coupling.stage3d.build_stage_3d`), fed across the whole width;
- ``2d``: the 2D slice through the deck (``coupling.stage.build_stage``, pier ``"support"``: the
  water passes the pier, as it does at mid-span).

``--spread-cfl`` adds 2D runs at other CFL numbers, to show how far the slice's answer moves when
only the time step changes: the yardstick for the 3D–2D differences at this spacing.

Prints and writes (``--json PATH``) a comparison: deck displacement, rotation about the span axis y
(the 2D sign: + from x towards z, i.e. anticlockwise seen from −y), the water's largest force per
metre of span (3D force / span length), wall time, particles and steps. Writes ``bridge_3d.png``
(the deck's series, 3D against 2D), ``snapshots_3d.png`` and ``bridge_3d.h5`` (every series) into
``--out``. The runs are :func:`coupling.run3d.compare`'s.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from coupling.run3d import RUNS, compare, print_summary


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing", type=float, default=1.0, help="particle spacing (m)")
    parser.add_argument("--duration", type=float, default=1.5, help="simulated time (s)")
    parser.add_argument("--width", type=float, default=36.0, help="3D channel width (m): span 30 m + piers 2 m + 2 m each side")
    parser.add_argument("--length", type=float, default=55.0, help="stage length (m); the outflow 5 m before its end")
    parser.add_argument("--runs", nargs="+", choices=RUNS, default=list(RUNS))
    parser.add_argument(
        "--spread-cfl", nargs="*", type=float, default=[], metavar="CFL",
        help="also run the 2D slice at these CFL numbers (seed: 0.2; at most 0.25) and report the spread",
    )
    parser.add_argument("--out", type=Path, default=Path("output/bridge_3d"))
    parser.add_argument("--json", type=Path)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    results = compare(
        args.runs, args.spacing, args.duration, args.width, args.length, args.out,
        spread_cfl=args.spread_cfl, progress=not args.no_progress,
    )
    print_summary(results)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
