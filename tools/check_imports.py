"""Check fpg-gym's import rules (docs/architecture.md) by reading the source, not by importing it.

Why not import-linter: its graph builder (grimp) finds a package's modules by walking the
package's folder, and ``fpg_gym.policies`` / ``fpg_gym.wrappers`` live in the top-level folders
``policies/`` and ``wrappers/`` (setuptools ``package-dir``), so it cannot see them. This
checker maps files to module names with the same ``package-dir`` table and applies:

1. Layers, low to high: core < policies < {wrappers | evaluation} < tasks < {baselines | bench}
   < {cli | envs}. A module imports only its own room and lower layers; rooms of one layer
   do not import each other. ``fpg_gym.envs`` is the registration table (entry-point strings).
2. ``evaluation`` never imports ``policies``, ``wrappers`` or ``tasks``.
3. A task never imports another task (declared exception: ``pointmaze`` -> ``maze2d``).
4. No import cycles between modules (function-level imports count too).

Every ``import`` statement counts, at module level or inside a function. Lazy loading through
``importlib.import_module`` of a string (entry points, re-export shims) is not an import
statement and is how the registration table and the shims stay out of the graph.

Usage: ``python tools/check_imports.py [ROOT]``; exit status 1 and one line per violation.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

# folder (relative to the repository root) -> the package it installs as
PACKAGE_DIRS = {"fpg_gym": "fpg_gym", "policies": "fpg_gym.policies", "wrappers": "fpg_gym.wrappers"}

LAYERS: list[set[str]] = [
    {"core"},
    {"policies"},
    {"wrappers", "evaluation"},
    {"tasks"},
    {"baselines", "bench"},
    {"cli", "envs"},
]
FORBIDDEN = {"evaluation": {"policies", "wrappers", "tasks"}}
TASK_EXCEPTIONS = {("pointmaze", "maze2d")}


def module_names(root: Path) -> dict[str, Path]:
    """Every module of the package under ``root`` -> its file."""
    out: dict[str, Path] = {}
    for folder, package in PACKAGE_DIRS.items():
        base = root / folder
        for path in sorted(base.rglob("*.py")):
            rel = path.relative_to(base).with_suffix("").parts
            if folder == "fpg_gym" and rel and rel[0] in ("policies", "wrappers"):
                continue  # not a real location of those packages
            if rel[-1] == "__init__":
                rel = rel[:-1]
            out[".".join((package, *rel))] = path
    return out


def imports_of(module: str, path: Path, known: set[str]) -> set[str]:
    """The known modules that ``module`` imports (statically, anywhere in the file)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_package = path.name == "__init__.py"
    found: set[str] = set()

    def add(name: str) -> None:
        while name and name not in known:
            name = name.rpartition(".")[0]
        if name and name != module:
            found.add(name)

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module if is_package else module.rpartition(".")[0]
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module or ""
            for alias in node.names:
                full = f"{target}.{alias.name}"
                add(full if full in known else target)
    return found


def room(module: str) -> str | None:
    """The room of a module: ``core``, ``policies``, ..., or None for the root package and top-level shims."""
    parts = module.split(".")
    if len(parts) < 2:
        return None
    name = parts[1]
    return name if any(name in layer for layer in LAYERS) else None


def layer_of(name: str) -> int:
    return next(i for i, layer in enumerate(LAYERS) if name in layer)


def task_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[2] if len(parts) > 2 and parts[1] == "tasks" else None


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []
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
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    sys.setrecursionlimit(max(10000, sys.getrecursionlimit()))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def violations(root: str | Path) -> list[str]:
    """Every broken rule in the tree at ``root``, one line each (empty when all hold)."""
    root = Path(root)
    modules = module_names(root)
    known = set(modules)
    graph = {m: imports_of(m, p, known) for m, p in modules.items()}
    out: list[str] = []
    for src, targets in sorted(graph.items()):
        src_room = room(src)
        for dst in sorted(targets):
            dst_room = room(dst)
            if src_room is None or dst_room is None or src_room == dst_room:
                if src_room == dst_room == "tasks":
                    a, b = task_of(src), task_of(dst)
                    if a and b and a != b and (a, b) not in TASK_EXCEPTIONS:
                        out.append(f"{src} -> {dst}: a task never imports another task")
                continue
            if dst_room in FORBIDDEN.get(src_room, ()):
                out.append(f"{src} -> {dst}: {src_room} never imports {dst_room}")
            elif layer_of(dst_room) > layer_of(src_room):
                out.append(f"{src} -> {dst}: upward import ({src_room} is below {dst_room})")
            elif layer_of(dst_room) == layer_of(src_room):
                out.append(f"{src} -> {dst}: {src_room} and {dst_room} are independent rooms of one layer")
    for cycle in find_cycles(graph):
        out.append(f"import cycle: {' <-> '.join(cycle)}")
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    problems = violations(args[0] if args else Path(__file__).resolve().parents[1])
    for line in problems:
        print(line)
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
