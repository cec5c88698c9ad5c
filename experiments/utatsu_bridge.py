"""Span 8 of the Utatsu Bridge hit by the 2011 tsunami: ``python -m experiments.utatsu_bridge``.

Modes:
- ``--mode seed``: the seed's case, a water body 15 m high moving at 10 m/s whose water keeps
  entering at 10 m/s past the reservoir's front (30 m), into one structure stage with the deck;
- ``--mode multiscale`` (default): a thrust fault off the built-in synthetic coast, shallow-water
  propagation into the bay, a run-up particle stage from the bay's interface, a structure stage
  around the deck;
- ``--scene PATH``: any scene file (``docs/scenes.md``);
- ``--dim 3 --mode seed``: the whole span between its piers in 3D (``experiments.bridge_3d``, default
  spacing 1 m); the default ``--dim 2`` is a vertical slice through the deck's cross-section.

Writes into ``--out``: ``utatsu_bridge.h5`` (deck series, interface series, summary; each particle
stage's snapshots in ``<stage>.h5`` with an XDMF sidecar, linked from the main file), ``deck.png``
(displacement, rotation and forces against time), ``snapshots.png``; prints a summary and writes
it with ``--json PATH``. Schema in docs/output.md. The runner is :func:`coupling.run.run`, the scenes
:mod:`coupling.bridge_scenes`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from coupling.bridge_scenes import multiscale_scene, seed_scene
from coupling.run import print_summary, run
from coupling.scene_config import load_scene
from experiments import bridge_3d


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=("seed", "multiscale"), default="multiscale")
    parser.add_argument("--scene", type=Path, help="a scene file; overrides --mode")
    parser.add_argument("--dim", type=int, choices=(2, 3), default=2)
    parser.add_argument("--spacing", type=float, help="finest particle spacing (m); default: the scene's (0.5 m)")
    parser.add_argument("--velocity", type=float, default=10.0, help="seed mode: inflow velocity (m/s)")
    parser.add_argument("--duration", type=float, default=3.5, help="seed mode: simulated time (s)")
    parser.add_argument("--out", type=Path, default=Path("output/utatsu_bridge"))
    parser.add_argument("--json", type=Path)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    if args.dim == 3:
        if args.mode != "seed" or args.scene is not None:
            parser.error("--dim 3: the 3D span runs the seed's inflow (--mode seed); the multi-scale chain is 2D")
        forwarded = ["--runs", "3d", "--spacing", str(args.spacing or 1.0), "--duration", str(args.duration)]
        forwarded += ["--out", str(args.out)] + (["--json", str(args.json)] if args.json else [])
        forwarded += ["--no-progress"] if args.no_progress else []
        return bridge_3d.main(forwarded)
    if args.scene is not None:
        scene, mode = load_scene(args.scene), "scene"
        if scene.dim == 3:
            parser.error(f"--scene {args.scene}: a 3D scene; run python -m experiments.bridge_3d")
    elif args.mode == "seed":
        scene, mode = seed_scene(args.spacing, args.velocity, duration=args.duration), "seed"
    else:
        scene, mode = multiscale_scene(args.spacing), "multiscale"
    result = run(scene, args.out, progress=not args.no_progress, mode=mode).summary
    print_summary(result)
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
