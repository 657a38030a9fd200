"""The package's layering: every import, including those inside functions, points down.

The folders are ranked (``LAYERS``); a module may import its own folder and the folders
below it, never one above. Within a folder the imports may not form a cycle. The rollout
types shared by several layers import nothing of the project, and no module is longer
than ``MAX_LINES``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "planner"

LAYERS = (
    ("core",),
    ("spec",),
    ("model",),
    ("scene",),
    ("reference",),
    ("control",),
    ("sim",),
    ("evaluation",),
    ("baselines",),
    ("search",),
    ("output",),
    ("build", "build_sequence", "run", "suite", "api"),
    ("cli", "__main__"),
)
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}
# Shared below every layer; they import only the exceptions and each other.
LEAVES = ("planner.sim.types", "planner.spec.defaults", "planner.spec.options", "planner.spec.laws")
MAX_LINES = 600


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports_of(path: Path, known: set[str]) -> set[str]:
    """Project modules imported anywhere in the file (TYPE_CHECKING blocks excepted)."""
    tree = ast.parse(path.read_text())
    typing_only: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            typing_only.update(id(n) for n in ast.walk(node) if n is not node)
            typing_only.update(id(n) for n in node.orelse)
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            while name and name not in known:
                name = name.rpartition(".")[0]
            if name.startswith("planner."):
                found.add(name)
    return found


def folder(module: str) -> str:
    return module.split(".")[1] if module.count(".") else ""


GRAPH = {m: imports_of(p, set(modules())) - {m} for m, p in modules().items()}


def test_no_relative_imports():
    relative = [
        f"{module_name(p)}:{n.lineno}"
        for p in PACKAGE.rglob("*.py")
        for n in ast.walk(ast.parse(p.read_text()))
        if isinstance(n, ast.ImportFrom) and n.level
    ]
    assert not relative


def test_every_folder_has_a_rank():
    assert {folder(m) for m in GRAPH if folder(m)} <= set(RANK)


@pytest.mark.parametrize("module", sorted(m for m in GRAPH if folder(m)))
def test_imports_point_down(module):
    upward = [
        dep for dep in GRAPH[module]
        if folder(dep) and RANK[folder(dep)] > RANK[folder(module)]
    ]
    assert not upward, f"{module} imports from above its layer: {upward}"


def test_no_import_cycle():
    # Tarjan's strongly connected components over the whole package.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in GRAPH.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not cycles


@pytest.mark.parametrize("module", LEAVES)
def test_shared_types_import_only_the_exceptions(module):
    assert GRAPH[module] <= {"planner.core.exceptions", *LEAVES}  # which import nothing else


def test_modules_are_short():
    lengths = {m: len(p.read_text().splitlines()) for m, p in modules().items()}
    long = {m: n for m, n in lengths.items() if n > MAX_LINES}
    assert not long


def test_the_checker_sees_function_level_imports(tmp_path):
    source = tmp_path / "m.py"
    source.write_text("def f():\n    from planner.cli.plan import main\n")
    assert imports_of(source, set(modules())) == {"planner.cli.plan"}
