"""No new import circle among the repository's modules (scripts/import_cycles.py, issue 23).

The static import graph (every import, lazy ones and ``TYPE_CHECKING`` ones included) had four
circles at 71b63c1, all of them shims and private helpers left behind by the last split. The
bench's two went with ``bench/`` apart from ``agents/`` and the report in its own package; the two
in ``scenarios`` with ``ControllerSpecError`` in ``scenarios.controllers`` and the PettingZoo env
out of ``scenarios.base``'s lazy names. ``KNOWN`` is empty: a circle that is not within
one of them fails, and so does a circle among the imports that run at import time.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("import_cycles", ROOT / "scripts" / "import_cycles.py")
ic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ic)

#: the circles left (debt of issue 23: only to shrink, never to grow); the bench's two went with
#: the move to ``bench/`` (bench.config under the runner and the reward, the report's shared
#: helpers in bench.report.format, the sweep cells' rows in bench.report.summary)
KNOWN = [
]  # none left


def test_no_new_import_circle():
    mods = ic.module_names()
    assert {"tsc_core.semantics.monitor", "scenarios.base", "bench.run", "tscbench.cli"} <= set(mods)
    found = ic.components(ic.import_graph(mods))
    new = [c for c in found if not any(set(c) <= k for k in KNOWN)]
    assert not new, f"new import circle(s): {new} (scripts/import_cycles.py prints their edges)"


def test_no_circle_among_import_time_imports():
    assert ic.components(ic.import_graph(ic.module_names(), top_level_only=True)) == []


def test_the_finder_sees_lazy_type_checking_and_relative_imports(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text('"""p"""\nfrom .a import A\n')
    (pkg / "a.py").write_text("from typing import TYPE_CHECKING\nA = 1\nif TYPE_CHECKING:\n    from .b import B\n")
    (pkg / "b.py").write_text("def f():\n    from pkg import a\n    return a\nB = 2\n")
    (pkg / "c.py").write_text("import pkg.sub.d\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "d.py").write_text("from .. import c\nfrom ..a import A\n")
    (pkg / "e.py").write_text("from . import b\n")
    mods = ic.module_names(tmp_path, ["pkg"])
    assert set(mods) == {"pkg", "pkg.a", "pkg.b", "pkg.c", "pkg.sub", "pkg.sub.d", "pkg.e"}
    g = ic.import_graph(mods)
    assert g["pkg"] == {"pkg.a"} and g["pkg.a"] == {"pkg.b"} and g["pkg.b"] == {"pkg.a"}
    assert g["pkg.sub.d"] == {"pkg.c", "pkg.a"} and g["pkg.e"] == {"pkg.b"}
    assert ic.components(g) == [["pkg.a", "pkg.b"], ["pkg.c", "pkg.sub.d"]]
    top = ic.import_graph(mods, top_level_only=True)
    assert top["pkg.a"] == set() and top["pkg.b"] == set()
    assert ic.components(top) == [["pkg.c", "pkg.sub.d"]]
