"""The layering of the packages (docs/architecture.md), read from the source with ``ast``.

- Data flows one way: ``app -> tracking -> planners -> model``. A package imports only the
  packages below it (``model`` imports none of the others, ``planners`` only ``model``,
  ``tracking`` only ``planners`` and ``model``).
- No import circles between modules: every ``import`` that runs (at the top of a module or
  inside a function; imports under ``if TYPE_CHECKING:`` do not run) is an edge, and the
  graph of the project's modules has no cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("model", "planners", "tracking", "app")
#: what each package may import, of the project's packages
ALLOWED = {
    "model": {"model"},
    "planners": {"planners", "model"},
    "tracking": {"tracking", "planners", "model"},
    "app": {"app", "tracking", "planners", "model"},
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST, module: str, is_package: bool) -> set[str]:
    """The project modules a module imports at run time (absolute names)."""
    out: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            out.add(name)
            out.update(f"{name}.{alias.name}" for alias in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return {name for name in out if name.split(".")[0] in PACKAGES}


def _graph() -> dict[str, set[str]]:
    files = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")]
    modules = {_module_name(p): p for p in files}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        found = _imports(tree, name, path.name == "__init__.py")
        # "from a.b import c" names module a.b.c when it exists, else the object c of a.b
        graph[name] = {m for m in found if m in modules and m != name}
    return graph


GRAPH = _graph()


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_imports_only_the_packages_below_it(package: str) -> None:
    bad = sorted(
        f"{mod} -> {dep}"
        for mod, deps in GRAPH.items()
        if mod.split(".")[0] == package
        for dep in deps
        if dep.split(".")[0] not in ALLOWED[package]
    )
    assert not bad, "imports against the layering: " + ", ".join(bad)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def _without_packages(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The graph without the edges into package ``__init__`` modules from their own
    submodules' parents: importing ``a.b`` runs ``a/__init__.py`` first, and a package
    that re-exports its submodules' names is not a circle of the code."""
    packages = {m for m in graph if (ROOT / m.replace(".", "/") / "__init__.py").exists()}
    return {
        mod: {d for d in deps if not (d in packages and mod.startswith(d + "."))}
        for mod, deps in graph.items()
    }


def test_no_import_circles() -> None:
    cycles = _cycles(_without_packages(GRAPH))
    assert not cycles, "import circles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_the_checks_see_imports() -> None:
    """The graph is read right: known edges are there (a test of the test)."""
    assert "model.params" in GRAPH["planners.problem"]
    assert "planners.problem" in GRAPH["app.schemas.plan"]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
