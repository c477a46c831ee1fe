"""No import cycle anywhere in the package: module-level imports and the lazy ones inside
functions alike (a lazy import only hides a cycle until the day someone hoists it).

The graph is read from the source with ``ast``, not by importing: every ``import`` and
``from ... import`` statement wherever it sits (functions, ``try``, ``if``), relative imports
resolved against the importing module, and ``importlib.import_module`` of a literal name (also
a loop over a literal tuple of names). Module names come from pyproject.toml's ``package-dir``
mapping (``twosr_drake.systems`` lives in ``systems/``, and so on). Importing ``a.b.c`` also
runs the ``__init__`` of ``a.b``, so an edge to a module is also an edge to each of its
packages that the importer is not itself inside (those are already running when it runs).
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "twosr_drake"


def package_modules(root: Path) -> dict[str, Path]:
    """Dotted module name -> source file, for every module of the packages pyproject.toml
    declares (``[tool.setuptools] packages`` laid out by ``package-dir``)."""
    setuptools = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    package_dir: dict[str, str] = setuptools["package-dir"]
    modules: dict[str, Path] = {}
    for package in setuptools["packages"]:
        # The longest mapped prefix places the package; the rest of its name is folders.
        mapped = max(
            (key for key in package_dir if package == key or package.startswith(key + ".")), key=len
        )
        folder = root / package_dir[mapped] / Path(*package[len(mapped) :].split(".")[1:])
        for source in sorted(folder.glob("*.py")):
            name = package if source.stem == "__init__" else f"{package}.{source.stem}"
            modules[name] = source
    return modules


def _literal_names(node: ast.AST) -> list[str]:
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return [node.value]
    if isinstance(node, (ast.Tuple, ast.List)):
        return [
            e.value for e in node.elts if isinstance(e, ast.Constant) and isinstance(e.value, str)
        ]
    return []


def _dynamic_imports(tree: ast.AST) -> list[tuple[str, int]]:
    """(module, line) of ``import_module("literal")`` and of ``for name in ("a", "b"):
    ... import_module(name)``."""
    loop_values: dict[int, list[str]] = {}
    for loop in ast.walk(tree):
        if isinstance(loop, ast.For) and isinstance(loop.target, ast.Name):
            for node in ast.walk(loop):
                if isinstance(node, ast.Name) and node.id == loop.target.id:
                    loop_values[id(node)] = _literal_names(loop.iter)
    found = []
    for call in ast.walk(tree):
        if not (isinstance(call, ast.Call) and call.args):
            continue
        function = call.func
        called = (
            function.attr if isinstance(function, ast.Attribute) else getattr(function, "id", "")
        )
        if called != "import_module":
            continue
        argument = call.args[0]
        names = loop_values.get(id(argument), []) or _literal_names(argument)
        found.extend((name, call.lineno) for name in names)
    return found


def import_edges(modules: dict[str, Path]) -> dict[str, dict[str, int]]:
    """importer -> {imported module of the package: line of the first such import}."""
    edges: dict[str, dict[str, int]] = {name: {} for name in modules}
    for importer, source in modules.items():
        tree = ast.parse(source.read_text(), filename=str(source))
        is_package = source.stem == "__init__"
        own_package = importer if is_package else importer.rpartition(".")[0]
        targets: list[tuple[str, int]] = []
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets.extend((alias.name, node.lineno) for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = own_package.split(".")
                    base = base[: len(base) - (node.level - 1)]
                    parent = ".".join(base + ([node.module] if node.module else []))
                else:
                    parent = node.module or ""
                for alias in node.names:
                    # `from pkg import mod` imports the module pkg.mod; `from mod import name`
                    # imports mod.
                    submodule = f"{parent}.{alias.name}"
                    targets.append((submodule if submodule in modules else parent, node.lineno))
        targets.extend(_dynamic_imports(tree))
        ancestors = {".".join(importer.split(".")[:i]) for i in range(1, importer.count(".") + 1)}
        if is_package:
            ancestors.add(importer)
        for target, line in targets:
            parts = target.split(".")
            for i in range(1, len(parts) + 1):
                name = ".".join(parts[:i])
                if name in modules and name not in ancestors and name != importer:
                    edges[importer].setdefault(name, line)
    return edges


def find_cycles(edges: dict[str, dict[str, int]]) -> list[list[str]]:
    """One cycle (a list of modules, first repeated last) through each strongly connected
    component of more than one module (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    for start in sorted(edges):
        if start in index:
            continue
        work = [(start, iter(sorted(edges[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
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
    return [_cycle_in(component, edges) for component in components]


def _cycle_in(component: list[str], edges: dict[str, dict[str, int]]) -> list[str]:
    """A shortest cycle through the component's first module (breadth-first inside it)."""
    members = set(component)
    start = component[0]
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for child in sorted(edges[node]):
                if child not in members:
                    continue
                if child == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return [*reversed(path), start]
                if child not in previous:
                    previous[child] = node
                    following.append(child)
        frontier = following
    raise AssertionError(f"no cycle through {start} in its component {component}")


def describe(
    cycle: list[str], edges: dict[str, dict[str, int]], modules: dict[str, Path], root: Path
) -> str:
    steps = [
        f"{a} ({modules[a].relative_to(root)}:{edges[a][b]})" for a, b in zip(cycle, cycle[1:])
    ]
    return " -> ".join(steps + [cycle[-1]])


def test_no_import_cycle_in_the_package():
    modules = package_modules(ROOT)
    edges = import_edges(modules)
    cycles = [describe(c, edges, modules, ROOT) for c in find_cycles(edges)]
    assert cycles == [], "import cycles (module (file:line of the import) -> ...):\n" + "\n".join(
        cycles
    )


def test_the_walk_sees_every_package_and_lazy_imports():
    """The walk covers the mapped folders and finds an import inside a function."""
    modules = package_modules(ROOT)
    for package in (
        "twosr_drake",
        "twosr_drake.planning",
        "twosr_drake.systems",
        "twosr_drake.diagrams",
        "twosr_drake.hardware_interface",
    ):
        assert package in modules
    assert modules["twosr_drake.systems.plant"] == ROOT / "systems" / "plant.py"
    edges = import_edges(modules)
    # cli.main imports the simulation only inside its command functions.
    assert "twosr_drake.diagrams.simulation" in edges["twosr_drake.cli"]


def test_a_cycle_is_found_and_named(tmp_path):
    """A made-up package with a lazy relative-import cycle through a mapped folder and a
    dynamic import, beside an innocent diamond (a and d both import the package pkg.sub):
    the cycle and only it is reported."""
    (tmp_path / "pyproject.toml").write_text(
        "[tool.setuptools]\n"
        'package-dir = { "pkg" = "pkg", "pkg.sub" = "elsewhere" }\n'
        'packages = ["pkg", "pkg.sub"]\n'
    )
    (tmp_path / "pkg").mkdir()
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("")
    (tmp_path / "elsewhere" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "a.py").write_text("from pkg.sub import b\nfrom . import d\n")
    (tmp_path / "elsewhere" / "b.py").write_text(
        "def later():\n    from .c import thing\n    return thing\n"
    )
    (tmp_path / "elsewhere" / "c.py").write_text(
        "import importlib\n\ndef load():\n    for name in ('pkg.a',):\n"
        "        importlib.import_module(name)\nthing = 1\n"
    )
    (tmp_path / "pkg" / "d.py").write_text("import pkg.sub\n")
    modules = package_modules(tmp_path)
    assert modules["pkg.sub.b"] == tmp_path / "elsewhere" / "b.py"
    edges = import_edges(modules)
    cycles = find_cycles(edges)
    assert cycles == [["pkg.a", "pkg.sub.b", "pkg.sub.c", "pkg.a"]]
    text = describe(cycles[0], edges, modules, tmp_path)
    assert text == (
        "pkg.a (pkg/a.py:1) -> pkg.sub.b (elsewhere/b.py:2) -> "
        "pkg.sub.c (elsewhere/c.py:5) -> pkg.a"
    )
    # Without the dynamic import the graph is a diamond, no cycle.
    (tmp_path / "elsewhere" / "c.py").write_text("thing = 1\n")
    assert find_cycles(import_edges(package_modules(tmp_path))) == []
