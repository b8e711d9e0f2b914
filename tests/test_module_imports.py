"""The package's import graph (issue 14): no import cycle between modules, and the GL
renderer never imports the NumPy reference (the reference is the GPU's test twin, not a part
of it).

The graph is read from the source with ``ast``: every ``import`` and ``from ... import`` in
``dofsplat/**/*.py`` (relative ones resolved), at module level, inside functions and under
``if TYPE_CHECKING`` alike (a deferred or type-only import still ties the two modules
together; deferring it only hides the cycle from the interpreter). An edge goes to the module
named: ``from pkg import name`` goes to ``pkg.name`` when that is a module, else to ``pkg`` (its
``__init__``); the parent packages that Python initialises on the way are not edges.

One pattern is no edge: a package's ``__init__`` importing
one of its own submodules lazily, inside a function or under ``if TYPE_CHECKING`` (the optional
dependency a submodule needs, e.g. ``dofsplat.io`` reading a mesh with trimesh), while the
submodule reads the package's constants: by then the package is whole, so nothing can see it
half-initialised. The same import at the package's module level is an edge. Imports by
computed names (``importlib.import_module(f"...")``) cannot be read and are not edges.
"""

import ast
import itertools
from collections import deque
from pathlib import Path

from conftest import REPO

PACKAGE = "dofsplat"


def module_files(root: Path, package: str = PACKAGE) -> dict[str, Path]:
    """Dotted module name -> file, for every .py file of ``package`` under ``root``."""
    out = {}
    for file in sorted((root / package).rglob("*.py")):
        parts = list(file.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = file
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports_with_laziness(tree: ast.Module):
    """(import node, deferred) for every import statement: deferred when it sits inside a
    function or an ``if TYPE_CHECKING:`` block."""
    todo = [(node, False) for node in tree.body]
    while todo:
        node, deferred = todo.pop()
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node, deferred
        inner = deferred or isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            todo += [(child, True) for child in node.body]
            todo += [(child, inner) for child in node.orelse]
            continue
        todo += [(child, inner) for child in ast.iter_child_nodes(node)]


def import_edges(root: Path, package: str = PACKAGE) -> dict[str, dict[str, int]]:
    """module -> {imported module of the package: line of its first import statement}."""
    modules = module_files(root, package)
    edges: dict[str, dict[str, int]] = {}
    for name, file in modules.items():
        is_package = file.name == "__init__.py"
        here = name.split(".") if is_package else name.split(".")[:-1]
        out: dict[str, int] = {}
        tree = ast.parse(file.read_text(encoding="utf-8"), str(file))
        for node, deferred in sorted(_imports_with_laziness(tree), key=lambda n: n[0].lineno):
            targets = []
            if isinstance(node, ast.Import):
                for alias in node.names:
                    # "import a.b.c" names a.b.c (or, were c no module, the nearest that is)
                    parts = alias.name.split(".")
                    targets += [next((".".join(parts[:n]) for n in range(len(parts), 0, -1)
                                      if ".".join(parts[:n]) in modules), alias.name)]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here[: len(here) - (node.level - 1)]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                for alias in node.names:
                    child = f"{source}.{alias.name}"
                    targets.append(child if child in modules else source)
            for target in targets:
                lazy_own_submodule = is_package and deferred and target.startswith(name + ".")
                if target in modules and target != name and not lazy_own_submodule:
                    out.setdefault(target, node.lineno)
        edges[name] = out
    return edges


def strongly_connected(edges: dict[str, dict[str, int]]) -> list[list[str]]:
    """The graph's strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []
    for start in sorted(edges):
        if start in index:
            continue
        work = [(start, iter(sorted(edges[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, successors = work[-1]
            for nxt in successors:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(edges[nxt]))))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        components.append(sorted(component))
    return sorted(components)


def shortest_cycle(edges: dict[str, dict[str, int]], start: str) -> list[str]:
    """The shortest import path from ``start`` back to itself (breadth first), as a list that
    begins and ends with ``start``; empty if there is none."""
    parent: dict[str, str] = {}
    queue = deque([start])
    while queue:
        node = queue.popleft()
        for nxt in sorted(edges[node]):
            if nxt == start:
                path = [node]
                while path[-1] != start:
                    path.append(parent[path[-1]])
                return [*reversed(path), start]
            if nxt not in parent:
                parent[nxt] = node
                queue.append(nxt)
    return []


def cycles(edges: dict[str, dict[str, int]]) -> list[list[str]]:
    """One shortest cycle through each module that is on a cycle, each cycle once."""
    found, seen = [], set()
    for component in strongly_connected(edges):
        for module in component:
            cycle = shortest_cycle(edges, module)
            key = frozenset(itertools.pairwise(cycle))
            if key not in seen:
                seen.add(key)
                found.append(cycle)
    return found


def describe(edges: dict[str, dict[str, int]], cycle: list[str], root: Path) -> str:
    files = module_files(root)
    steps = [f"{a} ({files[a].relative_to(root)}:{edges[a][b]})"
             for a, b in itertools.pairwise(cycle)]
    return " -> ".join([*steps, cycle[-1]])


def gl_imports_of_the_reference(edges: dict[str, dict[str, int]]) -> list[str]:
    return [f"{m} imports {t} (line {line})" for m, targets in sorted(edges.items())
            if m == f"{PACKAGE}.gl" or m.startswith(f"{PACKAGE}.gl.")
            for t, line in sorted(targets.items())
            if t == f"{PACKAGE}.reference" or t.startswith(f"{PACKAGE}.reference.")]


def test_the_package_has_no_import_cycle_and_gl_does_not_import_the_reference():
    edges = import_edges(REPO)
    assert len(edges) > 40 and edges[f"{PACKAGE}.gl.renderer"]  # it read the package
    problems = [f"import cycle: {describe(edges, c, REPO)}" for c in cycles(edges)]
    problems += gl_imports_of_the_reference(edges)
    assert not problems, "\n".join(problems)


def test_the_panel_sees_the_viewer_only_as_its_protocol():
    tree = ast.parse((REPO / PACKAGE / "viewer" / "panel.py").read_text(encoding="utf-8"))
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert "dofsplat.viewer.state" in imported and "dofsplat.viewer.app" not in imported


# --- the walker itself ------------------------------------------------------------------------

def _package(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / PACKAGE / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def test_walker_reads_every_kind_of_import(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "",
        "a.py": "import dofsplat.b\nfrom dofsplat import c\nfrom dofsplat.sub import thing\n",
        "b.py": "def f():\n    from . import c  # function level\n",
        "c.py": "import typing\nif typing.TYPE_CHECKING:\n    from .sub.deep import X\n",
        "sub/__init__.py": "from .deep import X\nfrom .. import a as _a\nimport os\n",
        "sub/deep.py": "import numpy\nimport dofsplat.sub.nothing_here\n",
    })
    edges = import_edges(root)
    assert edges == {
        "dofsplat": {},
        "dofsplat.a": {"dofsplat.b": 1, "dofsplat.c": 2, "dofsplat.sub": 3},
        "dofsplat.b": {"dofsplat.c": 2},
        "dofsplat.c": {"dofsplat.sub.deep": 3},
        "dofsplat.sub": {"dofsplat.sub.deep": 1, "dofsplat.a": 2},
        "dofsplat.sub.deep": {"dofsplat.sub": 2},
    }
    assert strongly_connected(edges) == [["dofsplat.a", "dofsplat.b", "dofsplat.c",
                                          "dofsplat.sub", "dofsplat.sub.deep"]]
    assert ["dofsplat.sub.deep", "dofsplat.sub", "dofsplat.sub.deep"] in cycles(edges)
    assert ["dofsplat.a", "dofsplat.sub", "dofsplat.a"] in cycles(edges)
    text = describe(edges, ["dofsplat.a", "dofsplat.sub", "dofsplat.a"], root)
    assert text == "dofsplat.a (dofsplat/a.py:3) -> dofsplat.sub (dofsplat/sub/__init__.py:2) " \
                   "-> dofsplat.a"


def test_a_package_may_import_its_own_submodule_lazily_but_not_at_module_level(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "",
        "io/__init__.py": "LIMIT = 3\n\ndef read():\n    from dofsplat.io.mesh import read_mesh\n",
        "io/mesh.py": "from dofsplat.io import LIMIT\n",
        "batch/__init__.py": "import typing\nif typing.TYPE_CHECKING:\n"
                             "    from .worker import Worker\nRETRIES = 2\n",
        "batch/worker.py": "from dofsplat.batch import RETRIES\n",
        "viewer/__init__.py": "",
        "viewer/panel.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                           "    from dofsplat.viewer.app import Viewer\n",
        "viewer/app.py": "def f():\n    from dofsplat.viewer import panel\n",
    })
    edges = import_edges(root)
    assert edges["dofsplat.io"] == {} and edges["dofsplat.batch"] == {}
    assert edges["dofsplat.viewer.panel"] == {"dofsplat.viewer.app": 3}  # not a package's own
    assert cycles(edges) == [["dofsplat.viewer.app", "dofsplat.viewer.panel",
                              "dofsplat.viewer.app"]]
    (root / PACKAGE / "io" / "__init__.py").write_text("from dofsplat.io.mesh import read_mesh\n"
                                                      "LIMIT = 3\n")
    assert ["dofsplat.io", "dofsplat.io.mesh", "dofsplat.io"] in cycles(import_edges(root))


def test_walker_passes_a_clean_package_and_flags_gl_importing_the_reference(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "",
        "gl/__init__.py": "",
        "gl/renderer.py": "from dofsplat.gl import passes\nfrom dofsplat import view\n",
        "gl/passes.py": "import dofsplat.view\n",
        "view.py": "",
        "reference/__init__.py": "from dofsplat.reference.setup import splat_setup\n",
        "reference/setup.py": "from dofsplat import view\n",
    })
    edges = import_edges(root)
    assert cycles(edges) == [] and gl_imports_of_the_reference(edges) == []
    (root / PACKAGE / "gl" / "passes.py").write_text(
        "import dofsplat.view\n\ndef f():\n    from dofsplat.reference import setup\n")
    assert gl_imports_of_the_reference(import_edges(root)) == [
        "dofsplat.gl.passes imports dofsplat.reference.setup (line 4)"]
