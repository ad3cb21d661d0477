"""Every import of a repository module names a module and a name that exist (read statically).

Issue 23 moved ``tsc_core``'s modules into rooms without shims, so an import of an old flat path
(``from tsc_core.monitor import ...``) fails only when it runs: a lazy import inside a function
fails in the one test, or the one command, that reaches it. This check reads every ``*.py`` of the
packages, the scripts, the experiments, the examples and the tests with :mod:`ast` (nothing is
imported) and resolves each absolute ``import P`` and ``from P import n`` whose top package is one
of the repository's: ``P`` must be a module file or a package, and ``n`` a submodule of it or a
name its top level binds (a definition, an assignment, an import). Relative imports inside a
package are resolved the same way.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("tsc_core", "scenarios", "agents", "bench", "tscbench")
TREES = (*PACKAGES, "scripts", "experiments", "examples", "tests")


def _file(module: str) -> Path | None:
    base = ROOT.joinpath(*module.split("."))
    for p in (base.with_suffix(".py"), base / "__init__.py"):
        if p.is_file():
            return p
    return None


@cache
def _top_names(path: Path) -> frozenset[str] | None:
    """The names ``path``'s top level binds (None: it has a module ``__getattr__``, anything goes)."""
    names: set[str] = set()

    def walk(body):
        for node in body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                for t in targets:
                    names.update(n.id for n in ast.walk(t) if isinstance(n, ast.Name))
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                names.update((a.asname or a.name).split(".")[0] for a in node.names)
            elif isinstance(node, (ast.If, ast.Try, ast.With)):
                walk(node.body)
                walk(getattr(node, "orelse", []))
                walk(getattr(node, "finalbody", []))
                for h in getattr(node, "handlers", []):
                    walk(h.body)

    tree = ast.parse(path.read_text(encoding="utf-8"))
    walk(tree.body)
    return None if "__getattr__" in names else frozenset(names)


def _problems(path: Path, rel: Path | None = None) -> list[str]:
    rel = path.relative_to(ROOT) if rel is None else rel
    parts = list(rel.with_suffix("").parts)
    package = ".".join(parts[:-1]) if parts[0] in PACKAGES else None
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] in PACKAGES and _file(a.name) is None:
                    out.append(f"{rel}:{node.lineno}: no module {a.name}")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                if package is None:
                    continue
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(up + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module.split(".")[0] not in PACKAGES:
                continue
            where = _file(module)
            if where is None:
                out.append(f"{rel}:{node.lineno}: no module {module}")
                continue
            names = _top_names(where)
            for a in node.names:
                if a.name == "*" or names is None or a.name in names or _file(f"{module}.{a.name}"):
                    continue
                out.append(f"{rel}:{node.lineno}: {module} has no {a.name}")
    return out


def test_the_check_sees_a_missing_module_and_a_missing_name(tmp_path):
    f = ROOT / "tests" / "golden_outputs.py"  # a real file: its imports resolve
    assert _problems(f) == []
    bad = tmp_path / "x.py"
    bad.write_text("from tsc_core.monitor import check_trace\nfrom tsc_core import chartfile, load\n"
                   "import bench.nothing_here\nfrom tsc_core.semantics.monitor import check_trace, nope\n")
    assert [p.split(": ", 1)[1] for p in _problems(bad, Path("tests/x.py"))] == [
        "no module tsc_core.monitor", "tsc_core has no chartfile", "no module bench.nothing_here",
        "tsc_core.semantics.monitor has no nope"]


def test_every_import_of_a_repository_module_resolves():
    files = sorted(p for d in TREES for p in (ROOT / d).rglob("*.py") if "__pycache__" not in p.parts)
    assert len(files) > 250
    assert [p for f in files for p in _problems(f)] == []
