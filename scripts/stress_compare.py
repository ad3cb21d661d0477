"""Several ``tscbench stress`` results side by side, as one Markdown table (docs/results.md).

    .venv/bin/python scripts/stress_compare.py shipped=runs/stress-reactive/stress.json \\
        "policy alone=runs/stress-noshield/stress.json" [LABEL=PATH ...]

One row per behaviour, one column per result; each cell is
``traffic-caused collisions / phantom stops / near misses / B compliant``, the last row the totals,
followed by who caused the traffic's collisions and the runs' wall times. The results must be of
the same scenario, behaviours, episodes and seeds (else exit 2 with the file that differs).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _load(spec: str) -> tuple[str, dict]:
    label, sep, path = spec.partition("=")
    if not sep or not label or not path:
        raise ValueError(f"{spec!r}: expected LABEL=PATH/stress.json")
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read a stress.json ({exc})") from None
    if doc.get("schema") != "tscbench-stress/1":
        raise ValueError(f"{path}: schema {doc.get('schema')!r}, expected 'tscbench-stress/1'")
    return label, doc


def _cell(r: dict) -> str:
    return f"{r['collisions_by_traffic']} / {r['phantom_stops_total']} / {r['near_misses']} / {r['compliant']}"


def compare(results: list[tuple[str, dict]]) -> str:
    first_label, first = results[0]
    key = ("scenario", "behaviours", "episodes", "seed")
    for label, doc in results[1:]:
        for k in key:
            if doc["meta"][k] != first["meta"][k]:
                raise ValueError(f"{label}: meta.{k} {doc['meta'][k]!r} differs from {first_label}'s {first['meta'][k]!r}")
    lines = ["| behaviour | " + " | ".join(lbl for lbl, _ in results) + " |",
             "| --- |" + " --- |" * len(results)]
    for name in first["meta"]["behaviours"]:
        lines.append(f"| `{name}` | " + " | ".join(_cell(d["behaviours"][name]) for _, d in results) + " |")
    lines.append("| **total** | " + " | ".join(f"**{_cell(d['totals'])}**" for _, d in results) + " |")
    out = ["\n".join(lines), ""]
    for label, doc in results:
        by: dict[str, int] = {}
        for r in doc["behaviours"].values():
            for role, n in r["collisions_caused_by"].items():
                by[role] = by.get(role, 0) + n
        blame = ", ".join(f"{role} {n}" for role, n in sorted(by.items())) or "none"
        out.append(f"- {label}: collisions caused by {blame}; exit {doc['exit_status']}; "
                   f"wall {doc['run']['wall_s'] / 60:.1f} min (workers {doc['run']['workers']}); "
                   f"shield {doc['meta'].get('shield', 'declared')}; traffic "
                   + ", ".join(f"{r} {t}" for r, t in doc["meta"]["traffic"].items()))
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", nargs="+", metavar="LABEL=PATH", help="a label and a stress.json")
    args = ap.parse_args(argv)
    try:
        print(compare([_load(s) for s in args.results]))
    except ValueError as exc:
        print(f"stress_compare: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
