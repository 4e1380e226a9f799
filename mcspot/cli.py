"""The ``mcspot`` command: a thin layer over the Python API.

Exit status: 0 success; 1 ``compare`` found disagreement; 2 bad input (run file, option,
result file); 130 interrupted (finished realizations are written, marked incomplete).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys

import numpy as np

from . import __version__
from .config import ConfigError, load
from .io import ResultFileError, read_result

EXIT_DISAGREE = 1
EXIT_INPUT = 2
EXIT_INTERRUPTED = 130


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mcspot", description="Monte Carlo simulation of the spot "
                                "model of dense granular flow.")
    p.add_argument("--version", action="version", version=f"mcspot {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a configuration and write an HDF5 result and a figure")
    r.add_argument("run_file", nargs="?", help="TOML run file (default: the built-in 2D silo, "
                   "the same as runs/silo.toml)")
    r.add_argument("-o", "--output", help="result file (default: [output] path, else "
                   "RUNFILE-stem.h5, silo.h5 for the built-in run)")
    r.add_argument("--seed", type=int, help="master seed (overrides [run] seed)")
    r.add_argument("--realizations", type=int, help="number of realizations ([run] realizations)")
    r.add_argument("--workers", type=int, help="worker processes (0: one per core; "
                   "results do not depend on it)")
    r.add_argument("--set", dest="assignments", action="append", default=[],
                   metavar="SECTION.KEY=VALUE", help="override one setting (repeatable)")
    r.add_argument("--no-figure", action="store_true", help="do not write the PNG figure")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")

    c = sub.add_parser("compare", help="Monte Carlo against continuum; exit 1 on disagreement")
    c.add_argument("result")
    c.add_argument("--significance", type=float, help="override [compare] significance")
    c.add_argument("--json", action="store_true", help="machine-readable output")

    pl = sub.add_parser("plot", help="draw the figure of a result file")
    pl.add_argument("result")
    pl.add_argument("-o", "--output", help="PNG file (default: RESULT with .png)")

    i = sub.add_parser("info", help="describe a result file")
    i.add_argument("result")
    i.add_argument("--json", action="store_true", help="machine-readable output")
    return p


def _figure_path(result_path: str) -> str:
    root, ext = os.path.splitext(result_path)
    return (root if ext in (".h5", ".hdf5") else result_path) + ".png"


class _Progress:
    def __init__(self, total: int, quiet: bool):
        self.bar = None
        if not quiet:
            from tqdm import tqdm
            self.bar = tqdm(total=total, unit="realization", file=sys.stderr,
                            dynamic_ncols=True, mininterval=0.5)

    def __call__(self, result):
        if self.bar is not None:
            rate = result.steps / max(result.wall_seconds, 1e-9)
            self.bar.set_postfix_str(f"{rate / 1e6:.1f}M spot-steps/s", refresh=False)
            self.bar.update(1)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _sigterm_as_interrupt(signum, frame):
    raise KeyboardInterrupt


def cmd_run(args) -> int:
    from .compare import compare, format_comparison
    from .ensemble import RunInterrupted, resolve_workers
    from .plot import plot
    from .run import default_output_path, run

    assignments = list(args.assignments)
    if args.seed is not None:
        assignments.append(f"run.seed={args.seed}")
    if args.realizations is not None:
        assignments.append(f"run.realizations={args.realizations}")
    if args.workers is not None:
        assignments.append(f"run.workers={args.workers}")
    cfg = load(args.run_file, assignments)
    out = args.output or default_output_path(cfg, args.run_file)
    workers = min(resolve_workers(cfg.run.workers), cfg.run.realizations)
    from .geometry import make_geometry
    print(f"mcspot {__version__}: {make_geometry(cfg).describe()}; "
          f"{cfg.run.realizations} realizations x {cfg.run.spots} spots, seed {cfg.run.seed}, "
          f"{workers} worker{'s' if workers > 1 else ''}")
    progress = _Progress(cfg.run.realizations, args.quiet)
    previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    try:
        result = run(cfg, out, progress=progress)
    except RunInterrupted as stop:
        progress.close()
        done = stop.result.realizations
        if done:
            print(f"interrupted: {done} of {cfg.run.realizations} realizations finished and "
                  f"written to {out} (marked incomplete)", file=sys.stderr)
        else:
            print("interrupted before any realization finished; nothing written", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
    progress.close()
    counters = result.counters
    parts = counters.get("walk_parts", result.steps)
    print(f"{counters['spots']} spots, {result.steps} spot-steps"
          + (f" ({parts} walk parts)" if parts != result.steps else "")
          + f" in {result.wall_seconds:.1f} s ({parts / result.wall_seconds / 1e6:.1f}M "
          + ("parts" if parts != result.steps else "spot-steps") + "/s)")
    if counters.get("spots_stuck"):
        print(f"warning: {counters['spots_stuck']} spots still inside after [walk] max_steps = "
              f"{cfg.walk.max_steps} steps were stopped", file=sys.stderr)
    print(f"wrote {out}")
    saved = read_result(out)
    if cfg.output.figure and not args.no_figure:
        figure = _figure_path(out)
        plot(saved, figure)
        print(f"wrote {figure}")
    print(format_comparison(compare(saved)))
    return 0


def cmd_compare(args) -> int:
    from .compare import compare, format_comparison
    if args.significance is not None and not 0 < args.significance < 1:
        raise ConfigError(f"--significance {args.significance}: must be a probability in (0, 1)")
    c = compare(read_result(args.result), args.significance)
    print(json.dumps(c.to_dict(), indent=2) if args.json else format_comparison(c))
    return 0 if c.agree else EXIT_DISAGREE


def cmd_plot(args) -> int:
    from .plot import plot
    result = read_result(args.result)
    out = args.output or _figure_path(args.result)
    plot(result, out)
    print(f"wrote {out}")
    return 0


def _info(result) -> dict:
    from .geometry import make_geometry
    a = result.attrs
    fields = {}
    for name, f in result.fields.items():
        fields[name] = {"units": f.units, "description": f.description,
                        "min": float(np.min(f.mean)), "max": float(np.max(f.mean)),
                        "median_sem": float(np.median(f.sem))}
    return {"file": result.path, "mcspot_version": str(a["mcspot_version"]),
            "schema_version": int(a["schema_version"]), "created": str(a["created"]),
            "complete": bool(a["complete"]), "seed": int(a["seed"]),
            "realizations": int(a["realizations"]),
            "realizations_requested": int(a["realizations_requested"]),
            "grid": {"axes": list(result.grid.axes), "shape": list(result.grid.shape),
                     result.grid.axes[0]: [result.grid.x_lo, result.grid.x_hi],
                     result.grid.axes[1]: [result.grid.z_lo, result.grid.z_hi]},
            "run": {k: (v.item() if hasattr(v, "item") else v) for k, v in result.run.items()
                    if np.ndim(v) == 0},
            "config": result.config.to_dict(), "fields": fields,
            "continuum": sorted(result.continuum),
            "analysis": make_geometry(result.config).analysis(result.fields, result.continuum)}


def cmd_info(args) -> int:
    info = _info(read_result(args.result))
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    cfg = info["config"]
    print(f"{info['file']}: mcspot {info['mcspot_version']} result (schema {info['schema_version']}), "
          f"created {info['created']}")
    print(f"  {cfg['geometry']['kind']}, L = {cfg['spot']['step']:g} d, rule {cfg['walk']['rule']}; "
          f"seed {info['seed']}; {info['realizations']} of {info['realizations_requested']} "
          f"realizations{'' if info['complete'] else ' (INCOMPLETE run)'}")
    gr = info["grid"]
    a, b = gr["axes"]
    print(f"  grid {gr['shape'][0]} x {gr['shape'][1]} bins over {a} in [{gr[a][0]:g}, "
          f"{gr[a][1]:g}], {b} in [{gr[b][0]:g}, {gr[b][1]:g}]")
    run = info["run"]
    tallies = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in run.items()
                        if k not in ("compute_seconds", "wall_seconds"))
    print(f"  {tallies}; {run.get('wall_seconds', float('nan')):.1f} s")
    for name, f in info["fields"].items():
        print(f"  {name:<13} [{f['units']}] range {f['min']:.4g} .. {f['max']:.4g}, "
              f"median s.e. {f['median_sem']:.3g}")
    print(f"  continuum: {', '.join(info['continuum'])}")
    for key, value in info["analysis"].items():
        print(f"  {key}: {value}")
    return 0


COMMANDS = {"run": cmd_run, "compare": cmd_compare, "plot": cmd_plot, "info": cmd_info}


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except (ConfigError, ResultFileError) as exc:
        print(f"mcspot: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("mcspot: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
