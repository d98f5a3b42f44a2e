"""Find import cycles among the modules of simparc/, tasks/ and plant/.

Every ``import`` and ``from ... import`` statement counts, wherever it is: at module level,
inside functions, under ``if TYPE_CHECKING:``. Relative imports are resolved; ``from a import b``
is an import of ``a.b`` when that is one of the modules, else of ``a``. Importing ``a.b`` is not
counted as importing the package ``a`` too (every module would otherwise be in a cycle with a
package ``__init__`` that imports its submodules lazily).

Prints each group of modules that import one another (a strongly connected component) with one
cycle through it, and exits 1 if there is any; exits 0 and prints nothing otherwise.

Usage: python scripts/check_imports.py [ROOT]   (ROOT: the repository, default: this script's parent's parent)
"""

from __future__ import annotations

import ast
import itertools
import sys
from collections import deque
from pathlib import Path

from simparc.digest import import_from_base

PACKAGES = ("simparc", "tasks", "plant")


def modules(root: Path) -> dict[str, Path]:
    """Module name -> file, for every ``.py`` file of the packages under ``root``."""
    out: dict[str, Path] = {}
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def imports(name: str, path: Path, known: dict[str, Path]) -> dict[str, int]:
    """The known modules ``name`` imports, each with the line of its first import."""
    tree = ast.parse(path.read_bytes(), filename=str(path))
    is_package = path.name == "__init__.py"
    out: dict[str, int] = {}

    def add(target: str, line: int) -> None:
        if target in known and target != name:
            out.setdefault(target, line)

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            parent = import_from_base(node, name, is_package)
            if parent is None:
                continue
            for alias in node.names:
                sub = f"{parent}.{alias.name}" if parent else alias.name
                if sub in known:
                    add(sub, node.lineno)
                else:
                    add(parent, node.lineno)
    return out


def components(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, it = work[-1]
            advanced = False
            for nxt in it:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter
                    counter += 1
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(graph[nxt]))))
                    advanced = True
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = []
                while True:
                    n = stack.pop()
                    on_stack.discard(n)
                    comp.append(n)
                    if n == node:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return sorted(found)


def shortest_cycle(graph: dict[str, dict[str, int]], start: str, within: set[str]) -> list[str]:
    """The shortest import path from ``start`` back to itself, inside one component."""
    prev: dict[str, str] = {}
    queue = deque([start])
    while queue:
        node = queue.popleft()
        for nxt in sorted(graph[node]):
            if nxt not in within:
                continue
            if nxt == start:
                path = [node]
                while path[-1] != start:
                    path.append(prev[path[-1]])
                return [*reversed(path), start]
            if nxt not in prev:
                prev[nxt] = node
                queue.append(nxt)
    return [start]


def main(argv: list[str]) -> int:
    """Print the import cycles under the repository root; 1 if there is any."""
    root = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parent.parent
    known = modules(root)
    graph = {name: imports(name, path, known) for name, path in known.items()}
    comps = components(graph)
    for comp in comps:
        cycle = shortest_cycle(graph, comp[0], set(comp))
        steps = " -> ".join(f"{a} (line {graph[a][b]})" for a, b in itertools.pairwise(cycle)) + f" -> {cycle[-1]}"
        print(f"import cycle among {len(comp)} modules: {', '.join(comp)}")
        print(f"  e.g. {steps}")
    return 1 if comps else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
