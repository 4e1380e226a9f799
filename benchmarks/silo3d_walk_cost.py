"""The cost of one walk part of the 3D silo (``kernels.walk_silo3d``), with and without the
soft-core relaxation, at substeps 4 (the run file's) and 1, on runs/silo3d_small.toml
(5 500 grains, 16 x 6 d, R_s = 2.6, relaxation within R_s + 1 d, alpha 0.8, tolerance
0.01 d, at most 8 iterations per part).

Each case deposits the packing (seed 1), walks 50 spots to compile, then times
``walk_packing`` for ``--spots`` spots from the deposited packing and reports µs per walk
part, the grains discharged and the relaxation iterations per part. With ``--before REV``
the same cases also run on the code of git revision REV (checked out into a temporary
git worktree, removed afterwards), interleaved case by case with this tree's, so that the
two columns see the same machine load; ``--repeat R`` runs every pair R times, alternating,
and reports the medians. Each case runs in a fresh Python process.

    PYTHONPATH=. python benchmarks/silo3d_walk_cost.py --before 5d39426

writes benchmarks/results/silo3d_walk_cost.txt (``--out`` elsewhere, ``--out -``: stdout
only) with the command at its top.
"""
import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numba

ROOT = Path(__file__).resolve().parent.parent
RUN_FILE = ROOT / "runs" / "silo3d_small.toml"
CASES = [("substeps 4, relaxed", ["walk.substeps=4", "relaxation.enabled=true"]),
         ("substeps 4, no relaxation", ["walk.substeps=4", "relaxation.enabled=false"]),
         ("substeps 1, relaxed", ["walk.substeps=1", "relaxation.enabled=true"]),
         ("substeps 1, no relaxation", ["walk.substeps=1", "relaxation.enabled=false"]),
         # the calibrated spots of docs/scripts/silo3d_vs_dem.py, at the default cap and 2
         ("calibrated, cap 8", ["walk.substeps=1", "relaxation.enabled=true",
                                "spot.step=1.788", "spot.free_volume=0.3005"]),
         ("calibrated, cap 2", ["walk.substeps=1", "relaxation.enabled=true",
                                "spot.step=1.788", "spot.free_volume=0.3005",
                                "relaxation.iterations=2"]),
         # the same with [relaxation] mobile = "shell_first" and its V_s of
         # results/silo3d_vs_dem_shell_first.txt (the default's re-calibration: 0.2574)
         ("calibrated shell_first", ["walk.substeps=1", "relaxation.enabled=true",
                                     "spot.step=1.788", "spot.free_volume=0.2597",
                                     "relaxation.mobile=shell_first"]),
         ("calibrated shell_first, cap 3", ["walk.substeps=1", "relaxation.enabled=true",
                                            "spot.step=1.788", "spot.free_volume=0.2597",
                                            "relaxation.mobile=shell_first",
                                            "relaxation.iterations=3"]),
         ("calibrated shell_first, cap 5", ["walk.substeps=1", "relaxation.enabled=true",
                                            "spot.step=1.788", "spot.free_volume=0.2512",
                                            "relaxation.mobile=shell_first",
                                            "relaxation.iterations=5"])]

# run in a fresh process with PYTHONPATH = the tree measured
MEASURE = """
import json, sys, time
import numpy as np
from mcspot.config import load
from mcspot.geometries import make_geometry
run_file, spots, settings = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
cfg = load(run_file, settings + [f"run.spots={spots}"])
g = make_geometry(cfg)
rng = np.random.default_rng(1)
pos, d = g.initial_packing(rng)
g.walk_packing(rng, 50, pos.copy(), d)          # compile (or load the cache)
t = time.perf_counter()
s = g.walk_packing(rng, spots, pos, d)
t = time.perf_counter() - t
print(json.dumps({"us_per_part": t / s.parts * 1e6, "parts": s.parts, "seconds": t,
                  "discharged": s.grains_discharged,
                  "iterations_per_part": s.relax_iterations / s.parts}))
"""


def measure(tree: Path, settings: list[str], spots: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", MEASURE, str(RUN_FILE), str(spots),
                          *settings], cwd=tree, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"measurement in {tree} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def median_run(runs: list[dict]) -> dict:
    """The run of median time (the runs differ in time only: the same seed and settings)."""
    return sorted(runs, key=lambda r: r["us_per_part"])[len(runs) // 2]


def git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], check=True, capture_output=True,
                          text=True).stdout.strip()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--spots", type=int, default=2000)
    p.add_argument("--before", metavar="REV", help="also time git revision REV")
    p.add_argument("--repeat", type=int, default=1, help="runs per case and tree (medians)")
    p.add_argument("--case", action="append", default=[], metavar="TEXT",
                   help="only the cases whose name contains TEXT (repeatable)")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" /
                                         "silo3d_walk_cost.txt"))
    args = p.parse_args()
    head = git("rev-parse", "--short", "HEAD")
    dirty = " (+ uncommitted changes)" if git("status", "--porcelain", "--", "mcspot") else ""
    lines = ["# PYTHONPATH=. python benchmarks/silo3d_walk_cost.py " + " ".join(sys.argv[1:]),
             f"# {platform.machine()}, python {platform.python_version()}, numba "
             f"{numba.__version__}, {os.cpu_count()} cores (shared with other jobs: "
             "timings vary by ~+-20 %)",
             f"# {RUN_FILE.relative_to(ROOT)}, {args.spots} spots after a 50-spot warm-up, "
             "packing seed 1; us per walk part (wall clock / parts)"
             + (f", the median of {args.repeat} runs" if args.repeat > 1 else ""),
             f"# after: this tree, {head}{dirty}"]
    with tempfile.TemporaryDirectory() as tmp:
        before = None
        if args.before:
            before = Path(tmp) / "before"
            git("worktree", "add", "--detach", str(before), args.before)
            lines.append(f"# before: {git('rev-parse', '--short', args.before)}")
        lines.append("")
        lines.append(f"{'case':28s} {'before':>10s} {'after':>10s} {'speed-up':>9s}   "
                     "(discharged, iterations/part: before | after)")
        try:
            for name, settings in CASES:
                if args.case and not any(text in name for text in args.case):
                    continue
                olds, news = [], []
                for _ in range(args.repeat):
                    if before:
                        olds.append(measure(before, settings, args.spots))
                    news.append(measure(ROOT, settings, args.spots))
                old = median_run(olds) if before else None
                new = median_run(news)
                if old:
                    row = (f"{name:28s} {old['us_per_part']:8.1f}us {new['us_per_part']:8.1f}us "
                           f"{old['us_per_part'] / new['us_per_part']:8.1f}x   "
                           f"({old['discharged']}, {old['iterations_per_part']:.4f} | "
                           f"{new['discharged']}, {new['iterations_per_part']:.4f})")
                else:
                    row = (f"{name:28s} {'':>10s} {new['us_per_part']:8.1f}us {'':>9s}   "
                           f"({new['discharged']}, {new['iterations_per_part']:.4f})")
                print(row, flush=True)
                lines.append(row)
        finally:
            if before:
                git("worktree", "remove", "--force", str(before))
    text = "\n".join(lines) + "\n"
    if args.out != "-":
        Path(args.out).write_text(text)
    print(text, end="")


if __name__ == "__main__":
    main()
