"""No import cycles between dofsplat's modules, counting the imports inside functions (a cycle
hidden in a function still ties two modules together): the CLI, batch and the viewer share the
override flags through ``dofsplat.scene.flags``, and the panel sees the viewer through
``dofsplat.viewer.state``.

One pattern is allowed: a package importing one of its own submodules inside a function (lazy
loading of an optional dependency, e.g. ``dofsplat.io`` reading a mesh with trimesh), while the
submodule reads the package's constants. ``if TYPE_CHECKING:`` imports are not imports."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "dofsplat"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, modules: set[str]) -> set[str]:
    """The dofsplat modules ``path`` imports (``from a import b`` counts as a.b where that is a
    module), less the lazy imports of the package's own submodules."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    name = _module_name(path)
    is_package = path.name == "__init__.py"
    typing_only = {id(node) for block in ast.walk(tree)
                   if isinstance(block, ast.If) and "TYPE_CHECKING" in ast.unparse(block.test)
                   for node in ast.walk(block)}
    top_level = {id(node) for node in tree.body}
    found = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.ImportFrom) and node.module:
            targets = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules
                       else node.module for a in node.names]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            continue
        for target in targets:
            lazy_own_submodule = (is_package and id(node) not in top_level
                                  and target.startswith(name + "."))
            if target in modules and target != name and not lazy_own_submodule:
                found.add(target)
    return found


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    components = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while (w := stack.pop()) != v:
                component.append(w)
            if component:
                components.append(sorted([v, *component]))

    for v in graph:
        if v not in index:
            visit(v)
    return components


def test_no_module_import_cycles():
    paths = sorted(PACKAGE.rglob("*.py"))
    modules = {_module_name(p) for p in paths}
    graph = {_module_name(p): _imports(p, modules) for p in paths}
    assert _cycles(graph) == []


def test_the_panel_sees_the_viewer_only_as_its_protocol():
    tree = ast.parse((PACKAGE / "viewer" / "panel.py").read_text(encoding="utf-8"))
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert "dofsplat.viewer.state" in imported and "dofsplat.viewer.app" not in imported


def test_the_cycle_finder_finds_one():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
