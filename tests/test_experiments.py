"""The experiment scripts behind docs/results.md run from the repository root as documented."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "experiments").glob("*.py"))


def test_the_documented_experiments_exist():
    names = {p.name for p in SCRIPTS}
    assert {"paper_reward_gap.py", "zipper_returns.py"} <= names
    results = (ROOT / "docs" / "results.md").read_text()
    for name in ("paper_reward_gap.py", "zipper_returns.py"):
        assert f"experiments/{name}" in results and f"scripts/{name}" not in results


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_experiment_runs_from_the_root_without_path_tricks(script):
    assert "sys.path" not in script.read_text()
    res = subprocess.run([sys.executable, str(script.relative_to(ROOT)), "--help"], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "usage:" in res.stdout
