"""SPlisHSPlasH 2.19 DFSPH and this code side by side on the 2D dam break (docs/benchmarks.md).

Run with the project's own interpreter from the repository root:

    .venv/bin/python experiments/peers/splishsplash/compare.py --divisors 40 80 --repeats 1 \\
        [--json output/peers/splishsplash_compare.json] [-- extra experiments.dam_break args]

Installs the peer into output/peers/splishsplash-venv first if its stamp is missing (install.sh).
For every divisor N it then runs, alternately and ``--repeats`` times each (peer, this, peer,
this, ...), the peer driver run_dambreak.py (--dx-divisor N) in the peer's venv and
``python -m experiments.dam_break --resolution N --json TMP --no-progress --out TMPDIR [extra]``
in this one, each as a subprocess. Whole-process wall time is measured here around each
subprocess (time.perf_counter before Popen and after wait); stepping time, steps, particles and
the front RMS come from each run's JSON. Prints one table (medians over repeats) with the ratio
this code / SPlisHSPlasH of whole-process time, and writes every run's record with --json.
Logs of every run go to output/peers/splishsplash-compare/.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
DEFAULT_VENV = ROOT / "output" / "peers" / "splishsplash-venv"
LOG_DIR = ROOT / "output" / "peers" / "splishsplash-compare"
PEER = "SPlisHSPlasH"
THIS = "this code"


def parse_args(argv):
    if "--" in argv:
        cut = argv.index("--")
        own, extra = argv[:cut], argv[cut + 1:]
    else:
        own, extra = argv, []
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--divisors", type=int, nargs="+", default=[40, 80], help="dx = a / N (default 40 80)")
    p.add_argument("--repeats", type=int, default=1, help="runs of each code per divisor (default 1)")
    p.add_argument("--venv", type=Path, default=DEFAULT_VENV, help="the peer's virtual environment")
    p.add_argument("--peer-arg", action="append", default=[],
                   help="extra option for run_dambreak.py (repeatable, e.g. --peer-arg=--threads=1)")
    p.add_argument("--json", type=Path, default=None, help="write every run's record here")
    args = p.parse_args(own)
    if args.repeats < 1:
        p.error("--repeats must be >= 1")
    args.extra = extra
    return args


def ensure_peer(venv: Path) -> str:
    if not (venv / ".splishsplash-installed").is_file():
        print(f"installing the peer into {venv} (install.sh)", flush=True)
        subprocess.run(["bash", str(HERE / "install.sh"), str(venv)], check=True, cwd=ROOT)
    return (venv / ".gldispatch").read_text().strip()


def timed_run(cmd, env, log_path: Path):
    log_path.parent.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()
    with open(log_path, "w") as log:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
        rc = proc.wait()
        whole = time.perf_counter() - t0
    return rc, whole, load_before, os.getloadavg()


def run_peer(args, gldispatch, n, k, tmp: Path):
    out = tmp / f"peer_{n}_{k}.json"
    env = dict(os.environ)
    env["LD_PRELOAD"] = (gldispatch + " " + env.get("LD_PRELOAD", "")).strip()
    env["OMP_NUM_THREADS"] = "2"
    cmd = [str(args.venv / "bin" / "python"), str(HERE / "run_dambreak.py"), "--dx-divisor", str(n),
           "--json", str(out), *args.peer_arg]
    rc, whole, l0, l1 = timed_run(cmd, env, LOG_DIR / f"splishsplash_{n}_{k}.log")
    data = json.loads(out.read_text()) if out.is_file() else None
    rec = {"code": PEER, "divisor": n, "repeat": k, "command": cmd, "rc": rc, "whole_s": whole,
           "load_before": l0, "load_after": l1, "log": str(LOG_DIR / f"splishsplash_{n}_{k}.log")}
    if data is not None:
        rec.update(particles=data["particles"], particles_text=f"{data['fluid_particles']} fluid",
                   steps=data["steps"], stepping_s=data["stepping_time_s"],
                   rms_unshifted=data["front_rms_unshifted"], rms_shifted=data["front_rms_shifted"],
                   result=data)
    return rec


def run_this(args, n, k, tmp: Path):
    out = tmp / f"this_{n}_{k}.json"
    out_dir = tmp / f"this_{n}_{k}"
    env = dict(os.environ)
    cmd = [sys.executable, "-m", "experiments.dam_break", "--resolution", str(n), "--json", str(out),
           "--no-progress", "--out", str(out_dir), *args.extra]
    rc, whole, l0, l1 = timed_run(cmd, env, LOG_DIR / f"this_{n}_{k}.log")
    data = json.loads(out.read_text()) if out.is_file() else None
    shutil.rmtree(out_dir, ignore_errors=True)
    rec = {"code": THIS, "divisor": n, "repeat": k, "command": cmd, "rc": rc, "whole_s": whole,
           "load_before": l0, "load_after": l1, "log": str(LOG_DIR / f"this_{n}_{k}.log")}
    if data is not None:
        fluid = data.get("fluid_particles")
        walls = data["particles"] - fluid if fluid is not None else None
        rec.update(particles=data["particles"],
                   particles_text=f"{fluid} fluid + {walls} wall" if fluid is not None else str(data["particles"]),
                   steps=data["steps"], stepping_s=data["stepping_time_s"],
                   rms_unshifted=data.get("front_rms_unshifted"), rms_shifted=data.get("front_rms_shifted"),
                   result=data)
    return rec


def median_of(records, key):
    vals = [r[key] for r in records if r.get(key) is not None]
    return statistics.median(vals) if vals else None


def fmt(x, spec):
    return "–" if x is None else format(x, spec)


def summarise(records, divisors):
    rows = []
    for n in divisors:
        per = {}
        for code in (PEER, THIS):
            rs = [r for r in records if r["divisor"] == n and r["code"] == code and r["rc"] == 0]
            per[code] = {
                "code": code, "divisor": n, "runs": len(rs),
                "particles": rs[0].get("particles_text") if rs else None,
                "steps": median_of(rs, "steps"), "whole_s": median_of(rs, "whole_s"),
                "stepping_s": median_of(rs, "stepping_s"),
                "rms_unshifted": median_of(rs, "rms_unshifted"), "rms_shifted": median_of(rs, "rms_shifted"),
            }
        p, t = per[PEER], per[THIS]
        ratio = t["whole_s"] / p["whole_s"] if t["whole_s"] and p["whole_s"] else None
        ratio_step = t["stepping_s"] / p["stepping_s"] if t["stepping_s"] and p["stepping_s"] else None
        for row in (p, t):
            row["ratio_whole_this_over_peer"] = ratio
            row["ratio_stepping_this_over_peer"] = ratio_step
            rows.append(row)
    return rows


def print_table(rows):
    head = ["a/dx", "code", "particles", "steps", "whole s", "stepping s", "front RMS unsh. / T+0.175",
            "this / SPlisHSPlasH whole (stepping)"]
    lines = []
    for r in rows:
        ratio = (f"{fmt(r['ratio_whole_this_over_peer'], '.2f')} ({fmt(r['ratio_stepping_this_over_peer'], '.2f')})"
                 if r["code"] == THIS else "")
        lines.append([str(r["divisor"]), r["code"], r["particles"] or "–", fmt(r["steps"], ".0f"),
                      fmt(r["whole_s"], ".1f"), fmt(r["stepping_s"], ".1f"),
                      f"{fmt(r['rms_unshifted'], '.3f')} / {fmt(r['rms_shifted'], '.3f')}", ratio])
    widths = [max(len(h), *(len(line[i]) for line in lines)) for i, h in enumerate(head)]
    print("  ".join(h.ljust(w) for h, w in zip(head, widths)))
    print("  ".join("-" * w for w in widths))
    for line in lines:
        print("  ".join(c.ljust(w) for c, w in zip(line, widths)))


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    gldispatch = ensure_peer(args.venv)
    started = datetime.datetime.now().astimezone()
    records = []
    tmp = Path(tempfile.mkdtemp(prefix="splishsplash_compare_"))
    try:
        for n in args.divisors:
            for k in range(args.repeats):
                for runner in ("peer", "this"):
                    rec = run_peer(args, gldispatch, n, k, tmp) if runner == "peer" else run_this(args, n, k, tmp)
                    records.append(rec)
                    status = "ok" if rec["rc"] == 0 else f"FAILED rc={rec['rc']}, see {rec['log']}"
                    print(f"a/{n} run {k + 1}/{args.repeats} {rec['code']}: whole {rec['whole_s']:.1f} s, "
                          f"stepping {fmt(rec.get('stepping_s'), '.1f')} s, {fmt(rec.get('steps'), '')} steps, "
                          f"load {rec['load_before'][0]:.2f} -> {rec['load_after'][0]:.2f} ({status})",
                          flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    rows = summarise(records, args.divisors)
    print()
    print_table(rows)
    finished = datetime.datetime.now().astimezone()
    print(f"\n{started:%Y-%m-%d %H:%M %Z} - {finished:%H:%M}, load average at the end "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}, {os.cpu_count()} CPUs")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            "started": started.isoformat(), "finished": finished.isoformat(),
            "divisors": args.divisors, "repeats": args.repeats, "extra_args": args.extra,
            "peer_args": args.peer_arg, "summary": rows, "runs": records,
            "machine": {"platform": platform.platform(), "python": platform.python_version(),
                        "cpu_count": os.cpu_count(), "load_at_end": os.getloadavg()},
        }, indent=1, default=float))
        print(f"wrote {args.json}")
    return 0 if all(r["rc"] == 0 for r in records) else 1


if __name__ == "__main__":
    sys.exit(main())
