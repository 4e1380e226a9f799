"""``mcspot bench`` of two source trees side by side, alternated, in one session.

    git worktree add /tmp/before COMMIT      # the baseline, checked out beside this tree
    python benchmarks/compare_trees.py AFTER_TREE --before /tmp/before [--alternations 5]
        [--spots 400000] [--repeats 3] [--realizations 8] [--json OUT.json]

Runs ``python -m mcspot bench --json`` with PYTHONPATH=BEFORE, then with PYTHONPATH=AFTER,
``--alternations`` times (before, after, before, after, ...), both sides with the same
options, after one short untimed run of each tree (numba compiles into each tree's cache).
Prints, for every walk kernel (M spot-steps/s or M walk parts/s) and for the tracer walk
(M tracer updates/s), the median of each side and the ratio after / before, with the
1-minute load averages the runs saw.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time


def bench(tree: str, spots: int, repeats: int, realizations: int) -> dict:
    env = dict(os.environ, PYTHONPATH=tree)
    out = subprocess.run([sys.executable, "-m", "mcspot", "bench", "--json", "--repeats",
                          str(repeats), "--spots", str(spots), "--realizations",
                          str(realizations)], env=env, check=True, capture_output=True,
                         text=True, cwd=tree)
    return json.loads(out.stdout)


def check_tree(tree: str) -> None:
    env = dict(os.environ, PYTHONPATH=tree)
    where = subprocess.run([sys.executable, "-c", "import mcspot; print(mcspot.__file__)"],
                           env=env, check=True, capture_output=True, text=True,
                           cwd=tree).stdout.strip()
    if not os.path.realpath(where).startswith(os.path.realpath(tree) + os.sep):
        sys.exit(f"PYTHONPATH={tree} imports mcspot from {where}, not from that tree")


def figures(r: dict) -> dict:
    """{label: (value, unit)} of one bench result."""
    out = {}
    for w in r["walks"]:
        out[f"{w['geometry']}, {w['rule']} rule"] = (w["spot_steps_per_second"]["numba"] / 1e6,
                                                     f"M {w['unit']}/s")
    # one tracer bench (a dict, older trees) or one per geometry that has one (a list)
    benches = r["tracers"] if isinstance(r["tracers"], list) else [dict(r["tracers"],
                                                                        geometry="silo")]
    for b in benches:
        t = b["updates_per_second"]
        out[f"{b['geometry']} tracers (walk with tracers)"] = (t["numba"] / 1e6, "M updates/s")
        if t.get("numba_tracer_part"):
            out[f"{b['geometry']} tracers (tracer share only)"] = (
                t["numba_tracer_part"] / 1e6, "M updates/s")
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("after", help="the source tree to compare (its PYTHONPATH)")
    p.add_argument("--before", required=True, help="the baseline tree (e.g. a git worktree)")
    p.add_argument("--alternations", type=int, default=5)
    p.add_argument("--spots", type=int, default=400_000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--realizations", type=int, default=8)
    p.add_argument("--json", help="also write every run's result here")
    a = p.parse_args(argv)
    trees = {"before": os.path.abspath(a.before), "after": os.path.abspath(a.after)}
    for tree in trees.values():
        check_tree(tree)
        bench(tree, 1000, 1, 2)                     # compile into the tree's numba cache
    runs = {"before": [], "after": []}
    started = time.time()
    for k in range(a.alternations):
        for side, tree in trees.items():
            t = time.perf_counter()
            runs[side].append(bench(tree, a.spots, a.repeats, a.realizations))
            load = runs[side][-1]["load_average_1min"]
            print(f"alternation {k + 1}/{a.alternations} {side}: {time.perf_counter() - t:.0f} s,"
                  f" load {load[0]:.2f} -> {load[1]:.2f}", file=sys.stderr, flush=True)
    per_side = {side: [figures(r) for r in rs] for side, rs in runs.items()}
    labels = list(per_side["before"][0])
    loads = [x for rs in runs.values() for r in rs for x in r["load_average_1min"]]
    print(f"mcspot bench, {a.alternations} alternations of before ({trees['before']}) and "
          f"after ({trees['after']}), --spots {a.spots} --repeats {a.repeats} "
          f"--realizations {a.realizations}; {time.time() - started:.0f} s; "
          f"{runs['before'][0]['machine']}, {runs['before'][0]['cores']} cores")
    print(f"load average (1 min) over the runs: min {min(loads):.2f}, median "
          f"{statistics.median(loads):.2f}, max {max(loads):.2f}")
    print(f"{'measurement':<36}{'unit':>18}{'before':>10}{'after':>10}{'after/before':>14}"
          f"{'worst pair':>12}")
    for label in labels:
        b = [f[label][0] for f in per_side["before"]]
        c = [f[label][0] for f in per_side["after"] if label in f]
        if len(c) != len(b):
            continue
        mb, mc = statistics.median(b), statistics.median(c)
        worst = min(y / x for x, y in zip(b, c))
        print(f"{label:<36}{per_side['before'][0][label][1]:>18}{mb:>10.3f}{mc:>10.3f}"
              f"{mc / mb:>14.3f}{worst:>12.3f}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"trees": trees, "runs": runs}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
