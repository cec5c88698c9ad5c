"""Speed against accuracy for the long-wave stage: ``python -m experiments.swe_tradeoff``.

Solitary-wave run-up on a plane beach (Synolakis 1987) for several grid spacings and Courant numbers:
run-up error against the run-up law and wall time; then the extremes — the Courant number at and above
the bound, a very gentle and a very steep beach, and the dry-cell threshold. Prints markdown tables,
writes ``tradeoff.png`` and ``tradeoff.json`` into ``--out``. The case and its measurement are
``swe.runup.solitary_case`` and ``swe.runup.measure``.
"""

import argparse
import dataclasses
import json
from pathlib import Path

import matplotlib

from swe import check_inputs
from swe.runup import DEPTH, measure, solitary_case

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def _row(entry: dict) -> str:
    return (
        f"| {entry['height_over_depth']:.4g} | {entry['cotangent']:.4g} | {entry['dx_over_depth']:.4g} | {entry['courant']:.2f} | "
        f"{entry['minimum_depth']:.0e} | {entry['cells']} | {entry['steps']} | {entry['wall_s']:.2f} | {entry['run_up']:.4f} | "
        f"{entry['synolakis']:.4f} | {100 * entry['relative_error']:+.1f} % | {entry['max_courant_seen']:.2f} |"
    )


HEADER = (
    "| H/d | cot β | Δx/d | Courant | min depth (m) | cells | steps | wall (s) | R (m) | Synolakis R (m) | error | max Courant seen |\n"
    "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("output/swe_tradeoff"))
    parser.add_argument("--spacings", type=float, nargs="+", default=(0.1, 0.05, 0.025, 0.0125), help="dx / d")
    parser.add_argument("--courants", type=float, nargs="+", default=(0.25, 0.5, 0.9, 1.0))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    sweep = []
    print("Solitary wave H/d = 0.019 on a 1:19.85 beach")
    print(HEADER)
    for dx in args.spacings:
        for courant in args.courants:
            entry = measure(0.019, 19.85, dx * DEPTH, courant)
            sweep.append(entry)
            print(_row(entry), flush=True)

    print("\nExtremes")
    print(HEADER)
    extremes = []
    for label, kwargs in (
        (
            "gentle beach 1:100, H/d = 0.004 (non-breaking), dx = d/10",
            dict(height=0.004, cotangent=100.0, dx=0.1, courant=0.9),
        ),
        (
            "gentle beach 1:100, H/d = 0.004 (non-breaking), dx = d/40",
            dict(height=0.004, cotangent=100.0, dx=0.025, courant=0.9),
        ),
        (
            "gentle beach 1:100, H/d = 0.019 (beyond the breaking limit)",
            dict(height=0.019, cotangent=100.0, dx=0.1, courant=0.9),
        ),
        ("steep beach 1:2.75, dx = d/40", dict(height=0.019, cotangent=2.75, dx=0.025, courant=0.9)),
        ("steep beach 1:2.75, dx = d/160", dict(height=0.019, cotangent=2.75, dx=0.00625, courant=0.9)),
        ("dry threshold 1e-2 m", dict(height=0.019, cotangent=19.85, dx=0.025, courant=0.9, minimum_depth=1e-2)),
        ("dry threshold 1e-6 m", dict(height=0.019, cotangent=19.85, dx=0.025, courant=0.9, minimum_depth=1e-6)),
    ):
        entry = measure(**{**kwargs, "dx": kwargs["dx"] * DEPTH})
        entry["label"] = label
        extremes.append(entry)
        print(_row(entry) + f" {label}", flush=True)

    config, params, state, _, _ = solitary_case(0.019, 19.85, 0.05, 1.0)
    try:
        check_inputs(dataclasses.replace(config, time_step=1.05 * config.time_step), params, state)
        refusal = "accepted"
    except ValueError as error:
        refusal = str(error)
    print(f"\nCourant 1.05: refused before compiling: {refusal}")

    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for courant in args.courants:
        rows = [e for e in sweep if e["courant"] == courant]
        left.loglog(
            [e["dx_over_depth"] for e in rows],
            [abs(e["relative_error"]) for e in rows],
            "o-",
            label=f"Courant {courant}",
        )
        right.loglog(
            [e["wall_s"] for e in rows], [abs(e["relative_error"]) for e in rows], "o-", label=f"Courant {courant}"
        )
    left.set_xlabel("Δx / d")
    left.set_ylabel("|R / R_Synolakis − 1|")
    right.set_xlabel("wall time (s)")
    for axis in (left, right):
        axis.axhline(0.05, color="k", lw=0.6, ls="--")
        axis.grid(alpha=0.3, which="both")
        axis.legend(fontsize=8)
    figure.suptitle("Solitary-wave run-up, H/d = 0.019, 1:19.85 beach")
    figure.tight_layout()
    figure.savefig(args.out / "tradeoff.png", dpi=120)
    plt.close(figure)
    report = {"sweep": sweep, "extremes": extremes, "courant_above_bound": refusal}
    (args.out / "tradeoff.json").write_text(json.dumps(report, indent=2))
    print(f"\nwrote {args.out}/tradeoff.png and tradeoff.json")
    return report


if __name__ == "__main__":
    main()
