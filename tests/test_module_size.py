"""Every module of the tree is small and opens with a docstring that says what it owns.

One check over all ``*.py`` under the packages and ``scripts/`` (it replaces two hand-picked
lists of split modules). ``MAX_LINES`` is issue 23's target, 500 lines, which the whole tree meets
since stop 31 (the robustness modules were the last to be split).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TREE = ("tsc_core", "scenarios", "agents", "bench", "tscbench", "scripts")
MAX_LINES = 500


def _modules() -> list[Path]:
    return sorted(p for d in TREE for p in (ROOT / d).rglob("*.py") if "__pycache__" not in p.parts)


def test_the_tree_is_found():
    mods = _modules()
    assert len(mods) > 100
    assert ROOT / "scenarios" / "base.py" in mods and ROOT / "scripts" / "bench_env.py" in mods


@pytest.mark.parametrize("path", [str(p.relative_to(ROOT)) for p in _modules()])
def test_module_is_small_and_says_what_it_owns(path):
    text = (ROOT / path).read_text(encoding="utf-8")
    n = len(text.splitlines())
    assert n <= MAX_LINES, f"{path}: {n} lines (at most {MAX_LINES}; split it along a seam)"
    doc = ast.get_docstring(ast.parse(text))
    assert doc and len(doc) >= 80 and len(doc.splitlines()[0]) > 20, f"{path}: no opening docstring that says what it owns"
