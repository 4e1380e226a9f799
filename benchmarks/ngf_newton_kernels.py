"""The NGF split-bottom Newton iteration (``physics.fluidity.solve_split_bottom``) under
OpenBLAS's CPU kernels: the coarse sweep of tests/unit/test_fluidity.py (H/R_s = 0.1 ... 0.6
on 4 d cells graded to 1 d at the split, at most 60 iterations), each kernel set forced with
``OPENBLAS_CORETYPE`` in a fresh process; whether each height converged and in how many
iterations. The kernels round differently, so a solve that cycles near yield takes a
different path under each. With ``--before REV`` the same on the code of git revision REV
(a temporary worktree).

    python benchmarks/ngf_newton_kernels.py --before 0d95354 > benchmarks/results/ngf_newton_kernels.txt

SkylakeX needs a CPU with AVX-512; Haswell and Zen run on any x86-64 CPU with AVX2.
"""
import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CORES = ("Haswell", "SkylakeX", "Zen")
SWEEP = """
import warnings
from mcspot.physics import fluidity as F
warnings.simplefilter("ignore", F.NotConvergedWarning)
for ratio in (0.1, 0.2, 0.3, 0.4, 0.5, 0.6):
    sol = F.solve_split_bottom(F.SplitBottomCell(height=ratio * 283.0), spacing=4.0,
                               split_spacing=1.0, max_iterations=60)
    print(f"{ratio}: {sol.iterations}{'' if sol.converged else ' NOT converged'}")
"""


def sweep(tree: Path, core: str) -> list[str]:
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_CORETYPE=core)
    out = subprocess.run([sys.executable, "-c", SWEEP], cwd=tree, env=env,
                         capture_output=True, text=True, check=True)
    return out.stdout.splitlines()


def git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], check=True, capture_output=True,
                          text=True).stdout.strip()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--before", metavar="REV", help="also run git revision REV")
    args = p.parse_args()
    print(f"# python benchmarks/ngf_newton_kernels.py {' '.join(sys.argv[1:])}")
    trees = [(f"this tree ({git('rev-parse', '--short', 'HEAD')})", ROOT)]
    with tempfile.TemporaryDirectory() as tmp:
        if args.before:
            before = Path(tmp) / "before"
            git("worktree", "add", "--detach", str(before), args.before)
            trees.insert(0, (f"before ({git('rev-parse', '--short', args.before)})", before))
        try:
            for name, tree in trees:
                for core in CORES:
                    print(f"{name:22s} {core:9s} iterations at H/R_s = "
                          + "; ".join(sweep(tree, core)), flush=True)
        finally:
            if args.before:
                git("worktree", "remove", "--force", str(before))


if __name__ == "__main__":
    main()
