"""softprio's modules import each other in one direction: the static import graph of
src/softprio has no cycle, and neither has the graph of its subpackages.

The graph is read from the source (ast), not from an interpreter: every ``import`` and
``from … import`` anywhere in a file counts, at module level, inside functions and under
``TYPE_CHECKING`` alike, relative ones resolved. An import runs the ``__init__`` of every
package on the way (``import a.b.c`` imports ``a`` and ``a.b``), so it counts as importing
those packages too, except the packages that hold the importing module (they are being
imported already when its code runs). A name taken from a package (``from a.b import X``,
``X`` not a submodule) is read from its ``__init__``, and always counts.
"""

from __future__ import annotations

import ast
import itertools
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

def module_files(root: Path, package: str) -> dict[str, Path]:
    """Dotted module name → file, for every module of ``package`` under ``root`` (a package is
    its ``__init__.py``)."""
    out = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _encloses(package: str, module: str) -> bool:
    return module == package or module.startswith(package + ".")


def import_graph(files: dict[str, Path]) -> dict[str, set[str]]:
    """Module → the modules of ``files`` it imports (see the module docstring for the rules)."""
    graph: dict[str, set[str]] = {m: set() for m in files}
    for module, path in files.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        direct: list[str] = []
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                direct += [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = package.split(".")
                    base = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
                else:
                    base = node.module or ""
                for alias in node.names:
                    direct.append(f"{base}.{alias.name}" if f"{base}.{alias.name}" in files else base)
        for name in direct:
            while name and name not in files:  # a third-party module, or a name inside a module
                name = name.rpartition(".")[0]
            if not name:
                continue
            graph[module].add(name)
            parts = name.split(".")
            for k in range(1, len(parts)):  # the packages on the way
                ancestor = ".".join(parts[:k])
                if ancestor in files and not _encloses(ancestor, module):
                    graph[module].add(ancestor)
        graph[module].discard(module)
    return graph


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of ``graph`` with more than one node (Tarjan's
    algorithm, iterative), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, successors = work[-1]
            for succ in successors:
                if succ not in index:
                    index[succ] = low[succ] = len(index)
                    stack.append(succ)
                    on_stack.add(succ)
                    work.append((succ, iter(sorted(graph.get(succ, ())))))
                    break
                if succ in on_stack:
                    low[node] = min(low[node], index[succ])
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
                        out.append(sorted(component))
    return out


def find_cycle(
    graph: dict[str, set[str]], within: set[str] | None = None, avoid: set[str] = frozenset()
) -> list[str] | None:
    """One cycle of ``graph`` (restricted to ``within``) as [a, b, …, a], or None: a shortest
    one through the first node of a strongly connected component, a node not in ``avoid``
    where the component has one."""
    nodes = set(graph) if within is None else within
    for component in strongly_connected({m: graph[m] & nodes for m in nodes}):
        members = set(component)
        start = next((m for m in component if m not in avoid), component[0])
        parent: dict[str, str] = {}
        frontier = [start]
        while frontier:  # breadth first from start, inside the component, back to start
            following = []
            for node in frontier:
                for succ in sorted(graph[node] & members):
                    if succ == start:
                        path = [node]
                        while path[-1] != start:
                            path.append(parent[path[-1]])
                        return [start, *reversed(path[:-1]), start]
                    if succ not in parent:
                        parent[succ] = node
                        following.append(succ)
            frontier = following
    return None


def package_graph(graph: dict[str, set[str]], package: str) -> dict[str, set[str]]:
    """The graph between the subpackages (and top-level modules) of ``package``, e.g.
    ``softprio.bench`` → ``softprio.runs``; imports of ``package`` itself left out."""

    def room(module: str) -> str:
        return ".".join(module.split(".")[:2])

    out: dict[str, set[str]] = {}
    for module, targets in graph.items():
        if module == package:
            continue
        edges = out.setdefault(room(module), set())
        edges |= {room(t) for t in targets if t != package and room(t) != room(module)}
    return out


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return import_graph(module_files(SRC, "softprio"))


def test_modules_import_without_a_cycle(graph) -> None:
    cycles = [f"{' → '.join(find_cycle(graph, set(c)) or c)} (among {', '.join(c)})" for c in strongly_connected(graph)]
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_subpackages_import_in_one_direction(graph) -> None:
    rooms = package_graph(graph, "softprio")
    cycles = [f"{' → '.join(find_cycle(rooms, set(c)) or c)} (among {', '.join(c)})" for c in strongly_connected(rooms)]
    assert not cycles, "subpackages importing each other:\n" + "\n".join(cycles)


def test_the_cycle_finder_finds_a_planted_cycle(tmp_path: Path) -> None:
    """a → b (module level), b → c (inside a function, relative), c → a (under TYPE_CHECKING),
    through a package's __init__; d imports a submodule of a package that holds it (no edge)."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    files = {
        "__init__.py": "",
        "a.py": "import os\nfrom pkg.sub import thing\n",
        "sub/__init__.py": "from pkg.sub.b import thing\n",
        "sub/b.py": "def thing():\n    from .. import c\n",
        "c.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg.a import os\n",
        "sub/d.py": "from pkg.sub import b\n",
    }
    for name, text in files.items():
        (pkg / name).write_text(text)
    graph = import_graph(module_files(tmp_path, "pkg"))
    assert graph["pkg.a"] == {"pkg.sub"} and graph["pkg.sub.b"] == {"pkg.c"} and graph["pkg.sub.d"] == {"pkg.sub.b"}
    cycle = find_cycle(graph)
    assert cycle is not None and cycle[0] == cycle[-1]
    assert set(cycle) == {"pkg.a", "pkg.sub", "pkg.sub.b", "pkg.c"}
    assert all(b in graph[a] for a, b in itertools.pairwise(cycle))
    (pkg / "c.py").write_text("import pkg.sub.d\n")  # c → pkg.sub (its __init__) and d: still a cycle
    assert find_cycle(import_graph(module_files(tmp_path, "pkg"))) is not None
    (pkg / "c.py").write_text("")
    assert find_cycle(import_graph(module_files(tmp_path, "pkg"))) is None
