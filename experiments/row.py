"""One results row per checkpoint folder from the files experiments/recipes/snap_eval.sh and more_eval.sh
wrote next to it: test rule / script (100, bench spawn), stress caused-by-A/C / phantom stops, training mix
phantom stops / collision worlds, B stopping early for good: collision worlds, standing B / A: collisions.

    .venv/bin/python experiments/row.py runs/cwr-s0 runs/cwr-s1 ...
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path


def _grab(path: Path, pattern: str, default: str = "?") -> str:
    if not path.exists():
        return default
    m = re.search(pattern, path.read_text())
    return m.group(1) if m else default


def row(folder: str) -> str:
    d = Path(folder)
    test = "?"
    if (d / "test.json").exists():
        t = json.loads((d / "test.json").read_text())
        test = f"{t['zipper_rule/final_satisfied']} / {t['zipper_script/final_satisfied']}"
    stress = "?"
    if (d / "stress.txt").exists():
        m = re.search(r"^total\s+\d+\s+\d+\s+(\d+)\s+\d+\s+(\d+)", (d / "stress.txt").read_text(), re.M)
        stress = f"{m.group(1)} / {m.group(2)}" if m else "?"
    stops, coll, hit = r"(\d+) phantom stops", r"(\d+) worlds ended in a collision", r"collisions: (\d+) of"
    mix = _grab(d / "mix.txt", stops) + " / " + _grab(d / "mix.txt", coll)
    early = _grab(d / "early.txt", coll)
    stand = _grab(d / "standing.txt", hit) + " / " + _grab(d / "standing_a.txt", hit)
    return f"| {folder} | {test} | {stress} | {mix} | {early} | {stand} |"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", help="checkpoint folders evaluated by snap_eval.sh and more_eval.sh")
    args = ap.parse_args(argv)
    print("| run | test rule / script | stress: by A/C / phantom | mix: phantom / coll worlds | early stop: coll worlds"
          " | standing B / A |")
    for f in args.folders:
        print(row(f))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
