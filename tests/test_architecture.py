"""The package's shape, read from its source with ``ast``: layers, no import circles, sizes.

Layers, bottom to top: errors / io / _version, cell, kinematics, collision, motion, task (the
game of N arms), learning, society, sim, audit, viz, scale, envs, cli. A module imports only from
its own package or a lower layer (imports inside functions and under ``TYPE_CHECKING`` count
too); neither the society nor the simulation imports learning (a policy reaches them through a
protocol);
nothing imports the package root or a sub-package's ``__init__`` (they only re-export).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent / "lvibra"
LAYERS = ["", "cell", "kinematics", "collision", "motion", "task", "learning", "society", "sim", "audit", "viz", "scale", "envs", "cli"]
"""Layer of each top-level name under lvibra ("" for errors, io and _version)."""
BASE = {"errors", "io", "_version"}
MAX_FILE_LINES = 450
MAX_FUNCTION_LINES = 100


def _module(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


SOURCES = {_module(p): p for p in sorted(ROOT.rglob("*.py"))}
PACKAGES = {_module(p) for p in ROOT.rglob("__init__.py")}


def _imports(path: Path) -> set[str]:
    """Every lvibra module ``path`` imports, resolved to a module in SOURCES."""
    tree = ast.parse(path.read_text())
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # "from lvibra.cell import spec" names a module; "from lvibra.cell import Grid" does not.
            names = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in SOURCES else node.module
                     for a in node.names]
        else:
            continue
        found.update(n for n in names if n == "lvibra" or n.startswith("lvibra."))
    return found


GRAPH = {module: _imports(path) for module, path in SOURCES.items()}


def _layer(module: str) -> int:
    parts = module.split(".")
    if len(parts) == 1:
        return len(LAYERS)  # the package root: above everything
    top = parts[1]
    return 0 if top in BASE else LAYERS.index(top)


def test_every_module_has_a_layer():
    for module in SOURCES:
        parts = module.split(".")
        assert len(parts) == 1 or parts[1] in BASE or parts[1] in LAYERS, module


def test_imports_go_down_the_layers_only():
    upward = []
    for module, targets in GRAPH.items():
        if module == "lvibra":
            continue
        for target in targets:
            if _layer(target) > _layer(module):
                upward.append(f"{module} -> {target}")
    assert not upward, "imports from a higher layer:\n" + "\n".join(sorted(upward))


def test_the_society_does_not_import_learning_or_sim():
    bad = [f"{m} -> {t}" for m, ts in GRAPH.items() if m.startswith("lvibra.society")
           for t in ts if t.startswith(("lvibra.learning", "lvibra.sim"))]
    assert not bad, bad


def test_the_simulation_does_not_import_learning():
    bad = [f"{m} -> {t}" for m, ts in GRAPH.items() if m.startswith("lvibra.sim") for t in ts
           if t.startswith("lvibra.learning")]
    assert not bad, "a policy reaches the simulator through a protocol:\n" + "\n".join(sorted(bad))


def test_the_task_model_is_below_learning_and_sim():
    assert LAYERS.index("task") < min(LAYERS.index("learning"), LAYERS.index("sim"))
    bad = [f"{m} -> {t}" for m, ts in GRAPH.items() if m.startswith("lvibra.task") for t in ts
           if _layer(t) > LAYERS.index("task")]
    assert not bad, bad
    # What the game computes once is built once, in its builder (GameTables.build), not set on
    # a frozen object afterwards.
    setters = [m for m, p in SOURCES.items() if m.startswith("lvibra.task") and "object.__setattr__" in p.read_text()]
    assert not setters, setters


def test_nothing_imports_a_package_init():
    bad = [f"{m} -> {t}" for m, ts in GRAPH.items() for t in ts if t in PACKAGES and m != "lvibra"]
    assert not bad, "import the module that defines a name, not a package:\n" + "\n".join(sorted(bad))


def test_no_import_circle():
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(module: str) -> None:
        state[module] = 1
        path.append(module)
        for target in sorted(GRAPH.get(module, ())):
            if state.get(target) == 1:
                cycle = path[path.index(target):] + [target]
                pytest.fail("import circle: " + " -> ".join(cycle))
            if target not in state:
                visit(target)
        path.pop()
        state[module] = 2

    for module in sorted(GRAPH):
        if module not in state:
            visit(module)


def test_package_root_only_re_exports():
    """The root holds the docstring, its imports, the export table, ``__all__`` and the lazy
    ``__getattr__``/``__dir__``; the TYPE_CHECKING imports name exactly the export table."""
    tree = ast.parse((ROOT / "__init__.py").read_text())
    exports: dict[str, str] = {}
    eager: dict[str, str] = {}
    public: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.If):  # if TYPE_CHECKING: the same names, eagerly
            assert ast.unparse(node.test) == "TYPE_CHECKING", f"lvibra/__init__.py line {node.lineno}"
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom), f"lvibra/__init__.py line {imp.lineno}: only imports"
                eager.update({alias.name: imp.module for alias in imp.names})
            continue
        targets = [t.id for t in node.targets if isinstance(t, ast.Name)] if isinstance(node, ast.Assign) else []
        if targets == ["_EXPORTS"]:
            exports = ast.literal_eval(node.value)
        if targets == ["__all__"]:
            public = set(ast.literal_eval(node.value))
        ok = isinstance(node, ast.ImportFrom | ast.Import) or (
            isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
        ) or targets in (["__all__"], ["_EXPORTS"]) or (
            isinstance(node, ast.FunctionDef) and node.name in ("__getattr__", "__dir__")
        )
        assert ok, f"lvibra/__init__.py line {node.lineno}: only imports, the export table, __all__ and the lazy lookup"
    assert exports and eager == exports and public == {"__version__", *exports}


def test_importing_the_package_loads_nothing_heavy():
    # The CLI imports the root first and must handle signals before the heavy libraries load.
    code = "import sys, lvibra; print(sorted(m for m in sys.modules if m.split('.')[0] in " \
           "('numpy', 'pinocchio', 'fcl', 'ruckig', 'typer')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("module", sorted(SOURCES))
def test_sizes(module):
    path = SOURCES[module]
    lines = path.read_text().count("\n")
    assert lines <= MAX_FILE_LINES, f"{path.relative_to(ROOT.parent)} has {lines} lines (at most {MAX_FILE_LINES})"
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            length = node.end_lineno - node.lineno + 1
            assert length <= MAX_FUNCTION_LINES, (
                f"{path.relative_to(ROOT.parent)}:{node.lineno} {node.name} has {length} lines "
                f"(at most {MAX_FUNCTION_LINES})"
            )


INTERNAL_EXCEPTIONS = {"lvibra.sim.clock": {"TimeLimitReached"}}
"""Exceptions kept beside the code that raises and catches them, never leaving it: the episode's
time limit, raised inside an arm's motion and caught by the episode loop."""


def test_every_public_exception_is_in_errors():
    """A class deriving from an exception (by name: ``...Error``, ``Exception``, or one of
    errors.py's) outside errors.py is private (``_Name``) or one of INTERNAL_EXCEPTIONS."""
    public = {node.name for node in ast.walk(ast.parse(SOURCES["lvibra.errors"].read_text()))
              if isinstance(node, ast.ClassDef)}
    found = []
    for module, path in SOURCES.items():
        if module == "lvibra.errors":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ClassDef) or node.name.startswith("_"):
                continue
            bases = {b.id if isinstance(b, ast.Name) else b.attr if isinstance(b, ast.Attribute) else "" for b in node.bases}
            exception = any(b in public or b.endswith(("Error", "Exception", "Interrupt")) for b in bases)
            if exception and node.name not in INTERNAL_EXCEPTIONS.get(module, set()):
                found.append(f"{module}.{node.name}")
    assert found == [], f"public exceptions outside lvibra/errors.py: {found}"
    assert "TimeLimitReached" not in public  # the one left outside, and it stays there
