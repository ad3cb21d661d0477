"""``tscbench check``: exit codes, messages, ``--json``, and that it never imports torch."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tsc_core import write_csv
from tscbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
T = np.arange(8) * 0.5
PROPER = {  # a proper overtake (see test_hand_traces): A A B B C C D E
    "ego.x": np.array([0, 30, 60, 90, 110, 140, 160, 180], float),
    "ego.y": np.array([-2, -2, 1, 2, 2, 1, -2, -2], float),
    "other.x": np.full(8, 100.0),
}
RIGHT = {**PROPER, "ego.y": np.full(8, -2.0)}  # passes on the right lane: violated at sample 4


@pytest.fixture
def files(tmp_path):
    good, bad = tmp_path / "good.csv", tmp_path / "bad.csv"
    write_csv(good, T, PROPER)
    write_csv(bad, T, RIGHT)
    return tmp_path, str(good), str(bad)


def test_satisfied_exit_0(files, capsys):
    _, good, _ = files
    assert main(["check", "overtaking", good]) == 0
    out = capsys.readouterr().out
    assert "satisfied" in out and "A[0,1)" in out


def test_violated_exit_1(files, capsys):
    _, good, bad = files
    assert main(["check", "overtaking", good, bad]) == 1
    out = capsys.readouterr().out
    assert "violated" in out and "2 s" in out  # first violation at t = 2 s (sample 4)


def test_json_lines(files, capsys):
    _, good, bad = files
    chart = str(ROOT / "tsc_core" / "charts" / "overtaking.yaml")
    assert main(["check", chart, good, bad, "--json"]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    rows = [json.loads(line) for line in lines]
    assert len(rows) == 2
    for row in rows:
        assert {"trace", "chart", "verdict", "robustness", "segments"} <= set(row)
    assert [r["verdict"] for r in rows] == ["satisfied", "violated"]
    assert rows[0]["trace"] == good and rows[0]["chart"] == "overtaking"
    assert [s["node"] for s in rows[0]["segments"]] == list("ABCDE")
    assert rows[0]["robustness"] > 0 > rows[1]["robustness"]
    assert rows[1]["first_violation"] == 2.0


def test_missing_column_exit_2(files, capsys):
    tmp, _, _ = files
    p = tmp / "short.csv"
    write_csv(p, T, {"ego.x": PROPER["ego.x"], "ego.y": PROPER["ego.y"]})
    assert main(["check", "overtaking", str(p)]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and "other.x" in err and "Traceback" not in err


def test_non_numeric_cell_exit_2(files, capsys):
    tmp, good, _ = files
    p = tmp / "text.csv"
    lines = Path(good).read_text().splitlines()
    lines[3] = lines[3].replace(lines[3].split(",")[2], "fast", 1)
    p.write_text("\n".join(lines) + "\n")
    assert main(["check", "overtaking", str(p)]) == 2
    err = capsys.readouterr().err
    assert f"{p}:4" in err and "'fast' is not a number" in err and "Traceback" not in err


def test_bad_chart_file_exit_2(files, capsys):
    tmp, good, _ = files
    chart = tmp / "bad.yaml"
    text = (ROOT / "tsc_core" / "charts" / "overtaking.yaml").read_text()
    chart.write_text(text.replace("left_lane.y_min < ego.y < left_lane.y_max", "left_lane.y_min < bus.y"))
    assert main(["check", str(chart), good]) == 2
    err = capsys.readouterr().err
    assert f"{chart}:18:" in err and "chart.seq[2].view" in err and "'bus'" in err and "Traceback" not in err


def test_missing_chart_exit_2(files, capsys):
    _, good, _ = files
    assert main(["check", "no/such/chart.yaml", good]) == 2
    assert "no/such/chart.yaml" in capsys.readouterr().err


def _run(*args, code=None):
    cmd = [sys.executable, "-m", "tscbench", *args] if code is None else [sys.executable, "-c", code]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_subprocess_exit_codes(files):
    tmp, good, bad = files
    assert _run("check", "overtaking", good).returncode == 0
    r = _run("check", "overtaking", bad, "--json")
    assert r.returncode == 1 and json.loads(r.stdout.splitlines()[0])["verdict"] == "violated"
    p = tmp / "short.csv"
    write_csv(p, T, {"ego.x": PROPER["ego.x"]})
    r = _run("check", "overtaking", str(p))
    assert r.returncode == 2 and str(p) in r.stderr and "Traceback" not in r.stderr


def test_check_never_imports_torch(files):
    _, good, _ = files
    code = (
        "import sys, tscbench.cli; "
        f"rc = tscbench.cli.main(['check', 'overtaking', {good!r}, '--json']); "
        "print(rc, 'torch' in sys.modules)"
    )
    r = _run(code=code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "0 False"


def test_json_writes_an_infinite_robustness_as_null_with_the_reason(tmp_path, capsys):
    """A node whose duration bound (100 s) no 4 s trace can meet fails at every robustness
    threshold, robustness -inf: --json writes it as ``null`` with ``robustness_nonfinite`` and the
    reason (tsc_core.io.strictjson), never "-inf" or ``-Infinity`` (issue 25, item 3)."""
    from tsc_core.io.strictjson import CHART_NOTES, loads_strict, number

    chart = tmp_path / "never.yaml"
    chart.write_text("name: never\nentities: {ego: vehicle}\nchart: {node: L, view: ego.x >= 0, min_duration: 100}\n")
    trace = tmp_path / "t.csv"
    write_csv(trace, T, PROPER)
    assert main(["check", str(chart), str(trace), "--json"]) == 1
    text = capsys.readouterr().out.strip()
    assert "Infinity" not in text and '"-inf"' not in text.replace('_nonfinite": "-inf"', "")
    row = loads_strict(text)
    assert row["verdict"] == "violated"
    assert row["robustness"] is None and row["robustness_nonfinite"] == "-inf"
    assert row["robustness_note"] == CHART_NOTES["robustness"]["-inf"]
    assert number(row, "robustness") == float("-inf")
