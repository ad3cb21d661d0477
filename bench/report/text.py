"""The bench report as plain text for the terminal: one row per episode, the totals, the result line.

:func:`format_summary_table` prints (after the traffic warnings of :mod:`bench.validity`) a
table of the episodes (only those not compliant when there are more than ``max_rows``) with each
rule chart's verdict, the first violation (time, chart, failed nodes; an event rule or the
invalidating event when that came first), faults, clipped steps and the minimum gap; then a
"why:" line per violated rule chart (the explanation of :mod:`tsc_core.evaluation.explain`), the compliance
rate with its 95 % Wilson interval, the verdict counts, events, the role under test's returns
per reward term (:mod:`bench.report.returns`), and the result with its exit
status. The helpers that pick the first violation and its explanation are shared with the HTML
page (:mod:`bench.report.page`).

Standard library only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from bench.report.episode import VERDICTS, EpisodeRecord
from bench.report.format import first_event_violation as _first_event_violation
from bench.report.format import first_violation as _first_violation
from bench.report.format import fnum as _fnum
from bench.report.format import short as _short
from bench.report.format import why_line as _why
from bench.report.summary import _as_json_episodes
from tsc_core.io.exitstatus import EXIT_FAULT, EXIT_INVALID, EXIT_OK, EXIT_VIOLATED

__all__ = ["RESULT_WORDS", "format_cell_table", "format_summary_table"]

#: The result line's word for each exit status a bench run can end with (:mod:`tsc_core.io.exitstatus`).
RESULT_WORDS = {
    EXIT_OK: "PASS",
    EXIT_VIOLATED: "FAIL (rule chart violated)",
    EXIT_FAULT: "FAULT (controller faulted)",
    EXIT_INVALID: "INVALID (the traffic spoiled episodes; no valid episode violated)",
}


def format_summary_table(summary: Mapping, records: Sequence[EpisodeRecord | Mapping], max_rows: int = 50) -> str:
    """The terminal summary: one row per episode (if more than ``max_rows``, only those not
    compliant, up to ``max_rows``), then the totals with the 95 % Wilson interval."""
    eps = _as_json_episodes(records)
    rule = list(summary["rule_charts"])
    shown = eps
    note = None
    if len(eps) > max_rows:
        bad = [e for e in eps if not e["compliant"]]
        shown = bad[:max_rows]
        note = f"({len(eps) - len(shown)} of {len(eps)} episodes not listed"
        note += ", all compliant)" if len(bad) <= max_rows else f"; {len(bad) - len(shown)} of them not compliant)"
    script = [c for c in summary.get("script_charts", []) if c not in rule]
    head = ["ep", "seed", "outcome"] + rule + [f"{c} (script)" for c in script] + [
        "first violation", "faults", "clipped", "min gap [m]"]
    rows = []
    for e in shown:
        fv = _first_violation(e)
        fv_s = "-" if fv is None else f"{fv[0]:.2f} s {fv[1]}" + (f": {', '.join(fv[2])}" if fv[2] else "")
        if fv is not None and e["charts"][fv[1]]["first_violation"] is None:
            fv_s += " (at the end)"
        ev_v = _first_event_violation(e)
        if ev_v is not None and (fv is None or ev_v["t"] <= fv[0]):
            fv_s = f"{ev_v['t']:.2f} s {ev_v['rule']} ({ev_v['caused_by']})"
        if e.get("outcome") == "invalid":
            r0 = e["invalid_reasons"][0]
            fv_s = f"invalid: {r0['caused_by']} {r0['rule']} at {r0['t']:.2f} s"
        faults = "-" if not e["faults"] else f"{len(e['faults'])} ({e['faults'][0].get('kind', '?')})"
        gap = min((g for g in e["min_gaps"].values() if not isinstance(g, str)), default=None)
        verdicts = [("-" if c not in e["charts"] else e["charts"][c]["verdict"].upper()
                     if e["charts"][c]["verdict"] == "violated" else e["charts"][c]["verdict"]) for c in rule + script]
        rows.append([str(e["episode"]), str(e["seed"]), e.get("outcome", "-")] + verdicts
                    + [fv_s, faults, str(e["clipped_steps"]), _fnum(gap)])
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(head)]
    right = {0, 1, len(head) - 2, len(head) - 1}

    def line(cells: list[str]) -> str:
        return "  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths))).rstrip()

    from bench.validity import traffic_lines

    lines = traffic_lines(summary)
    lines += [line(head), "  ".join("-" * w for w in widths)] + [line(r) for r in rows]
    if note:
        lines.append(note)
    whys = [(e["episode"], c, _why(e, c)) for e in shown for c in rule if e["charts"][c]["verdict"] == "violated"]
    if whys:
        lines.append("")
        lines.append("why:")
        lines += [f"  ep {ep} {c}: {_short(w, 220)}" for ep, c, w in whys if w]
    comp = summary["compliance"]
    lo, hi = comp["ci95"]
    rate = "-" if comp["rate"] is None else f"{100 * comp['rate']:.1f} %"
    lines.append("")
    inv = summary.get("invalid", 0)
    valid = f" of {comp['n']} valid ({inv} invalid, excluded)" if inv else ""
    lines.append(f"episodes {summary['episodes']}   compliant {comp['k']}/{comp['n']}{valid} = {rate} "
                 f"(95 % Wilson CI {100 * lo:.1f}-{100 * hi:.1f} %)")
    for c, v in summary["verdicts"].items():
        tag = " (rule)" if c in rule else (" (script, shown, not judged)" if c in script else "")
        lines.append(f"{c}{tag}: " + ", ".join(f"{k} {v.get(k, 0)}" for k in VERDICTS))
    ev = ", ".join(f"{k} {v}" for k, v in summary["events"].items())
    lines.append(f"faults {summary['faults']} in {summary['faulted']} episode(s)   events: {ev}   "
                 f"clipped steps {summary['clipped_steps']}")
    if "collisions_caused_by" in summary:
        by = ", ".join(f"{r} {n}" for r, n in summary["collisions_caused_by"].items()) or "none"
        ps = ", ".join(f"{r} {n}" for r, n in summary["phantom_stops"].items()) or "none"
        lines.append(f"collisions caused by: {by}   near misses (< 2 m) {summary['near_misses']}   "
                     f"traffic phantom stops: {ps}")
    from bench.report.returns import returns_lines

    role = next((e.get("role_under_test") for e in eps), None)
    lines += returns_lines(summary, role)
    word = RESULT_WORDS[summary["exit_status"]]
    lines.append(f"result: {word}, exit status {summary['exit_status']}")
    return "\n".join(lines)


def format_cell_table(rows: Sequence[Mapping]) -> str:
    """The sweep as text: one row per cell (its parameters, compliance k/n, rate, 95 % Wilson CI)."""
    if not rows:
        return ""
    names = list(rows[0]["params"])
    head = ["cell"] + names + ["episodes", "compliant", "rate", "95 % Wilson CI"]
    body = []
    for r in rows:
        rate = "-" if r["rate"] is None else f"{100 * r['rate']:.1f} %"
        lo, hi = r["ci95"]
        body.append([str(r["cell"])] + [str(r["params"].get(k)) for k in names]
                    + [str(r["episodes"]), f"{r['compliant']}/{r['episodes']}", rate, f"{100 * lo:.1f}-{100 * hi:.1f} %"])
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in [head] + body]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "sweep: one row per cell\n" + "\n".join(lines)
