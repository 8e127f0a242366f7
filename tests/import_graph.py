"""The import graph of a package, read with ast (nothing is imported): every import of one of its modules,
at module level, inside a function or under ``TYPE_CHECKING``, relative imports resolved.

``from P import x`` is an import of the module ``P.x`` when ``P.x`` is a module of the package (``from . import
sweep``), else of ``P`` itself (a name ``P`` defines, ``P/__init__.py`` for a package). The packages a
module's import runs on the way (``maresim.flight`` before ``maresim.flight.mission_run``) are not edges:
they would put the front door (``maresim/__init__.py``, which imports the API only when a name of it is
first asked for) on a cycle with every module.
"""

from __future__ import annotations

import ast
import dataclasses
from collections import deque
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "maresim"


@dataclasses.dataclass(frozen=True, slots=True)
class Import:
    """``source`` imports ``target`` (dotted module names) at ``line`` of ``path``."""

    source: str
    target: str
    path: Path
    line: int

    def __str__(self) -> str:
        where = self.path.relative_to(ROOT) if self.path.is_relative_to(ROOT) else self.path
        return f"{self.source} imports {self.target} ({where}:{self.line})"


def module_name(path: Path, package: Path = PACKAGE) -> str:
    """The dotted name of the module at ``path`` (a package's ``__init__.py`` is the package)."""
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules(package: Path = PACKAGE) -> dict[str, Path]:
    """{dotted name: file} of every module of ``package``."""
    return {module_name(path, package): path for path in sorted(package.rglob("*.py"))}


def imports_of(name: str, path: Path, known: set[str], root: str) -> list[Import]:
    """The imports of modules of the package ``root`` in the module ``name`` (file ``path``), anywhere in it."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                origin = ".".join(base + ([node.module] if node.module else []))
            else:
                origin = node.module or ""
            targets = [f"{origin}.{alias.name}" if f"{origin}.{alias.name}" in known else origin for alias in node.names]
        elif isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        else:
            continue
        found += [Import(name, target, path, node.lineno) for target in dict.fromkeys(targets)
                  if (target == root or target.startswith(root + ".")) and target != name]
    return found


def import_graph(package: Path = PACKAGE) -> dict[str, list[Import]]:
    """{module: its imports of the package's modules}, every module of ``package`` a key."""
    found = modules(package)
    return {name: imports_of(name, path, set(found), package.name) for name, path in found.items()}


def _components(graph: dict[str, list[Import]]) -> list[set[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(graph[start]))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, edges = work[-1]
            for edge in edges:
                target = edge.target
                if target not in graph:
                    continue
                if target not in index:
                    index[target] = low[target] = len(index)
                    stack.append(target)
                    on_stack.add(target)
                    work.append((target, iter(graph[target])))
                    break
                if target in on_stack:
                    low[node] = min(low[node], index[target])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = set()
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.add(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        components.append(component)
    return components


def _shortest_cycle(graph: dict[str, list[Import]], component: set[str], first: str) -> list[Import]:
    """The shortest cycle of imports from ``first`` back to it inside ``component`` (breadth first)."""
    reached: dict[str, Import | None] = {first: None}
    queue = deque([first])
    while queue:
        node = queue.popleft()
        for edge in sorted(graph[node], key=lambda edge: edge.target):
            if edge.target == first:
                path = [edge]
                while (back := reached[path[-1].source]) is not None:
                    path.append(back)
                return path[::-1]
            if edge.target in component and edge.target not in reached:
                reached[edge.target] = edge
                queue.append(edge.target)
    raise AssertionError(f"{first} is on no cycle of its component")


def cycles(graph: dict[str, list[Import]]) -> list[list[Import]]:
    """Cycles of imports (each the imports in order), enough to show every module on one: in each group of
    modules that import each other (a strongly connected component), the shortest cycle through its first
    module by name, then through the first one no cycle so far went through, and so on."""
    found = []
    for component in sorted(_components(graph), key=min):
        covered: set[str] = set()
        for first in sorted(component - covered):
            if first not in covered:
                cycle = _shortest_cycle(graph, component, first)
                covered.update(edge.source for edge in cycle)
                found.append(cycle)
    return found


def describe(cycle: list[Import]) -> str:
    """``a -> b -> a``, then each import of the cycle with its file and line."""
    names = " -> ".join([cycle[0].source, *(edge.target for edge in cycle)])
    return "\n".join([names, *(f"    {edge}" for edge in cycle)])
