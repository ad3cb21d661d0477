"""Import circles: the static import graph of the repository's packages and its strongly connected
components.

Reads every module of ``tsc_core``, ``scenarios``, ``agents``, ``bench`` and ``tscbench`` with :mod:`ast`
(nothing is imported or run) and draws an edge ``a -> b`` for every ``import b`` /
``from b import ...`` in ``a`` that names a module of these packages, wherever it stands: at module
level, inside a function (a lazy import), in a module ``__getattr__`` or under
``if TYPE_CHECKING:``. ``from p import x`` points at the module ``p.x`` where that is a module,
else at ``p``; the implicit import of a parent package is not an edge. Each component of more than
one module is an import circle: a group of modules none of which can be understood, tested or
moved without the others.

    .venv/bin/python scripts/import_cycles.py              # every circle, with the edges inside it
    .venv/bin/python scripts/import_cycles.py --top-level  # only imports that run at import time
    .venv/bin/python scripts/import_cycles.py --json       # the components as one JSON list

``--top-level`` keeps only module-level imports outside ``if TYPE_CHECKING:`` (the circles that
make the import order matter). Exit status 0 whether or not circles exist (``tests/test_import_cycles.py``
holds the list of known ones).
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("tsc_core", "scenarios", "agents", "bench", "tscbench")

__all__ = ["components", "import_graph", "module_names"]


def module_names(root: Path = ROOT, packages: Iterable[str] = PACKAGES) -> dict[str, Path]:
    """Dotted module name -> file, for every ``*.py`` of the packages (a package is its ``__init__``)."""
    out = {}
    for pkg in packages:
        for p in sorted((root / pkg).rglob("*.py")):
            if "__pycache__" in p.parts:
                continue
            parts = list(p.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = p
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.Module) -> list[tuple[ast.stmt, bool]]:
    """Every import statement with whether it runs at import time (module level, not TYPE_CHECKING)."""
    found: list[tuple[ast.stmt, bool]] = []

    def walk(nodes: Iterable[ast.stmt], top: bool) -> None:
        for node in nodes:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                found.append((node, top))
            elif isinstance(node, ast.If):
                walk(node.body, top and not _is_type_checking(node.test))
                walk(node.orelse, top)
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                # a class body runs at import time, a function body only when called
                walk(node.body, top and isinstance(node, ast.ClassDef))
            else:  # for, while, with, try (and its handlers), match: their blocks run as the statement does
                blocks = [getattr(node, f, None) for f in ("body", "orelse", "finalbody")]
                blocks += [h.body for h in getattr(node, "handlers", [])]
                blocks += [c.body for c in getattr(node, "cases", [])]
                for block in blocks:
                    if isinstance(block, list):
                        walk(block, top)

    walk(tree.body, True)
    return found


def import_graph(modules: Mapping[str, Path], top_level_only: bool = False) -> dict[str, set[str]]:
    """Module -> the modules of ``modules`` it imports (see the module docstring for the rules)."""
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        is_pkg = path.name == "__init__.py"
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node, top in _imports(tree):
            if top_level_only and not top:
                continue
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                if node.level:
                    base = name.split(".") if is_pkg else name.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                for a in node.names:
                    sub = f"{mod}.{a.name}"
                    targets.append(sub if sub in modules else mod)
            for t in targets:
                while t and t not in modules:  # import a.b.c of a non-module attribute: its module
                    t = t.rpartition(".")[0]
                if t and t != name:
                    graph[name].add(t)
    return graph


def components(graph: Mapping[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module, each sorted, largest first
    (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    u = work[-1][0]
                    low[u] = min(low[u], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return sorted(out, key=lambda c: (-len(c), c))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--top-level", action="store_true", help="only imports that run at import time")
    ap.add_argument("--json", action="store_true", help="print the components as one JSON list")
    args = ap.parse_args(argv)
    mods = module_names()
    graph = import_graph(mods, top_level_only=args.top_level)
    comps = components(graph)
    if args.json:
        print(json.dumps(comps))
        return 0
    n_edges = sum(len(v) for v in graph.values())
    kind = "import-time imports" if args.top_level else "all imports (lazy and TYPE_CHECKING included)"
    print(f"{len(mods)} modules, {n_edges} edges ({kind}): {len(comps)} circle(s)")
    for comp in comps:
        members = set(comp)
        print(f"- {len(comp)} modules: {', '.join(comp)}")
        for a in comp:
            inside = sorted(graph[a] & members)
            print(f"    {a} -> {', '.join(inside)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
