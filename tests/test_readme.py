"""The README's examples run as written."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_readme_starts_with_the_two_commands():
    first = blocks("bash")[0].splitlines()
    assert first[0].startswith("./run demo") and first[1].startswith("./run test")
    ci = (ROOT / ".ci" / "run").read_text()
    assert "./run test" in ci


def test_readme_check_commands_run_with_the_documented_exit_status():
    lines = [ln for b in blocks("bash") for ln in b.splitlines() if ln.startswith(".venv/bin/tscbench check")]
    assert lines
    for line in lines:
        cmd = line.split("#")[0].split()[1:]  # drop .venv/bin/tscbench, keep its arguments
        proc = subprocess.run([sys.executable, "-m", "tscbench", *cmd], cwd=ROOT, capture_output=True, text=True,
                              timeout=120)
        expected = 1 if "no_rejoin" in line else 0
        assert proc.returncode == expected, (line, proc.stdout, proc.stderr)


def test_readme_python_examples_run():
    for code in blocks("python"):
        proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, (code, proc.stderr[-2000:])
