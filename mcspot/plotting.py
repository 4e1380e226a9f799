"""Plot helpers that know axes and arrays, not geometries: each geometry draws its own
figure (``figure(result, path)``) with these. Matplotlib runs without a display (Agg)."""
from __future__ import annotations

import importlib
import os

import matplotlib
import numpy as np

matplotlib.use("Agg")


class _Deferred:
    """A module attribute imported on first use: pyplot takes a fifth of a second to
    import, and most commands (a run without a figure, info, compare) never draw."""

    def __init__(self, module: str, name: str | None = None):
        self._module, self._name = module, name

    def _target(self):
        target = importlib.import_module(self._module)
        return getattr(target, self._name) if self._name else target

    def __getattr__(self, attribute):
        return getattr(self._target(), attribute)

    def __call__(self, *args, **kwargs):
        return self._target()(*args, **kwargs)


plt = _Deferred("matplotlib.pyplot")                 # the geometries draw with it
LogNorm = _Deferred("matplotlib.colors", "LogNorm")


def save(fig, path) -> str:
    """Write ``fig`` to ``path`` as PNG, close it, and return the path (it exists then)."""
    path = os.fspath(path)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    if not os.path.isfile(path):
        raise OSError(f"{path}: the figure was not written")
    return path


def profile_rows(nz: int, count: int = 4) -> list[int]:
    """Rows spread over the lower three quarters of the cell, first one off the bottom."""
    return sorted({int(round(k)) for k in np.linspace(nz * 0.1, nz * 0.75, count)})


def sample_rows(n_samples: int, count: int = 4) -> list[int]:
    return sorted({int(round(k)) for k in np.linspace(0, n_samples - 1, count)})


def beside(path, suffix: str) -> str:
    """The path of a further figure beside ``path``: ``stem-SUFFIX.png``."""
    stem, ext = os.path.splitext(os.fspath(path))
    return f"{stem}-{suffix}{ext or '.png'}"
