"""The package's layering: imports go down the layer list, without cycles.

The graph is read from the source (no import runs): an edge A -> B for every
`import`/`from ... import` of B in A outside `if TYPE_CHECKING:` blocks, inside
functions too. `from package import name` is an edge to the package's `__init__` (it
runs first), and to `package.name` too where that is a module.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "swarm_marl"

LAYERS = (
    # lowest first: a module may import from its own layer and the layers before it
    (
        "swarm_marl.files",
        "swarm_marl.paths",
        "swarm_marl.profiling",
        "swarm_marl.threads",
        "swarm_marl.kernels",
    ),
    ("swarm_marl.config",),
    ("swarm_marl.core",),
    ("swarm_marl.stats",),
    ("swarm_marl.adversaries",),
    ("swarm_marl.sides",),
    ("swarm_marl.engine",),
    ("swarm_marl.views", "swarm_marl.swarm_engagement_v0"),
    ("swarm_marl.evaluation",),
    ("swarm_marl.cluster",),
    ("swarm_marl.train",),
    ("swarm_marl.selfplay",),
    ("swarm_marl.bench",),
    ("swarm_marl.cli",),
)
"""The layers in import order. The package root (`swarm_marl/__init__.py`, the public
names) sits above all of them."""

ALLOWED_BACK_EDGES: dict[tuple[str, str], str] = {}
"""Imports that go up the layer list, each with the reason it is there (at most 3)."""

DEPRECATED = "swarm_marl._deprecated"
"""Old import paths (aliases of the new modules, removed in 0.3): outside the layers,
and nothing in the package may import them."""


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST, module: str, is_package: bool):
    """(imported dotted names, inside a function) of `tree`, TYPE_CHECKING blocks skipped."""

    def visit(node: ast.AST, in_function: bool):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for other in child.orelse:
                    yield from visit(other, in_function)
                continue
            nested = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.Import):
                for alias in child.names:
                    yield alias.name, in_function, child
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = module.split(".")
                    keep = len(base) - child.level + (1 if is_package else 0)
                    prefix = ".".join(base[:keep])
                    target = f"{prefix}.{child.module}" if child.module else prefix
                else:
                    target = child.module or ""
                yield target, in_function, child  # runs the package's __init__ first
                for alias in child.names:
                    yield f"{target}.{alias.name}", in_function, child
            yield from visit(child, nested)

    yield from visit(tree, False)


def _graph():
    modules: dict[str, Path] = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    shims = {name for name, path in modules.items() if "Deprecated path of" in path.read_text()}

    def resolve(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    edges: dict[str, set[str]] = {name: set() for name in modules}
    inner: list[tuple[str, str, int]] = []
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        for target, in_function, node in _imports(tree, name, path.name == "__init__.py"):
            if in_function and (name, node.lineno) not in {(m, n) for m, _, n in inner}:
                inner.append((name, target, node.lineno))
            found = resolve(target) if target.startswith("swarm_marl") else None
            if found and found != name:
                edges[name].add(found)
    return modules, shims, edges, inner


MODULES, SHIMS, EDGES, INNER_IMPORTS = _graph()


def _layer(module: str) -> int:
    for index, layer in enumerate(LAYERS):
        if any(module == prefix or module.startswith(prefix + ".") for prefix in layer):
            return index
    if module == "swarm_marl":
        return len(LAYERS)
    raise AssertionError(f"{module} is in no layer of tests/test_architecture.py")


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def connect(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in sorted(edges[node]):
            if other not in index:
                connect(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                other = stack.pop()
                on_stack.discard(other)
                component.append(other)
                if other == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(edges):
        if node not in index:
            connect(node)
    return found


def _layered_edges():
    for source, targets in EDGES.items():
        if source in SHIMS or source == DEPRECATED:
            continue
        for target in targets:
            if target not in SHIMS and target != DEPRECATED and target != "swarm_marl":
                yield source, target


def test_every_module_has_a_layer():
    for module in MODULES:
        if module not in SHIMS and module != DEPRECATED:
            _layer(module)


def test_no_import_cycles():
    assert _cycles(EDGES) == []


def test_cycle_finder_finds_a_cycle():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(edges) == [["a", "b", "c"]]


def test_imports_go_down_the_layers():
    back = {
        (source, target) for source, target in _layered_edges() if _layer(target) > _layer(source)
    }
    assert back == set(ALLOWED_BACK_EDGES)
    assert len(ALLOWED_BACK_EDGES) <= 3


def test_kernels_are_a_leaf():
    outside = {
        (source, target)
        for source, target in _layered_edges()
        if source.startswith("swarm_marl.kernels") and not target.startswith("swarm_marl.kernels")
    }
    assert outside == set()


def test_nothing_imports_the_deprecated_paths():
    users = {
        (source, target)
        for source, targets in EDGES.items()
        for target in targets
        if target in SHIMS and source not in SHIMS
    }
    assert users == set()


@pytest.mark.parametrize("shim", sorted(SHIMS))
def test_each_deprecated_path_warns_and_aliases(shim):
    text = MODULES[shim].read_text()
    assert "moved(__name__," in text or "DeprecationWarning" in text


def test_imports_inside_functions_say_why():
    """An import inside a function is for an optional or slow dependency: the line (or
    the one above it) says why."""
    silent = []
    for module, target, line in INNER_IMPORTS:
        lines = MODULES[module].read_text().splitlines()
        here, above = lines[line - 1], lines[line - 2] if line > 1 else ""
        if "#" not in here and not above.lstrip().startswith("#"):
            silent.append(f"{module}:{line} imports {target}")
    assert silent == []
