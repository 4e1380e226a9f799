"""The figures of a result file, or of a sweep folder: each geometry draws its own
(``figure``, ``sweep_figure``); this module only finds the geometry."""
from __future__ import annotations

import os

from .. import registry
from ..geometries import make_geometry
from ..io.results import ResultFile, ResultFileError


def figure_path(result_path) -> str:
    """RESULT.png beside RESULT.h5."""
    root, ext = os.path.splitext(os.fspath(result_path))
    return (root if ext in (".h5", ".hdf5") else os.fspath(result_path)) + ".png"


def plot(result: ResultFile, path=None) -> list[str]:
    """Draw the geometry's figures of ``result`` at ``path`` (default: beside the result
    file); returns the paths written, each of which exists."""
    return make_geometry(result.config).figure(result, path or figure_path(result.path))


def plot_sweep(results: list[ResultFile], path) -> str:
    """The summary figure of a sweep's results, where their geometry has one."""
    kinds = {r.config.kind for r in results}
    if len(kinds) != 1:
        raise ResultFileError(f"{os.path.dirname(results[0].path) if results else 'sweep'}: "
                              f"a sweep needs results of one geometry kind, not "
                              f"{', '.join(sorted(kinds)) or 'none'}")
    kind = kinds.pop()
    draw = registry.geometry_class(kind).sweep_figure
    if draw is None:
        with_summary = [k for k in registry.kinds() if registry.geometry_class(k).sweep_figure]
        raise ResultFileError(f"geometry kind {kind!r} has no sweep summary figure (kinds "
                              f"with one: {', '.join(with_summary)})")
    try:
        return draw(results, path)
    except ValueError as exc:
        raise ResultFileError(str(exc)) from None
