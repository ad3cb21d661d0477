"""How the traffic behaved in ``tscbench run`` reports (issue 22 item 4): per report, the episodes,
the share the rule held (valid episodes), the invalid ones (the traffic at fault) by reason, the
episodes with a phantom stop (bench.validity) of a car other than the role under test, and per
chart the share of episodes whose final verdict was not ``violated``.

    .venv/bin/python scripts/traffic_charts.py /tmp/run_adv/report.json /tmp/run_shipped/report.json

Prints a Markdown table, one row per report.
"""

from __future__ import annotations

import argparse
import json

CHARTS = ("zipper_safe_a", "zipper_safe_c", "zipper_a_own", "zipper_c_own", "zipper_script", "zipper_flow_a",
          "zipper_flow_c")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("reports", nargs="+", help="report.json files of tscbench run")
    ap.add_argument("--charts", default=",".join(CHARTS), help="the charts to count (comma-separated)")
    args = ap.parse_args()
    charts = args.charts.split(",")
    print("| report | episodes | invalid (traffic at fault) | rule held (valid episodes) | phantom stop of the traffic | "
          + " | ".join(f"{c} not violated" for c in charts) + " |")
    print("|---|---|---|---|---|" + "---|" * len(charts))
    for path in args.reports:
        doc = json.load(open(path, encoding="utf-8"))
        eps = doc["episodes"]
        n = len(eps)
        invalid = [e for e in eps if e["invalid"]]
        reasons: dict[str, int] = {}
        for e in invalid:
            for r in e["invalid_reasons"]:
                key = f"{r.get('kind')} by {r.get('caused_by')}"
                reasons[key] = reasons.get(key, 0) + 1
        valid = [e for e in eps if not e["invalid"]]
        held = sum(all(e["charts"][c]["verdict"] != "violated" for c in e["rule_charts"]) for e in valid)
        stops = sum(any(p.get("entity") != doc["meta"].get("role") for p in e["phantom_stops"]) for e in eps)
        cells = []
        for c in charts:
            k = sum(e["charts"].get(c, {}).get("verdict") not in (None, "violated") for e in eps)
            cells.append(f"{k}/{n}")
        why = ", ".join(f"{k} {v}" for k, v in sorted(reasons.items()))
        print(f"| {path} | {n} | {len(invalid)}{' (' + why + ')' if why else ''} | {held}/{len(valid)} | {stops}/{n} | "
              + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
