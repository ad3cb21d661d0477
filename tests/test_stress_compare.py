"""scripts/stress_compare.py: stress.json results side by side (the docs' ablation table)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

from bench.stress import run_stress

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("stress_compare", ROOT / "scripts" / "stress_compare.py")
sc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sc)


def test_compare_lines_up_rows_and_refuses_different_suites(tmp_path, capsys):
    beh = ["brake6_twice", "random_actions"]
    a = run_stress("zipper_v1", agents="builtin", episodes=1, seed=5, out=tmp_path / "a", behaviours=beh)
    b = run_stress("zipper_v1", episodes=1, seed=5, out=tmp_path / "b", behaviours=beh, shield="off")
    assert sc.main([f"scripted={tmp_path / 'a' / 'stress.json'}", f"alone={tmp_path / 'b' / 'stress.json'}"]) == 0
    text = capsys.readouterr().out
    head, rule, *rows = text.split("\n\n")[0].splitlines()
    assert head == "| behaviour | scripted | alone |"
    assert [r.split(" | ")[0] for r in rows] == ["| `brake6_twice`", "| `random_actions`", "| **total**"]
    for name, row in zip(beh, rows):
        r = b["behaviours"][name]
        assert row.split(" | ")[2].rstrip(" |") == (f"{r['collisions_by_traffic']} / {r['phantom_stops_total']} / "
                                                    f"{r['near_misses']} / {r['compliant']}")
    assert "- alone: " in text and "shield off" in text and "- scripted: " in text
    assert a["meta"]["shield"] == "declared"

    run_stress("zipper_v1", agents="builtin", episodes=1, seed=6, out=tmp_path / "c", behaviours=beh)
    assert sc.main([f"x={tmp_path / 'a' / 'stress.json'}", f"y={tmp_path / 'c' / 'stress.json'}"]) == 2
    assert "y: meta.seed 6 differs from x's 5" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text(json.dumps({"schema": "other"}))
    assert sc.main([f"z={tmp_path / 'bad.json'}"]) == 2
    assert "bad.json: schema 'other'" in capsys.readouterr().err
    assert sc.main(["nolabel"]) == 2
    assert "expected LABEL=PATH" in capsys.readouterr().err
