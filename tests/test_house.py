"""House rules of the import graph: the framework does not know the product, and no import circles.

* ``cosim/`` never imports ``fmus`` (any import statement, function-local ones
  and ``if TYPE_CHECKING:`` blocks included) and names no ``fmus.`` module in
  its strings: the product's components reach it through entry points only.
* The import graph of the first-party packages has no cycle. An edge is every
  import statement of a module (function-local ones and relative imports
  included; ``if TYPE_CHECKING:`` blocks excluded, they never run) to the
  first-party module it names.
* pyproject.toml's ``cosim.components`` entry points are fmus/catalog.py's table.

(``controllers`` and ``human_models`` importing no shell is tests/test_purity.py.)
"""

from __future__ import annotations

import ast
import re
import tomllib
from importlib.metadata import entry_points
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIRST_PARTY = ("cosim", "controllers", "human_models", "fmus")

# ----------------------------------------------------------------------------- the graph
def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _import_nodes(tree: ast.AST, type_checking: bool) -> list[ast.Import | ast.ImportFrom]:
    """Every import statement, at any depth; those under ``if TYPE_CHECKING:`` only when asked."""
    found = []
    stack: list[ast.AST] = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node.test) and not type_checking:
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            found.append(node)
        stack.extend(ast.iter_child_nodes(node))
    return found


def _imported_names(module: str, is_package: bool, node: ast.Import | ast.ImportFrom) -> list[str]:
    """Dotted names a statement imports: ``a.b`` for ``import a.b``; for ``from a.b import c``, ``a.b.c``
    (when that is a module) or ``a.b`` (when ``c`` is a name in it); relative names made absolute."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if node.level:
        package = module.split(".") if is_package else module.split(".")[:-1]
        base = package[: len(package) - (node.level - 1)]
        stem = ".".join(base + ([node.module] if node.module else []))
    else:
        stem = node.module or ""
    return [f"{stem}.{a.name}" if a.name != "*" else stem for a in node.names]


def import_graph(root: Path, packages: tuple[str, ...], type_checking: bool = False) -> dict[str, set[str]]:
    """Module -> the first-party modules its import statements name (the most specific existing one)."""
    files = {}
    for pkg in packages:
        for f in sorted((root / pkg).rglob("*.py")):
            files[_module_name(f, root)] = f
    graph: dict[str, set[str]] = {}
    for mod, f in files.items():
        tree = ast.parse(f.read_text(), filename=str(f))
        targets: set[str] = set()
        for node in _import_nodes(tree, type_checking):
            for name in _imported_names(mod, f.name == "__init__.py", node):
                # the most specific module: `from a.b import c` names a.b.c when a/b/c.py exists, else a.b
                parts = name.split(".")
                while parts and ".".join(parts) not in files:
                    parts.pop()
                if parts and ".".join(parts) != mod:
                    targets.add(".".join(parts))
        graph[mod] = targets
    return graph


def cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components with more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found: list[frozenset[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                scc.add(w)
                if w == v:
                    break
            if len(scc) > 1:
                found.append(frozenset(scc))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found, key=lambda s: sorted(s))


def _describe(scc: frozenset[str], graph: dict[str, set[str]]) -> str:
    """The shortest cycle through the component's first module, as ``a -> b -> a``, and all its modules."""
    start = min(scc)
    parent: dict[str, str] = {}
    frontier, seen = [start], {start}
    end = None
    while frontier and end is None:
        nxt = []
        for v in frontier:
            if start in graph[v] and (v != start or start in graph[start]):
                end = v
                break
            for w in sorted(graph[v] & scc):
                if w not in seen:
                    seen.add(w)
                    parent[w] = v
                    nxt.append(w)
        frontier = nxt
    path = [start]
    v = end
    while v is not None and v != start:
        path.insert(1, v)
        v = parent.get(v)
    return f"{' -> '.join(path + [start])} (modules: {', '.join(sorted(scc))})"


# ----------------------------------------------------------------------------- the rules
def test_framework_imports_no_product_package():
    files = sorted((ROOT / "cosim").rglob("*.py"))
    assert files, "cosim/ has no modules"
    bad = {}
    for f in files:
        tree = ast.parse(f.read_text(), filename=str(f))
        tops = set()
        for node in _import_nodes(tree, type_checking=True):
            if isinstance(node, ast.Import):
                tops |= {a.name.split(".")[0] for a in node.names}
            elif node.level == 0 and node.module:
                tops.add(node.module.split(".")[0])
        if "fmus" in tops:
            bad[str(f.relative_to(ROOT))] = "imports fmus"
    assert bad == {}


def test_framework_names_no_product_module():
    """No string in cosim/ names a module of fmus/ (a registry table, a warm-up list, a package list)."""
    pattern = re.compile(r"\bfmus\.[A-Za-z_]")
    bad = []
    for f in sorted((ROOT / "cosim").rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text(), filename=str(f))):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and pattern.search(node.value):
                bad.append(f"{f.relative_to(ROOT)}:{node.lineno}: {node.value[:60]!r}")
    assert bad == []


def test_first_party_import_graph_has_no_cycle():
    graph = import_graph(ROOT, FIRST_PARTY)
    new = [_describe(c, graph) for c in cycles(graph)]
    assert new == [], "import cycles:\n" + "\n".join(new)


# ----------------------------------------------------------------------------- the checker itself
def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)


def test_checker_finds_function_local_and_relative_cycles(tmp_path):
    _write(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a.py": "from . import b\n",
        "pkg/b.py": "def f():\n    from .sub import c\n",
        "pkg/sub/__init__.py": "",
        "pkg/sub/c.py": "import pkg.a\n",
        "pkg/d.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg import a\n",
        "pkg/e.py": "from pkg.a import something\n",
    })
    graph = import_graph(tmp_path, ("pkg",))
    assert graph["pkg.b"] == {"pkg.sub.c"}
    assert graph["pkg.d"] == set()  # TYPE_CHECKING only
    assert graph["pkg.e"] == {"pkg.a"}
    found = cycles(graph)
    assert found == [frozenset({"pkg.a", "pkg.b", "pkg.sub.c"})]
    assert _describe(found[0], graph) == "pkg.a -> pkg.b -> pkg.sub.c -> pkg.a (modules: pkg.a, pkg.b, pkg.sub.c)"


def test_checker_sees_an_import_inside_a_function(tmp_path):
    _write(tmp_path, {"cosimx/__init__.py": "", "cosimx/m.py": "def warm():\n    from fmus import plant\n"})
    tree = ast.parse((tmp_path / "cosimx/m.py").read_text())
    assert [n.module for n in _import_nodes(tree, type_checking=True) if isinstance(n, ast.ImportFrom)] == ["fmus"]


# ----------------------------------------------------------------------------- the catalog
def _pyproject_components() -> dict[str, str]:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return dict(data["project"]["entry-points"]["cosim.components"])


def test_pyproject_entry_points_are_the_catalog():
    from fmus.catalog import COMPONENTS

    assert _pyproject_components() == COMPONENTS


def test_installed_entry_points_are_the_catalog():
    """The installed metadata is current (after editing pyproject.toml: pip install -e . again)."""
    from fmus.catalog import COMPONENTS

    installed = {ep.name: ep.value for ep in entry_points(group="cosim.components") if ep.name in COMPONENTS}
    assert installed == COMPONENTS


@pytest.mark.parametrize("name", ["hybrid", "sine_gait_reference"])
def test_a_catalog_name_resolves_through_the_registry(name):
    from cosim.registry import resolve_class
    from fmus.catalog import COMPONENTS

    cls = resolve_class(name)
    assert f"{cls.__module__}:{cls.__qualname__}" == COMPONENTS[name]


def test_a_cycle_is_described_by_its_shortest_path():
    graph = {"a": {"b", "c"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    found = cycles(graph)
    assert found == [frozenset({"a", "b", "c"})]
    assert _describe(found[0], graph) == "a -> c -> a (modules: a, b, c)"
