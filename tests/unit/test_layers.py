"""The package's layers: imports point down (or sideways within a layer), never up, and
no two modules import each other, directly or round a loop. Every import statement
counts, at module level or inside a function."""
from __future__ import annotations

import ast
import os

import pytest

PACKAGE = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), "mcspot")

# top to bottom; a module is in the first layer whose prefix it matches
LAYERS = [
    ("interface", ("mcspot", "mcspot.__main__", "mcspot.api", "mcspot.cli", "mcspot.bench",
                   "mcspot.paper", "mcspot._renamed")),
    ("engine, io, analysis", ("mcspot.engine", "mcspot.io", "mcspot.analysis")),
    ("geometries", ("mcspot.geometries",)),
    ("physics", ("mcspot.physics", "mcspot.plotting")),
    ("kernels", ("mcspot.kernels",)),
    ("config", ("mcspot.config", "mcspot.registry", "mcspot._version")),
]


def layer_of(module: str) -> int:
    best = None
    for depth, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if module == prefix or (prefix != "mcspot" and module.startswith(prefix + ".")):
                best = depth if best is None else best
    if best is None:
        raise AssertionError(f"{module}: in no layer; add it to LAYERS")
    return best


def modules(root: str = PACKAGE) -> dict[str, str]:
    """Module name -> file, for every .py file of the package."""
    out = {}
    for folder, _, files in os.walk(root):
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                parts = os.path.relpath(path, os.path.dirname(root))[:-3].split(os.sep)
                if parts[-1] == "__init__":
                    parts = parts[:-1]
                out[".".join(parts)] = path
    return out


def imports(module: str, path: str, known: set[str]) -> set[str]:
    """The package modules that ``module`` imports anywhere in its file."""
    is_package = path.endswith("__init__.py")
    base = module.split(".") if is_package else module.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(open(path, encoding="utf-8").read())):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = base[:len(base) - node.level + 1]
                source = ".".join(anchor + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            names = [f"{source}.{alias.name}" if f"{source}.{alias.name}" in known else source
                     for alias in node.names]
        else:
            continue
        found |= {name for name in names if name in known}
    return found


def graph(root: str = PACKAGE) -> dict[str, set[str]]:
    files = modules(root)
    known = set(files)
    return {m: imports(m, p, known) - {m} for m, p in files.items()}


def upward_imports(g: dict[str, set[str]]) -> list[str]:
    return sorted(f"{a} ({LAYERS[layer_of(a)][0]}) imports {b} ({LAYERS[layer_of(b)][0]})"
                  for a, targets in g.items() for b in targets if layer_of(b) < layer_of(a))


def cycle(g: dict[str, set[str]]) -> list[str]:
    """One import cycle as a list of modules, or []."""
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for n in sorted(g.get(m, ())):
            if state.get(n) == "open":
                return stack[stack.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = "done"
        return []

    for m in sorted(g):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return []


def test_every_module_has_a_layer():
    for module in modules():
        layer_of(module)


def test_no_import_points_up():
    assert upward_imports(graph()) == []


def test_no_import_cycle():
    assert cycle(graph()) == []


def test_config_and_kernels_import_nothing_above_them():
    g = graph()
    for module, targets in g.items():
        if module.startswith(("mcspot.kernels", "mcspot.config", "mcspot.registry")):
            assert all(layer_of(t) >= layer_of(module) for t in targets), (module, targets)


def test_the_checks_catch_an_upward_import_and_a_cycle(tmp_path):
    """Power: a package with a kernel importing the engine, and two modules importing each
    other inside functions, fails both checks."""
    root = tmp_path / "mcspot"
    for folder in ("", "kernels", "engine", "geometries"):
        (root / folder).mkdir(exist_ok=True)
        (root / folder / "__init__.py").write_text("")
    (root / "kernels" / "walk.py").write_text("from ..engine import runner\n")
    (root / "engine" / "runner.py").write_text("def f():\n    from . import sweep\n")
    (root / "engine" / "sweep.py").write_text("def g():\n    from .runner import f\n")
    g = graph(str(root))
    assert upward_imports(g) == ["mcspot.kernels.walk (kernels) imports mcspot.engine.runner "
                                 "(engine, io, analysis)"]
    assert set(cycle(g)) == {"mcspot.engine.runner", "mcspot.engine.sweep"}


@pytest.mark.parametrize("module", ["mcspot.config", "mcspot.cli"])
def test_relative_imports_resolve(module):
    assert graph()[module], f"{module} imports nothing of the package? the parser is wrong"
