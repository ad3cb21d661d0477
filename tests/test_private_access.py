"""No test reads a private name of another module (issue 23): the check, over ``tests/*.py``.

A private name is one with a leading underscore (not a dunder). Flagged, from each test file's
syntax tree: ``from M import _name`` of a module of this repository (the packages, the scripts,
the examples, another test file or test helper), and ``X._name`` (also ``X.y._name``) where ``X``
is a name that file bound by importing such a module or one of its objects. Not flagged: a file's
own private helpers, and attributes of instances (``env.core._lean``: a practical check reads the
names a file imports, not what the objects it builds hold).

``KNOWN`` lists the readings left, each with the module that still has to give it a public name;
the list only shrinks: a new reading fails, and so does a listed one that is gone.
"""

from __future__ import annotations

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
OURS = {"tsc_core", "scenarios", "agents", "bench", "tscbench", "scripts", "examples",
        *(p.stem for p in TESTS.glob("*.py"))}

#: (test file, what it reads) -> who owes the public name. Empty since stop 32 (the last twelve
#: readings, in bench/falsify, bench/report, tsc_core/robust* and tests/reference.py, got public names).
KNOWN: dict[tuple[str, str], str] = {}  # every reading has a public name since stop 32


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _ours(module: str | None) -> bool:
    return bool(module) and module.split(".")[0] in OURS


def private_readings(path: Path) -> set[str]:
    """What ``path`` reads of other modules' private names (see the module docstring)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found, bound = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and _ours(node.module):
            for a in node.names:
                if _private(a.name):
                    found.add(f"from {node.module} import {a.name}")
                bound.add(a.asname or a.name)
        elif isinstance(node, ast.Import):
            bound.update(a.asname or a.name.split(".")[0] for a in node.names if _ours(a.name))
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr):
            base, chain = node.value, []
            while isinstance(base, ast.Attribute):
                chain.append(base.attr)
                base = base.value
            if isinstance(base, ast.Name) and base.id in bound:
                found.add(".".join([base.id, *reversed(chain), node.attr]))
    return found


def test_the_check_sees_both_forms(tmp_path):
    f = tmp_path / "test_x.py"
    f.write_text("import numpy as np\nimport scenarios.lean as L\nfrom bench.run import _x, y\n"
                 "from tsc_core import robust\n\ndef _mine():\n    return 1\n\n"
                 "def test():\n    L._a, y._b, robust.plan, np._c, _mine(), L.__doc__\n")
    assert private_readings(f) == {"from bench.run import _x", "L._a", "y._b"}


def test_no_test_reads_a_private_name_of_another_module():
    found = {(p.name, r) for p in sorted(TESTS.glob("*.py")) for r in private_readings(p)}
    assert sorted(found - KNOWN.keys()) == [], "a test reads another module's private name: give it a public one"
    assert sorted(KNOWN.keys() - found) == [], "fixed: remove it from KNOWN"
