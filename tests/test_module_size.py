"""Every module of the tree is small and opens with a docstring that says what it owns.

One check over all ``*.py`` under the packages and ``scripts/`` (it replaces two hand-picked
lists of split modules). ``MAX_LINES`` is the limit that holds for the whole tree today. Issue 23's
target is 500 lines: ``tsc_core`` meets it (``TSC_CORE_MAX_LINES``, its own check below) but for the
two robustness modules another change is splitting (``WAITING``). When this check was added every
other module of the tree was under 500 lines too; the tree-wide limit drops to 500 once that holds
after the robustness split.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TREE = ("tsc_core", "scenarios", "agents", "bench", "tscbench", "scripts")
MAX_LINES = 650
#: Issue 23's target, checked for tsc_core (the language must stay readable module by module).
TSC_CORE_MAX_LINES = 500
#: tsc_core modules over the target that are being split elsewhere (issue 26); held to MAX_LINES.
WAITING = {"tsc_core/robust.py", "tsc_core/robust_online.py"}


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


def test_tsc_core_modules_meet_the_500_line_target():
    over = {}
    for p in (ROOT / "tsc_core").rglob("*.py"):
        rel = p.relative_to(ROOT).as_posix()
        n = len(p.read_text(encoding="utf-8").splitlines())
        if n > TSC_CORE_MAX_LINES and rel not in WAITING:
            over[rel] = n
    assert over == {}, f"over {TSC_CORE_MAX_LINES} lines (split along a seam): {over}"
