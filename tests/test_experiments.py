"""The scripts in experiments/ (behind docs/results.md) and scripts/ (tools) run as documented.

Each runs from the repository root, and from any other working directory, with no ``sys.path``
set-up (the package is installed editable; scripts/anchors.py is the benchmarks' sibling helper,
found because a script's own folder comes first on ``sys.path``); every ``experiments/`` or
``scripts/`` file a document names exists.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = sorted((ROOT / "experiments").glob("*.py"))
SCRIPTS = sorted((ROOT / "scripts").glob("*.py"))
PATH_SETUP = re.compile(r"sys\.path\s*(\.|\[|\+?=)|PYTHONPATH")
DOCS = [ROOT / "README.md", ROOT / "experiments" / "README.md", *sorted((ROOT / "docs").glob("*.md")),
        *sorted((ROOT / "examples").rglob("*.md"))]


def test_the_documented_experiments_exist():
    names = {p.name for p in EXPERIMENTS}
    assert {"paper_reward_gap.py", "zipper_returns.py", "traffic_eval.py"} <= names
    results = (ROOT / "docs" / "results.md").read_text()
    for name in ("paper_reward_gap.py", "zipper_returns.py", "traffic_eval.py"):
        assert f"experiments/{name}" in results and f"scripts/{name}" not in results


def test_every_script_a_document_names_exists():
    named = set()
    for doc in DOCS:
        named |= set(re.findall(r"\b((?:scripts|experiments)/[A-Za-z0-9_]+\.py)\b", doc.read_text(encoding="utf-8")))
    assert "scripts/bench_env.py" in named and "experiments/traffic_eval.py" in named
    assert sorted(n for n in named if not (ROOT / n).exists()) == []


@pytest.mark.parametrize("script", EXPERIMENTS + SCRIPTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_runs_from_the_root_without_path_tricks(script):
    assert not PATH_SETUP.search(script.read_text())  # no sys.path.insert / append / assignment, no PYTHONPATH
    res = subprocess.run([sys.executable, str(script.relative_to(ROOT)), "--help"], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "usage:" in res.stdout


@pytest.mark.parametrize("name", ["bench_env.py", "bench_monitor.py"])
def test_the_anchor_users_run_from_another_directory(name, tmp_path):
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / name), "--help"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "usage:" in res.stdout
