"""``mcspot paper``: every result of the seed paper in one command.

Each item of ``ITEMS`` names a run file in ``runs/`` (or a sweep of one), the settings of its
full and its quick version (quick: the run file's [smoke] settings), the seed's statements it
tests, and how to pull the measured numbers out of its results. ``run_paper`` runs the items
into a folder, one result file each (a sweep: a sweep folder with its index), skipping the
complete ones and resuming the incomplete ones with the engine's resume, draws the figures
and writes ``FOLDER/report.md``: per item the seed's statement, the figures, the numbers
with their standard errors and the Monte Carlo against continuum verdict.

A disagreement is reported, not an error: the run is "done" when every run completed.
"""
from __future__ import annotations

import datetime
import math
import os
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ._version import __version__
from .analysis.compare import format_comparison
from .api import Result, config_of, load
from .config import ConfigError, differences, load_raw
from .io.results import ResultFileError, read_result, remove_quietly

REPORT = "report.md"
# a result file in the folder was made by paper with these settings if it differs from the
# requested ones at most here (what a resumed run may change)
RESUMABLE = {"run": ("realizations", "workers", "target_field", "target_rel_sem"),
             "output": ()}


# ----------------------------------------------------------------------------- numbers

def _pm(value: float, sem: float | None = None, digits: int = 4, fixed: bool = False) -> str:
    """``value ± sem`` with ``digits`` significant figures (``fixed``: decimals)."""
    if value is None or not np.isfinite(value):
        return "not measured"
    if fixed:
        return f"{value:.{digits}f}" + ("" if sem is None else f" ± {sem:.{digits}f}")
    if sem is None:
        return f"{value:.{digits}g}"
    if not np.isfinite(sem):
        return f"{value:.{digits}g} (no s.e.)"
    return f"{value:.{digits}g} ± {sem:.2g}"


@dataclass
class Row:
    quantity: str
    measured: str
    expected: str = ""


def _couette_rows(results: list[Result]) -> list[Row]:
    a = results[0].analysis
    step = a["step"]
    lo, hi = a["decay_length_range"]
    return [Row(f"u_θ decay length ℓ over {lo:g} ≤ r ≤ {hi:g} d (d)",
                _pm(a["decay_length"], a["decay_length_sem"]),
                f"continuum {_pm(a['continuum_decay_length'])}"),
            Row("ℓ / L", _pm(a["decay_length"] / step, a["decay_length_sem"] / step),
                f"continuum {_pm(a['continuum_decay_length'] / step)}; of order L/2")]


def _coaxiality_rows(results: list[Result]) -> list[Row]:
    from .physics.stress import couette_psi
    g = results[0].config.geometry
    phi = results[0].config.material.friction_angle
    r = np.linspace(g.inner_radius, g.outer_radius, 2001)
    minor = couette_psi(r, g.inner_radius, math.radians(phi), g.rotation) + math.pi / 2
    closest = float(np.min(np.minimum(np.abs(minor - math.pi / 4),
                                      np.abs(minor - 3 * math.pi / 4))))
    return [Row("ψ at the inner wall (rad, MCP)", _pm(float(minor[0])),
                f"3π/4 + φ/2 = {3 * math.pi / 4 + math.radians(phi) / 2:.4g}"),
            Row("ψ at the outer wall (rad, MCP)", _pm(float(minor[-1])),
                f"toward π/2 = {math.pi / 2:.4g}"),
            Row("closest approach to π/4 or 3π/4 over the cell (rad)", _pm(closest),
                "co-axiality: close to 0")]


def _linear_rows(results: list[Result]) -> list[Row]:
    a = results[0].analysis
    rng = a["slope_range"]
    where = f" over {rng[0]:g} ≤ z ≤ {rng[-1]:g} d" if rng else ""
    return [Row(f"centre-plane slope of ln ρ{where} (1/d)", _pm(a["slope"], a["slope_sem"], 5),
                f"2/L = {a['slope_expected']:.5g}"),
            Row("slope / (2/L)", _pm(a["slope"] / a["slope_expected"],
                                     a["slope_sem"] / a["slope_expected"], 5), "1"),
            Row("lateral variance of ρ at the top (d²)", _pm(a["lateral_variance"]),
                f"continuum {_pm(a['lateral_variance_continuum'])}, L/(2α) = "
                f"{a['lateral_variance_expected']:g}"),
            Row("density ratio over the filling height, e^{2H/L}",
                f"{a['density_ratio_continuum']:.3g}", "seed: e^20 ≈ 5·10^8 for H = 50, L = 5")]


def _split_bottom_rows(results: list[Result]) -> list[Row]:
    a = results[0].analysis
    rs, step = a["split_radius"], a["step"]
    if "surface_center" not in a:
        return [Row("shear band at the surface", "not measured (no erf fit)")]
    return [Row("H / R_s", f"{a['fill_height'] / rs:.3g}"),
            Row("R_c / R_s at the surface", _pm(a["surface_center"] / rs,
                                                a["surface_center_sem"] / rs, 5, True),
                f"torque min. {a['torque_center'] / rs:.4f}; experiment 1 − (H/R_s)^{{5/2}} "
                f"= {a['empirical_center'] / rs:.4f}"),
            Row("W / L at the surface", _pm(a["surface_width"] / step,
                                            a["surface_width_sem"] / step), "experiment: > 50 d"),
            Row("largest shift of R_c from R_s over the heights (L)", _pm(a["max_center_shift"] / step),
                "seed: centred above the split"),
            Row("largest W over the heights (L)", _pm(a["max_width"] / step),
                "seed: of order L")]


def _sweep_rows(results: list[Result]) -> list[Row]:
    rows = []
    for r in sorted(results, key=lambda r: r.config.geometry.height):
        a = r.analysis
        rs, step = a["split_radius"], a["step"]
        h = a["fill_height"] / rs
        if "surface_center" not in a:
            rows.append(Row(f"H/R_s = {h:.3g}", "not measured (no erf fit)"))
            continue
        torque = a["torque_center"] / rs
        rows.append(Row(f"H/R_s = {h:.3g}: R_c/R_s, W/L",
                        f"{_pm(a['surface_center'] / rs, a['surface_center_sem'] / rs, 5, True)}, "
                        f"{_pm(a['surface_width'] / step, a['surface_width_sem'] / step)}",
                        f"torque min. {'open band gone' if not np.isfinite(torque) else f'{torque:.4f}'}"
                        f"; experiment {a['empirical_center'] / rs:.4f}"))
    return rows


# ----------------------------------------------------------------------------- the items

@dataclass(frozen=True)
class Item:
    name: str                         # result stem (or sweep folder) in FOLDER
    title: str
    run_file: str                     # in runs/
    statements: tuple                 # ((where in the seed, quotation), ...)
    sections: tuple                   # ((subtitle, rows function), ...)
    full: dict = field(default_factory=dict)     # settings over the run file
    quick: dict = field(default_factory=dict)    # settings over the run file and [smoke]
    sweep: tuple | None = None        # (section.key, full values, quick values)


SPLIT = 283.0
ITEMS = (
    Item("couette", "Couette cell: drift field and u_θ(r) (seed Fig. 2), co-axiality (Fig. 6)",
         "couette.toml",
         (("Sec. 2, caption of Fig. 2",
           "“(left) Vector field for the drift direction vector d̂ in one quarter of a "
           "cylindrical Couette cell [...] while the drift has a large inwards radial "
           "component, this will be compensated by an equal and opposite diffusion, resulting "
           "in only azimuthal flow in the steady state. (right) The azimuthal flow velocity as "
           "a function of radius on a logarithmic scale, illustrating the almost purely "
           "exponential fall-off of the velocity”"),
          ("Sec. 5 and caption of Fig. 6",
           "“the angle between the radial axis and the minor principal stress axis is in "
           "reality always close to ¼π or ¾π [...] In the two-dimensional Mohr-Coulomb "
           "theory, however, the principal stress axes point in very different directions "
           "throughout most of the layer, as Fig. 6 illustrates.”")),
         (("Fig. 2: u_θ(r), Monte Carlo against continuum", _couette_rows),
          ("Fig. 6: angle ψ from r̂ to the minor principal stress (Mohr-Coulomb, right panel)",
           _coaxiality_rows)),
         quick={"run.realizations": 4}),
    Item("couette_slipline", "Couette cell with the slip-line walk rule", "couette_slipline.toml",
         (("Sec. 2",
           "“[Kamrin and Bazant] assert that spots perform a biased random walk along the "
           "slip lines, the bias being provided by the net force on a locally fluidized "
           "material region.”"),),
         (("u_θ(r), Monte Carlo against continuum", _couette_rows),),
         # [smoke]'s 50 spots of 20 steps leave bins near r = 39 empty: no decay length
         quick={"run.realizations": 4, "run.spots": 200, "couette.steps": 50}),
    Item("linear_split_bottom", "Linear split-bottom cell: ρ = A e^{2z/L} (seed Eq. 5)",
         "linear_split_bottom.toml",
         (("Sec. 4, Eq. 5",
           "“In the central vertical y-z-plane [...] d̂_z = 1 there. [...] if we therefore "
           "impose u_z = 0 at this center plane, we obtain [...] the exponential height "
           "dependence ρ = A e^{2z/L}” and “d̂_x ≃ −αx with α ≪ 1 (this Ansatz would lead to "
           "Gaussian variation of ρ in the lateral direction)”"),),
         (("centre-plane density and lateral width", _linear_rows),)),
    Item("split_bottom", "Cylindrical split-bottom cell: ω(r) at three heights (seed Fig. 4)",
         "split_bottom.toml",
         (("Sec. 3, caption of Fig. 4",
           "“Plotted are the azimuthal velocities as a function of the rescaled radius for "
           "three different heights. The shear band remains narrow and centered above the "
           "split in the bottom of the cell.”"),
          ("Sec. 3",
           "“the shear band does not move inwards for larger heights and also shows no "
           "widening --- its width remains of order L”")),
         (("shear band (erf fits of ω(r)), H = 0.3 R_s", _split_bottom_rows),)),
    Item("split_bottom_slipline", "Cylindrical split-bottom cell with the slip-line walk rule",
         "split_bottom_slipline.toml",
         (("Sec. 4",
           "“independent of the precise ‘flow rule’ that relates d̂ to the local stresses in "
           "the granular medium, the extension of the spot model [...] is incompatible with "
           "the existence of wide shear zones.”"),),
         (("shear band (erf fits of ω(r)), H = 0.3 R_s", _split_bottom_rows),)),
    Item("split_bottom_sweep",
         "Split-bottom summary: R_c(H) and W(H) against torque minimisation and experiment",
         "split_bottom.toml",
         (("Sec. 3",
           "“The location of the center of the shear band in this system is relatively "
           "accurately determined by a simple torque minimization argument [...] The shear "
           "bands observed in this system can exceed 50 grain diameters” and “we invariably "
           "find relatively narrow shear bands that shoot straight up.” (The experimental "
           "centre law 1 − (H/R_s)^{5/2} is Fenistein and van Hecke's, the seed's ref. "
           "vanhecke03.)"),),
         (("shear band at the surface against the filling height", _sweep_rows),),
         sweep=("geometry.height",
                tuple(round(k * SPLIT / 10, 1) for k in range(1, 7)),     # 0.1 .. 0.6 R_s
                (round(0.1 * SPLIT, 1), round(0.5 * SPLIT, 1)))),
)


# ----------------------------------------------------------------------------- planning

def runs_folder() -> str:
    """The run files: ``runs/`` of the source checkout, else ``./runs``."""
    here = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "runs")
    for folder in (here, os.path.abspath("runs")):
        if os.path.isfile(os.path.join(folder, "couette.toml")):
            return folder
    raise ConfigError(f"mcspot paper needs the run files of the source checkout (runs/); "
                      f"not found in {here} or {os.path.abspath('runs')}")


@dataclass
class Job:
    """One result file to make: its configuration, where, and how far it is."""
    label: str
    cfg: object
    path: str
    done: int = 0                     # realizations in the file already
    values: dict | None = None        # a sweep point's swept values

    @property
    def complete(self) -> bool:
        return self.done >= self.cfg.run.realizations


@dataclass
class Task:
    item: Item
    jobs: list
    folder: str | None = None         # a sweep folder
    index: dict | None = None
    status: str = "pending"           # complete, incomplete, failed
    seconds: float = 0.0
    figures: list = field(default_factory=list)
    note: str = ""


def _settings(item: Item, quick: bool, workers: int | None) -> dict:
    s = dict(item.quick if quick else item.full)
    if workers is not None:
        s["run.workers"] = workers
    return s


def _existing(job: Job) -> None:
    """How far ``job.path`` is, refusing a file made with other settings."""
    if not os.path.exists(job.path):
        return
    saved = read_result(job.path)
    changed = differences(saved.config, job.cfg, RESUMABLE)
    if changed:
        raise ConfigError(f"{job.path}: made with other settings than this paper run "
                          f"({', '.join(changed[:4])}{', ...' if len(changed) > 4 else ''}; "
                          f"a --quick run and a full one need different folders): choose "
                          f"another -o FOLDER or remove it")
    job.done = int(saved.attrs["realizations"])


def plan(folder: str, quick: bool = False, workers: int | None = None) -> list[Task]:
    """The tasks of a paper run into ``folder``, with how far each result already is; bad
    input (a folder that is a file, results made with other settings) raises here, before
    any work."""
    from .engine.sweep import expand, is_sweep_folder, read_index
    if workers is not None and workers < 0:
        raise ConfigError(f"--workers {workers}: must be 0 (one per core) or more")
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise ResultFileError(f"{folder}: exists and is not a folder")
    runs = runs_folder()
    tasks = []
    for item in ITEMS:
        run_file = os.path.join(runs, item.run_file)
        settings = _settings(item, quick, workers)
        if item.sweep is None:
            job = Job(item.name, config_of(run_file, settings, quick),
                      os.path.join(folder, f"{item.name}.h5"))
            _existing(job)
            tasks.append(Task(item, [job]))
            continue
        key, full, short = item.sweep
        values = short if quick else full
        assignments = [f"{k}={_toml(v)}" for k, v in settings.items()]
        points = expand(load_raw(run_file, assignments, quick),
                        [f"{key}={','.join(str(v) for v in values)}"])
        sweep_folder = os.path.join(folder, item.name)
        index = None
        if is_sweep_folder(sweep_folder):
            index = read_index(sweep_folder)
            stored = [e["values"] for e in index["points"]]
            if stored != [v for v, _ in points]:
                raise ConfigError(f"{sweep_folder}: a sweep over other points "
                                  f"({_values(stored)}, this paper run: "
                                  f"{_values([v for v, _ in points])}; a --quick run and a "
                                  f"full one need different folders): choose another "
                                  f"-o FOLDER or remove it")
        elif os.path.exists(sweep_folder) and os.listdir(sweep_folder):
            raise ResultFileError(f"{sweep_folder}: a folder with files but no sweep index; "
                                  f"choose another -o FOLDER or remove it")
        jobs = []
        for i, (vals, cfg) in enumerate(points):
            from .engine.sweep import point_file
            label = f"{item.name} point {i} ({_values([vals])})"
            job = Job(label, cfg, os.path.join(sweep_folder, point_file(i)), values=vals)
            _existing(job)
            jobs.append(job)
        tasks.append(Task(item, jobs, sweep_folder, index))
    return tasks


def _toml(value) -> str:
    import json
    return json.dumps(value)


def _values(values: list[dict]) -> str:
    return "; ".join(", ".join(f"{k}={v}" for k, v in vals.items()) for vals in values)


# ----------------------------------------------------------------------------- running

def _sweep_index(task: Task) -> dict:
    from .engine.sweep import new_index, write_index
    if task.index is None:
        os.makedirs(task.folder, exist_ok=True)
        task.index = new_index([(j.values, j.cfg) for j in task.jobs])
        write_index(task.folder, task.index)
    return task.index


def _record(task: Task, i: int, job: Job, status: str) -> None:
    from .engine.sweep import write_index
    if task.folder is None:
        return
    entry = task.index["points"][i]
    entry["status"] = status
    if os.path.exists(job.path):
        entry["realizations"] = int(read_result(job.path).attrs["realizations"])
    write_index(task.folder, task.index)


def _draw(task: Task, folder: str) -> None:
    """The item's figures (drawn again only when missing or older than the results)."""
    from .analysis.figures import plot_sweep
    if task.folder is None:
        job = task.jobs[0]
        target = os.path.join(folder, f"{task.item.name}.png")
        if _stale(target, [job.path]):
            task.figures = load(job.path).plot(target)
        else:
            task.figures = [target]
        return
    target = os.path.join(folder, f"{task.item.name}.png")
    paths = [j.path for j in task.jobs]
    if _stale(target, paths):
        plot_sweep([read_result(p) for p in paths], target)
    task.figures = [target]


def _stale(figure: str, sources: list[str]) -> bool:
    if not os.path.exists(figure):
        return True
    return os.path.getmtime(figure) < max(os.path.getmtime(s) for s in sources)


def _describe(job: Job) -> str:
    c = job.cfg
    return f"{c.run.realizations} realizations x {c.run.spots} spots"


def run_paper(folder: str = "paper", quick: bool = False, workers: int | None = None,
              executor=None, log: Callable[[str], None] = print,
              progress: Callable | None = None) -> tuple[str, list[Task]]:
    """Run every item into ``folder`` and write the report; returns (state, tasks): state
    "complete" (every run completed; verdicts in the report), "failed" (a realization
    failed; the other items ran) or "interrupted" (the finished realizations are written
    and a second call continues; no report). ``progress(total, done)`` makes the per-run
    progress callback (with ``close()``). Bad input raises ``ConfigError`` or
    ``ResultFileError`` before any work."""
    from .engine.ensemble import RunFailed, RunInterrupted
    from .engine.executors import make_executor, resolve_workers
    from .engine.runner import run

    start = time.monotonic()
    tasks = plan(folder, quick, workers)
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        raise ResultFileError(f"{folder}: cannot make the folder: {exc.strerror or exc}") from None
    own = executor is None
    if own:
        count = resolve_workers(tasks[0].jobs[0].cfg.run.workers)
        executor = make_executor("processes", max(1, count))
    state = "complete"
    try:
        for n, task in enumerate(tasks, 1):
            head = f"[{n}/{len(tasks)}] {task.item.name}"
            if task.folder is not None:
                _sweep_index(task)
            todo = [j for j in task.jobs if not j.complete]
            if not todo:
                task.status = "complete"
                log(f"{head}: complete ({', '.join(str(j.done) for j in task.jobs)} "
                    f"realizations), skipped")
                _draw(task, folder)
                continue
            what = (f"{len(task.jobs)} points, {_describe(task.jobs[0])} each"
                    if task.folder else _describe(task.jobs[0]))
            resuming = [j for j in todo if j.done]
            if resuming and task.folder is None:
                what += (f" (resuming at {resuming[0].done} of "
                         f"{resuming[0].cfg.run.realizations} realizations)")
            elif resuming:
                what += f" (resuming {len(resuming)} points)"
            log(f"{head}: {task.item.title}: {what} ...")
            t0 = time.monotonic()
            task.status = "complete"
            for i, job in enumerate(task.jobs):
                if job.complete:
                    continue
                if task.folder is not None:
                    log(f"  {job.label}: " + (f"resuming at {job.done} realizations"
                                               if job.done else _describe(job)))
                bar = progress(job.cfg.run.realizations, job.done) if progress else None
                try:
                    run(job.cfg, job.path, executor, bar, resume=os.path.exists(job.path))
                    job.done = job.cfg.run.realizations
                    _record(task, i, job, "complete")
                except RunFailed as stop:
                    task.status, task.note = "failed", str(stop.failure)
                    _record(task, i, job, "failed")
                    log(f"{head}: FAILED: {stop.failure}")
                    break
                except RunInterrupted:
                    task.status = "incomplete"
                    _record(task, i, job, "incomplete")
                    raise
                finally:
                    if bar is not None:
                        bar.close()
            task.seconds = time.monotonic() - t0
            if task.status == "complete":
                _draw(task, folder)
                log(f"{head}: done in {task.seconds:.1f} s")
            else:
                state = "failed"
    except (RunInterrupted, KeyboardInterrupt):
        log("interrupted: the finished realizations are written; mcspot paper "
            f"{'--quick ' if quick else ''}-o {folder} continues where it stopped")
        return "interrupted", tasks
    finally:
        if own:
            executor.close()
    path = write_report(folder, tasks, quick, time.monotonic() - start)
    log(f"wrote {path}")
    return state, tasks


# ----------------------------------------------------------------------------- the report

class Measured:
    """A result with its comparison (computed once: a split-bottom comparison solves for
    the ring boundary again) and the analysis that came with it."""

    def __init__(self, result: Result):
        self.result, self.comparison = result, result.compare()
        self.config, self.realizations = result.config, result.realizations
        self.analysis = self.comparison.analysis


def _verdict(result: Measured) -> tuple[bool, str]:
    c = result.comparison
    if not getattr(c, "enough", True):
        return False, (f"NOT COMPARED: too few realizations or visited bins "
                       f"({result.realizations} realizations; {c.region}); run longer")
    # the verdict line of mcspot compare: it names the run's fitted nuisance
    line = format_comparison(c).splitlines()[-1].removeprefix("verdict: ")
    return c.agree, f"{line}; {len(c.fields)} fields, {result.realizations} realizations"


def _field_table(result: Measured) -> list[str]:
    c = result.comparison
    lines = ["| field | χ² | dof | p | max\\|z\\| | p(max\\|z\\|) | verdict |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for f in c.fields:
        lines.append(f"| {f.name} | {f.chi2:.1f} | {f.dof:.1f} | {f.p_value:.3g} | "
                     f"{f.max_abs_z:.2f} | {f.max_abs_z_p_value:.3g} | "
                     f"{'agrees' if f.agree else 'DISAGREES'} |")
    return lines


def _table(rows: list[Row]) -> list[str]:
    lines = ["| quantity | measured (± 1 s.e.) | expected |", "| --- | --- | --- |"]
    lines += [f"| {r.quantity} | {r.measured} | {r.expected} |" for r in rows]
    return lines


def report_text(folder: str, tasks: list[Task], quick: bool, seconds: float) -> str:
    now = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    compute = 0.0
    results = {}
    for task in tasks:
        loaded = [load(j.path) for j in task.jobs if os.path.exists(j.path)]
        compute += sum(float(r.file.run.get("wall_seconds", 0.0)) for r in loaded)
        results[task.item.name] = ([Measured(r) for r in loaded]
                                   if task.status == "complete" else loaded)
    kind = ("QUICK (--quick: the run files' [smoke] settings, too few realizations for "
            "precise numbers)" if quick else "full")
    out = ["# The seed paper, reproduced by mcspot", "",
           f"mcspot {__version__}, {now}; {kind} paper run; this invocation took {seconds:.1f} s of wall time, the runs "
           f"themselves {compute:.1f} s (from their files, all invocations).", "",
           "Seed: Bazant's spot model applied to the split-bottom geometry "
           "(../shared/seed, its figures and equations quoted below). Every verdict compares "
           "the Monte Carlo means with the continuum (Fokker-Planck) solution of the same "
           "set-up bin by bin (`mcspot compare`); a disagreement is reported here and does "
           "not change the exit status of `mcspot paper`.", "",
           "| item | run file | settings | status |", "| --- | --- | --- | --- |"]
    for task in tasks:
        job = task.jobs[0]
        settings = _describe(job)
        if task.folder is not None:
            key = task.item.sweep[0]
            settings += f", {key} = {', '.join(str(j.values[key]) for j in task.jobs)}"
        out.append(f"| {task.item.name} | runs/{task.item.run_file}"
                   f"{' + [smoke]' if quick else ''}{' (sweep)' if task.folder else ''} | "
                   f"{settings} | {task.status} |")
    for task in tasks:
        item = task.item
        res = results[item.name]
        out += ["", f"## {item.title}", ""]
        for where, quote in item.statements:
            out += [f"> Seed, {where}: {quote}", ">"]
        out[-1] = ""
        for fig in task.figures:
            rel = os.path.relpath(fig, folder)
            out += [f"![{item.name}]({rel})", ""]
        if task.status != "complete" or len(res) != len(task.jobs):
            out += [f"Not complete ({task.status}{': ' + task.note if task.note else ''}); "
                    f"no numbers.", ""]
            continue
        for subtitle, rows in item.sections:
            out += [f"**{subtitle}**", ""] + _table(rows(res)) + [""]
        if task.folder is None:
            agree, line = _verdict(res[0])
            if getattr(res[0].comparison, "enough", True):
                out += _field_table(res[0]) + [""]
            out += [f"Verdict: {line}.", ""]
        else:
            verdicts = [(r, *_verdict(r)) for r in res]
            for r, agree, line in verdicts:
                out.append(f"- H = {r.config.geometry.height:g} d: {line}")
            n = sum(agree for _, agree, _ in verdicts)
            compared = sum(getattr(r.comparison, "enough", True) for r in res)
            alpha = res[0].config.compare.significance
            if compared < len(res):
                out += ["", f"Verdict: NOT COMPARED at {len(res) - compared} of {len(res)} "
                            f"filling heights (too few visits); Monte Carlo and continuum "
                            f"agree at significance {alpha:g} at {n} of {compared} compared.",
                        ""]
            else:
                out += ["", f"Verdict: Monte Carlo and continuum "
                            f"{'AGREE' if n == len(res) else 'DISAGREE'} at significance "
                            f"{alpha:g} at {n} of {len(res)} filling heights.", ""]
    return "\n".join(out).rstrip() + "\n"


def write_report(folder: str, tasks: list[Task], quick: bool, seconds: float) -> str:
    """Write ``FOLDER/report.md`` atomically (temporary name, then rename); its path."""
    path = os.path.join(folder, REPORT)
    text = report_text(folder, tasks, quick, seconds)
    tmp = f"{path}.tmp-{os.getpid()}"
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except OSError as exc:
        remove_quietly(tmp)
        raise ResultFileError(f"{path}: cannot write: {exc.strerror or exc}") from None
    return path
