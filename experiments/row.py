"""One results row per checkpoint folder from the files experiments/recipes/snap_eval.sh and more_eval.sh
wrote next to it: test rule / script (100, bench spawn), stress caused-by-A/C / phantom stops, training mix
phantom stops / collision worlds, B stopping early for good: collision worlds, standing B / A: collisions,
and where experiments/recipes/ood_eval.sh ran: the stress suite with the shield (caused by A/C / phantom) and the
Bs never seen (example controller / late / cut_in: compliant episodes of 10, then the traffic's collisions,
near misses, phantom stops and invalid episodes over the 30). The second column is the step of the
policy the row measures: the trainer's kept policy (``eval.json``'s ``selected_at_step``) for a run
folder, the folder's name for a snapshot (``runs/X/snapshots/STEP``); stop 36 found kept policies far
before the end of their runs.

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
    shield = _stress(d / "stress_shield.txt")
    ood = _ood(d)
    return f"| {folder} | {kept_step(d)} | {test} | {stress} | {mix} | {early} | {stand} | {shield} | {ood} |"


def kept_step(d: Path) -> str:
    """The step of the policy in ``d``: a snapshot's folder name, or the run's ``selected_at_step``."""
    if d.parent.name == "snapshots" and d.name.isdigit():
        return d.name
    if (d / "eval.json").exists():
        step = json.loads((d / "eval.json").read_text()).get("selected_at_step")
        return "?" if step is None else str(step)
    return "?"


def _stress(path: Path) -> str:
    if not path.exists():
        return "-"
    m = re.search(r"^total\s+\d+\s+\d+\s+(\d+)\s+\d+\s+(\d+)", path.read_text(), re.M)
    return f"{m.group(1)} / {m.group(2)}" if m else "?"


def _ood(d: Path) -> str:
    """example / late / cut_in compliant episodes; the traffic's collisions, near misses, phantom stops, invalid."""
    parts, coll, near, phantom, invalid = [], 0, 0, 0, 0
    for name in ("example", "late", "cut_in"):
        f = d / f"ood_{name}" / "report.json"
        if not f.exists():
            return "-"
        s = json.loads(f.read_text())["summary"]
        parts.append(str(s["compliant"]))
        coll += sum(s["collisions_caused_by"].get(r, 0) for r in ("a", "c"))
        near += s["near_misses"]
        phantom += sum(s["phantom_stops"].values())
        invalid += s["invalid"]
    return f"{' / '.join(parts)}; {coll}, {near}, {phantom}, {invalid}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", help="checkpoint folders evaluated by snap_eval.sh and more_eval.sh")
    args = ap.parse_args(argv)
    print("| run | policy at step | test rule / script | stress: by A/C / phantom | mix: phantom / coll worlds | early stop: coll worlds"
          " | standing B / A | stress with shield | unseen Bs: compliant (ex / late / cut_in); coll, near, phantom, invalid |")
    for f in args.folders:
        print(row(f))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
