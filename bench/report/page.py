"""``report.html``: one self-contained page (inline CSS, PNG plots as data URIs, chart drawings
as inline SVG; no external reference) that a reviewer reads without the tool.

:func:`render_html` lays out the run (schema, created, meta, params), the summary (a banner with
the result and its exit status, the compliance rate and its 95 % Wilson interval, the verdict
counts per chart, sweep cells, the returns per reward term, faults, events, minimum gaps, the rule charts drawn), a table of
the episodes, then per episode (:func:`episode_html`, the first ``max_detailed_episodes``, those
that do not comply first) the verdict lines, the trajectory, signal and timeline plots (by default
only for the episodes that do not comply: ``plots``), an
animation of the last 10 s for the first :data:`MAX_ANIMATIONS` violated episodes, switching
points, faults, events, near misses, phantom stops and each violated chart drawn with its failed
nodes highlighted.

The page's size does not grow with the number of episodes or cells beyond a bound: the figures
stop at :data:`MAX_FIGURE_BYTES`, the episode table at :data:`MAX_TABLE_EPISODES` rows, the
whole page at :data:`MAX_PAGE_BYTES` (figures drawn in the page's order while they fit), the
detailed episodes at ``max_detailed_episodes``, a large sweep's cells are summarised
(:mod:`bench.report.cells`); the page says what it left out, and ``report.json`` has all of it
(``tests/test_report_scale.py``).

It builds the page from the ``report.json`` document alone (plots from the decimated
trajectory) or, given the records, from the full-rate trajectories. The plots are
:mod:`bench.report.plots`, the explaining parts :mod:`bench.report.html`; the drawings come
from :mod:`tsc_core.drawing.chart` only if it is importable.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from bench.report.episode import VERDICTS, EpisodeRecord, _cause_nodes
from bench.report.figures import NO_ANIMATION as _NO_ANIMATION
from bench.report.figures import NO_PLOTS as _NO_PLOTS
from bench.report.figures import SharedFigures, _animation_html, _plots_html
from bench.report.format import badge as _badge
from bench.report.format import esc as _e
from bench.report.format import first_event_violation as _first_event_violation
from bench.report.format import first_violation as _first_violation
from bench.report.format import fnum as _fnum
from bench.report.format import short as _short
from bench.report.format import why_line as _why
from tsc_core.io.exitstatus import EXIT_FAULT, EXIT_INVALID, EXIT_VIOLATED

__all__ = ["episode_html", "files_for", "MAX_ANIMATIONS", "MAX_FIGURE_BYTES", "MAX_LINKS", "MAX_PAGE_BYTES", "MAX_TABLE_EPISODES", "PLOTS", "render_html"]

#: Violated episodes (the first ones in the page's order) that get an animation of their last 10 s
#: (each takes seconds to draw and some 300 KiB).
MAX_ANIMATIONS = 5
#: ``--plots``: which detailed episodes get plots (:func:`render_html`); the first is the default.
PLOTS = ("failing", "all", "none")
#: The most bytes of per-episode figures (plots and animations, as data URIs) one page holds: the
#: episodes after the one that spends it get their text but no figures, so a sweep of many
#: failing cells gives a page of bounded size (issue 25: a 100-cell page was 14 MB).
MAX_FIGURE_BYTES = 3 * 2**20
#: The most bytes of the whole page: figures are drawn, in the page's order, only while the page
#: stays within it (a 1,000-cell sweep's page with its text and 3 MiB of figures was 3.6 MB).
MAX_PAGE_BYTES = 3 * 2**20
#: Rows of the episode table: every detailed episode, then the others that do not comply, then the
#: first compliant ones, up to this many (a sweep of 1,000 cells made a table of 1,000 rows); the
#: page says which episodes it left out, and report.json has every one.
MAX_TABLE_EPISODES = 200
#: Episode links after "Faults: ... (episodes: ...)" in the summary.
MAX_LINKS = 50

_CSS = """
body{font-family:-apple-system,'Segoe UI',Helvetica,Arial,sans-serif;color:#212529;margin:0;background:#f1f3f5}
main{max-width:1000px;margin:0 auto;padding:18px 24px 48px;background:#fff}
h1{font-size:22px;margin:6px 0 4px}h2{font-size:17px;margin:26px 0 8px;border-bottom:1px solid #dee2e6;padding-bottom:4px}
h3{font-size:15px;margin:4px 0 6px}
table{border-collapse:collapse;font-size:12.5px;margin:6px 0}
th,td{border-bottom:1px solid #e9ecef;padding:3px 8px;text-align:left;vertical-align:top}
th{background:#f8f9fa;font-weight:600}
td.num{text-align:right;font-variant-numeric:tabular-nums}
code,.mono{font-family:'DejaVu Sans Mono',Menlo,Consolas,monospace;font-size:11.5px}
.banner{padding:10px 14px;border-radius:6px;font-size:16px;font-weight:600;margin:10px 0}
.pass{background:#d3f9d8;color:#2b8a3e}.fail{background:#ffe3e3;color:#c92a2a}.fault{background:#ffe8cc;color:#d9480f}
.badge{display:inline-block;padding:1px 7px;border-radius:9px;font-size:11.5px;font-weight:600}
.b-satisfied,.b-compliant{background:#d3f9d8;color:#2b8a3e}.b-violated{background:#ffe3e3;color:#c92a2a}
.b-vacuous{background:#e9ecef;color:#495057}.b-faulted,.b-invalid{background:#ffe8cc;color:#d9480f}
.meta td:first-child{color:#868e96;white-space:nowrap}
section.episode{border-top:2px solid #dee2e6;margin-top:26px;padding-top:8px}
img{max-width:100%;height:auto;display:block;margin:4px 0}
svg.tsc-chart{max-width:100%;height:auto}
ul.verdicts{margin:4px 0;padding-left:18px;font-size:13px}ul.verdicts li{margin:3px 0}
.cause{color:#495057;font-size:12px}
.why{color:#862e9c;font-size:12.5px;font-weight:600;margin:2px 0}ul.atoms{margin:2px 0 4px;font-size:12px}
img.anim{border:1px solid #dee2e6}
details{margin:6px 0}summary{cursor:pointer;font-size:13px;color:#1864ab}
.small{font-size:12px;color:#495057}
"""


def _svg_inline(svg: str) -> str:
    svg = re.sub(r"^\s*<\?xml[^>]*\?>\s*", "", svg)
    return re.sub(r'\s+xmlns(:\w+)?="[^"]*"', "", svg, count=2)  # HTML5 needs no namespace URL


def _draw(chart_files: Mapping[str, Any] | None, name: str, highlight: Iterable[str] = ()) -> str | None:
    if not chart_files or name not in chart_files:
        return None
    try:
        from tsc_core.drawing.chart import draw_chart
    except Exception:  # drawing module missing or broken: the report goes on without drawings
        return None
    try:
        return _svg_inline(draw_chart(chart_files[name], highlight=set(highlight)))
    except Exception as exc:
        return f'<p class="small">(no drawing of {_e(name)}: {_e(exc)})</p>'


def files_for(chart_files: Mapping[str, Any] | None, regions: Any, cache: dict | None = None) -> Mapping[str, Any] | None:
    """The chart files with the regions an episode recorded (``e["regions"]``: where its
    parameters put them, e.g. the zipper's works at ``works_x``) in place of the files' own, so
    that a drawing shows the geometry the episode ran in. Files whose regions agree are kept."""
    if not chart_files or not isinstance(regions, Mapping) or not regions:
        return chart_files
    import json

    key = json.dumps(regions, sort_keys=True, default=str)
    if cache is not None and key in cache:
        return cache[key]
    from tsc_core.syntax.chartfile import from_chart

    out = {}
    for name, cf in chart_files.items():
        try:
            own = {k: dict(v) for k, v in cf.regions.items()}
            moved = {k: dict(regions[k]) for k in own if isinstance(regions.get(k), Mapping) and dict(regions[k]) != own[k]}
            out[name] = from_chart(cf.name, cf.entities, {**own, **moved}, cf.chart, cf.description) if moved else cf
        except Exception:  # noqa: BLE001 - a region the file format refuses: draw the file as it is
            out[name] = cf
    if cache is not None:
        cache[key] = out
    return out


def _gap_text(gaps: Mapping, sep: str = ", ") -> str:
    return sep.join(f"{_e(k)} {_e(_fnum(v))}" for k, v in gaps.items()) or "-"


def _sp_text(sp: list) -> str:
    if not sp:
        return "none"
    if len(sp) == 1:
        return f"{sp[0]:.2f} s"
    return f"{len(sp)}, from {sp[0]:.2f} s to {sp[-1]:.2f} s"


def _ret(e: Mapping, role: str | None) -> str:
    d = (e.get("returns") or {}).get(role)
    return "-" if d is None else f"{d['return']:.3f}"


def _detailed(eps: list[dict], k: int) -> set[int]:
    order = [i for i, e in enumerate(eps) if not e["compliant"]] + [i for i, e in enumerate(eps) if e["compliant"]]
    return set(order[: max(0, k)])


def render_html(
    doc: Mapping,
    records: Sequence[EpisodeRecord] | None = None,
    chart_files: Mapping[str, Any] | None = None,
    *,
    max_detailed_episodes: int = 50,
    plots: str = "failing",
    max_figure_bytes: int | None = MAX_FIGURE_BYTES,
    max_page_bytes: int | None = MAX_PAGE_BYTES,
) -> str:
    """The self-contained ``report.html`` page for a :func:`build_report` document.

    ``plots`` (one of :data:`PLOTS`): which detailed episodes get the matplotlib plots (trajectory,
    signals, timeline): ``failing`` those that do not comply (violated, invalid or faulted; the
    default: a compliant episode costs no drawing), ``all`` every one, ``none`` no episode. The
    animation of violated episodes, the verdict lines and the chart drawings do not depend on it.
    ``max_figure_bytes``: once the page's figures (plots, animations) reach it, the later detailed
    episodes get no figures (None: no limit); a chart drawn with the same failed nodes highlighted
    is drawn once and linked from the later episodes."""
    if plots not in PLOTS:
        raise ValueError(f"plots must be one of {', '.join(PLOTS)}, got {plots!r}")
    meta, summ, eps = doc.get("meta", {}), doc["summary"], doc["episodes"]
    by_ep = {r.episode: r for r in records} if records else {}
    status = summ["exit_status"]
    comp = summ["compliance"]
    lo, hi = comp["ci95"]
    rule = summ["rule_charts"]
    title = f"tscbench report — {meta.get('scenario', '?')} — {meta.get('controller', '?')}"
    p: list[str] = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_e(title)}</title><style>{_CSS}</style></head><body><main>",
        f"<h1>{_e(title)}</h1>",
    ]
    # -- run
    p.append('<table class="meta">')
    rows = [("schema", doc.get("schema")), ("created", doc.get("created"))]
    rows += [(k, v) for k, v in meta.items() if k != "params"]
    for k, v in rows:
        p.append(f"<tr><td>{_e(k)}</td><td class='mono'>{_e(v if isinstance(v, str) else json.dumps(v))}</td></tr>")
    if "params" in meta:
        params = meta["params"] if isinstance(meta["params"], Mapping) else {"": meta["params"]}
        text = ", ".join(f"{k}={v if isinstance(v, str) else json.dumps(v)}" for k, v in params.items())
        p.append(f"<tr><td>params</td><td class='mono'>{_e(text) or '-'}</td></tr>")
    p.append("</table>")
    # -- summary
    p.append("<h2 id='summary'>Summary</h2>")
    n = summ["episodes"]
    from bench.validity import traffic_lines

    tl = traffic_lines(summ)
    if tl:
        p.append('<div class="banner fault">' + "<br>".join(_e(x) for x in tl) + "</div>")
    if status == EXIT_FAULT:
        more = f"; {summ['violated']} other(s) violate a rule chart" if summ["violated"] else ""
        p.append(f'<div class="banner fault">FAULT — the controller faulted in {summ["faulted"]} of {n} episode(s)'
                 f"{more} (exit status {status})</div>")
    elif status == EXIT_VIOLATED:
        p.append(f'<div class="banner fail">FAIL — {summ.get("violated", n - summ["compliant"])} of {n} episode(s) '
                 f'violate a rule chart or an event rule'
                 f" (exit status {status})</div>")
    elif status == EXIT_INVALID:
        p.append(f'<div class="banner fault">INVALID — no valid episode violates a rule chart, but {summ["invalid"]} '
                 f"of {n} episode(s) were spoiled by the traffic (exit status {status})</div>")
    else:
        p.append(f'<div class="banner pass">PASS — all {n} episode(s) comply with every rule chart (exit status '
                 f"{status})</div>")
    rate = "-" if comp["rate"] is None else f"{100 * comp['rate']:.1f} %"
    p.append(f"<p><b>Compliance rate</b> {comp['k']}/{comp['n']} = <b>{_e(rate)}</b>, "
             f"95 % Wilson interval [{100 * lo:.1f} %, {100 * hi:.1f} %]. "
             "An episode complies when no rule chart is violated, the controller did not fault and its "
             "vehicle caused no collision, did not leave the road and did not enter a blocked area "
             "(vacuous verdicts comply). Episodes the traffic spoiled (invalid) are excluded.</p>")
    p.append("<table><tr><th>chart</th><th>rule</th>" + "".join(f"<th>{v}</th>" for v in VERDICTS) + "</tr>")
    for c, v in summ["verdicts"].items():
        kind = "yes" if c in rule else ("script (shown, not judged)" if c in summ.get("script_charts", []) else "no")
        p.append(f"<tr><td>{_e(c)}</td><td>{kind}</td>"
                 + "".join(f"<td class='num'>{v.get(k, 0)}</td>" for k in VERDICTS) + "</tr>")
    p.append("</table>")
    from bench.report.cells import cells_table_html
    from bench.report.returns import returns_html

    p += cells_table_html(summ)
    role = next((e.get("role_under_test") for e in eps), meta.get("role"))
    p += returns_html(summ, meta, role)
    ev = ", ".join(f"{_e(k.replace('_', ' '))} {v}" for k, v in summ["events"].items())
    fe = ", ".join(f'<a href="#episode-{i}">{i}</a>' for i in summ["faulted_episodes"][:MAX_LINKS]) or "none"
    if len(summ["faulted_episodes"]) > MAX_LINKS:
        fe += f" and {len(summ['faulted_episodes']) - MAX_LINKS} more (report.json: summary.faulted_episodes)"
    p.append(f"<p class='small'>Faults: {summ['faults']} (episodes: {fe}). Events: {ev}. "
             f"Clipped steps: {summ['clipped_steps']}. Minimum gaps over all episodes [m]: "
             f"{_gap_text(summ['min_gaps'])}.</p>")
    shared = SharedFigures(max_figure_bytes, max_page_bytes)
    regions = [e.get("regions") for e in eps]
    same = all(r == regions[0] for r in regions)
    page_files = files_for(chart_files, regions[0] if regions and same else None, shared.files)
    drawings = [(c, _draw(page_files, c)) for c in rule]
    drawings = [(c, s) for c, s in drawings if s]
    if drawings:
        p.append("<details><summary>The rule charts</summary>")
        if not same:
            p.append("<p class='small'>(drawn with the charts' own regions; the episodes ran with other regions"
                     " (their parameters differ): each detailed episode's drawing shows its own)</p>")
        p += [s for _, s in drawings]
        p.append("</details>")
    # -- episode table
    p.append("<h2 id='episodes'>Episodes</h2>")
    shown = list(rule) + [c for c in summ.get("script_charts", []) if c not in rule]
    has_returns = bool((summ.get("returns") or {}).get(role))
    p.append("<table><tr><th>episode</th><th>seed</th><th>outcome</th>"
             + "".join(f"<th>{_e(c)}{'' if c in rule else ' (script)'}</th>" for c in shown)
             + "<th>first violation</th><th>faults</th><th>min gaps [m]</th>"
             + (f"<th>return of {_e(role)}</th>" if has_returns else "") + "</tr>")
    detailed = _detailed(list(eps), max_detailed_episodes)
    listed = detailed | _detailed(list(eps), MAX_TABLE_EPISODES)
    animated: list[int] = []
    for i, e in enumerate(eps):
        if i not in listed:
            continue
        fv = _first_violation(e)
        if fv is None:
            fv_s = "-"
        else:
            why = _why(e, fv[1])
            if not why:
                views = {nd: v for nd, _, v in _cause_nodes(e["charts"][fv[1]]["cause"])}
                why = "; ".join(f"{nd} fails: {views[nd]}" for nd in fv[2] if nd in views)
            end = " (at the end)" if e["charts"][fv[1]]["first_violation"] is None else ""
            fv_s = (f"{fv[0]:.2f} s{end}, {_e(fv[1])}" + (f": {_e(', '.join(fv[2]))}" if fv[2] else "")
                    + f"<div class='why'>{_e(_short(why, 240))}</div>")
        special = (e.get("invalid_reasons") or [None])[0] if e.get("outcome") == "invalid" else _first_event_violation(e)
        if special is not None:
            tag = "invalid: " if e.get("outcome") == "invalid" else ""
            fv_s = (f"{tag}{special['t']:.2f} s, {_e(special['rule'])} ({_e(special['caused_by'])})"
                    f"<div class='cause'>{_e(_short(special['why']))}</div>")
        faults = "; ".join(f"{_e(f.get('kind'))} at {_e(_fnum(f.get('t')))} s" for f in e["faults"]) or "-"
        ep = e["episode"]
        link = f'<a href="#episode-{ep}">{ep}</a>' if i in detailed else str(ep)
        p.append(f"<tr id='row-{ep}'><td>{link}</td><td class='num'>{_e(e['seed'])}</td><td>{_badge(e['outcome'])}</td>"
                 + "".join(f"<td>{_badge(e['charts'][c]['verdict']) if c in e['charts'] else '-'}</td>" for c in shown)
                 + f"<td>{fv_s}</td><td>{faults}</td><td class='small'>{_gap_text(e['min_gaps'], '<br>')}</td>"
                 + (f"<td class='num'>{_e(_ret(e, role))}</td>" if has_returns else "") + "</tr>")
    p.append("</table>")
    if len(listed) < len(eps):
        left = [e["episode"] for i, e in enumerate(eps) if i not in listed]
        n_bad = sum(1 for e in eps if not e["compliant"])
        which = (f"the {n_bad} that do not comply, then compliant ones" if n_bad < len(listed)
                 else f"the first {len(listed)} of the {n_bad} that do not comply")
        p.append(f"<p class='small'>The table lists {len(listed)} of {len(eps)} episodes ({which}; at most"
                 f" {MAX_TABLE_EPISODES} rows). The other {len(left)} (episode(s) {_e(_ranges(left, 20))}) are"
                 " in report.json, each in full (<code>episodes[i]</code>: outcome, verdicts, first violation,"
                 " events, trajectory; <code>bench.report.api.load</code> reads them), and counted in the summary"
                 " above.</p>")
    if len(detailed) < len(eps):
        where = ("the table and in report.json" if len(listed) == len(eps)
                 else f"report.json ({len(listed) - len(detailed)} of them also in the table)")
        p.append(f"<p class='small'>Details below for {len(detailed)} of {len(eps)} episodes (those that do not comply "
                 f"first); the others are in {where}.</p>")
    n_bad = sum(1 for e in eps if not e["compliant"] and not e["faults"])
    if n_bad > MAX_ANIMATIONS:
        p.append(f"<p class='small'>Animations of the last 10 s for the first {MAX_ANIMATIONS} of the {n_bad} violated "
                 "episodes.</p>")
    # -- per episode
    for i, e in enumerate(eps):
        if i not in detailed:
            continue
        animate = not e["compliant"] and not e["faults"] and len(animated) < MAX_ANIMATIONS
        if animate:
            animated.append(e["episode"])
        draw = plots == "all" or (plots == "failing" and e.get("outcome") != "compliant")
        p += episode_html(e, by_ep.get(e["episode"]), files_for(chart_files, e.get("regions"), shared.files),
                           animate, draw, shared)
    end = "</main></body></html>\n"
    page = shared.fill("\n".join(p), reserve=len(end) + 600)  # 600: the line below
    if shared.skipped:
        budgets = [f"{b / 2**20:g} MiB {w}" for b, w in ((shared.budget, "of figures"),
                                                        (shared.page_budget, "for the whole page")) if b is not None]
        page += (f"\n<p class='small'>Figures for the first detailed episodes only: the page's budget"
                 f" ({', '.join(budgets)}) was spent before episode(s) {_e(_ranges(shared.skipped, 20))}.</p>")
    return page + "\n" + end


def _ranges(eps: Sequence[int], limit: int | None = None) -> str:
    """``[1, 2, 3, 7]`` -> ``1-3, 7``; with ``limit``, the first ``limit`` ranges and how many more."""
    runs: list[list[int]] = []
    for k in eps:
        if runs and k == runs[-1][1] + 1:
            runs[-1][1] = k
        else:
            runs.append([k, k])
    text = ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in runs[:limit])
    if limit is not None and len(runs) > limit:
        text += f", ... ({len(runs) - limit} more ranges)"
    return text


def episode_html(e: Mapping, rec: EpisodeRecord | None, chart_files: Mapping[str, Any] | None,
                  animate: bool = False, draw: bool = True, shared: SharedFigures | None = None) -> list[str]:
    shared = shared if shared is not None else SharedFigures(None)
    ep = e["episode"]
    p = [f"<section class='episode' id='episode-{ep}'>",
         f"<h3>Episode {ep} {_badge(e['outcome'])} <a class='small' href='#row-{ep}'>↑ table</a></h3>"]
    pol = ", ".join(f"{_e(k)}: <code>{_e(v)}</code>" for k, v in e["policies"].items()) or "-"
    p.append(f"<p class='small'>seed {_e(e['seed'])} · {_e(e['role_under_test'])} driven by "
             f"<code>{_e(e['controller'])}</code> · others: {pol} · duration {e['duration']:.2f} s "
             f"({e['samples']} samples, dt {e['dt']} s) · ended: {_e(e['terminated_reason'])} · "
             f"clipped steps {e['clipped_steps']} · min gaps [m]: {_gap_text(e['min_gaps'])}</p>")
    from bench.report.html import verdict_lines_html

    p += verdict_lines_html(e)
    if not draw:
        p.append("<p class='small'>(no plots for a compliant episode: <code>--plots all</code> draws them)</p>")
    else:
        p.append(shared.slot(ep, lambda: _plots_html(e, rec, chart_files), _NO_PLOTS))
    if animate:
        p.append(shared.slot(ep, lambda: _animation_html(e, rec), _NO_ANIMATION))
    sps = "; ".join(f"{_e(c)}: {_e(_sp_text(r['switching_points']))}" for c, r in e["charts"].items()
                    if r["switching_points"])
    if sps:
        p.append(f"<p class='small'>Switching points (premise-consequence charts): {sps}</p>")
    if e["faults"]:
        p.append("<p><b>Faults</b></p><ul class='verdicts'>")
        p += [f"<li>t = {_e(_fnum(f.get('t')))} s · <b>{_e(f.get('kind'))}</b> · {_e(f.get('message', ''))}</li>"
              for f in e["faults"]]
        p.append("</ul>")
    if e["events"]:
        p.append("<p><b>Events</b></p><ul class='verdicts'>")
        p += [f"<li>t = {_e(_fnum(v.get('t')))} s · {_e(v.get('kind'))} · {_e(', '.join(map(str, v.get('entities', []))))}"
              + (f" at x {v['x']:.1f} m, y {v['y']:.1f} m" if "x" in v and "y" in v else "")
              + (f" · caused by <b>{_e(v['caused_by'])}</b> ({_e(v.get('rule', ''))})"
                 f"<div class='cause'>{_e(v.get('why', ''))}</div>" if v.get("caused_by") else "") + "</li>"
              for v in e["events"]]
        p.append("</ul>")
    extra = [("Near misses (< 2 m)", [f"t = {_fnum(m['t'])} s · {', '.join(m['entities'])} · {_fnum(m['min_distance'])} m"
                                      for m in e.get("near_misses", [])]),
             ("Phantom stops of the traffic", [f"t = {_fnum(m['t'])} s · {m['entity']} stood {_fnum(m['duration'])} s "
                                               "with its way free" for m in e.get("phantom_stops", [])])]
    for title, items in extra:
        if items:
            p.append(f"<p><b>{_e(title)}</b></p><ul class='verdicts'>" + "".join(f"<li>{_e(x)}</li>" for x in items)
                     + "</ul>")
    for c, r in e["charts"].items():
        if r["verdict"] != "violated":
            continue
        key = (c, tuple(r["failed_nodes"]), id(chart_files.get(c)) if chart_files else None)
        if key in shared.drawn:  # the same drawing: once per page, linked
            p.append(f"<p class='small'>{_e(c)} with the failed node(s) {_e(', '.join(r['failed_nodes']) or '-')}"
                     f" highlighted: drawn in <a href='#episode-{shared.drawn[key]}'>episode {shared.drawn[key]}</a></p>")
            continue
        svg = _draw(chart_files, c, r["failed_nodes"])
        if svg:
            shared.drawn[key] = ep
            p.append(f"<details open><summary>{_e(c)} with the failed node(s) "
                     f"{_e(', '.join(r['failed_nodes']) or '-')} highlighted</summary>{svg}</details>")
    p.append("</section>")
    return p
