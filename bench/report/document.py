"""The bench report: ``report.json`` (versioned, reproducible), ``report.html`` and the terminal table.

One bench run plays N episodes of a scenario with the controller under test in one role (``b`` of
``zipper_v1``) and trained or scripted policies in the others. Each episode ends as an
:class:`EpisodeRecord` (its trajectory, the :class:`~tsc_core.semantics.monitor.CheckResult` of every chart,
events, faults); this module turns a list of them into

- ``report.json``: schema ``tscbench-report/5``, documented field by field in
  ``docs/report-schema.md``. Everything except the top-level ``created`` timestamp and the ``run``
  section (wall-clock times) is a pure function of the records and ``meta``: same seed and same
  controller give byte-identical ``meta``, ``summary`` and ``episodes``.
- ``report.html``: one self-contained page (inline CSS, PNG plots as data URIs, chart drawings as
  inline SVG; no external reference) that a reviewer reads without the tool: the run, the summary
  with the compliance rate and its 95 % Wilson interval, a table of the episodes, then per episode
  a top-down trajectory plot, a timeline of the chart nodes and the verdicts, with the violations
  marked where and when they happened.
- :func:`format_summary_table`: the same summary as plain text for the terminal, with a "why:"
  line per violated rule chart (the explanation of :mod:`tsc_core.evaluation.explain`).

Schema 2 added the explanations (``charts[name].explanation``, ``violation_at`` for charts still
pending at the end) and sweep cells; schema 4 the returns per reward term (``meta.reward_spec``,
``summary.returns``, ``episodes[i].returns``: :mod:`bench.reward`, :mod:`bench.report.returns`);
schema 5 writes a non-finite number (an infinite robustness or margin, say) as ``null`` with
``KEY_nonfinite`` and ``KEY_note`` beside it (:mod:`tsc_core.io.strictjson`, the convention of every
JSON output), where schemas 1-4 wrote the strings ``"inf"``, ``"-inf"``, ``"nan"``.

Where each part lives
---------------------
This module owns the document: :func:`build_report` (``schema``, ``created``, ``meta``,
``summary``, ``episodes``, ``run``), :func:`dumps_report` (the JSON text), :func:`write_report`,
:func:`write_partial_json` and :func:`rebuild_html`. Both files are written atomically
(:func:`tsc_core.io.atomic.atomic_write`: temporary file in the same folder, ``fsync``,
``os.replace``): a reader sees the old report or the new one, never half of one. The other parts
live in their own modules of :mod:`bench.report` (import a name from its owner; nothing is
re-exported here):

- :mod:`bench.report.episode`: :class:`EpisodeRecord`, :func:`episode_to_json` (one episode as
  JSON), :func:`min_gaps`, :func:`failed_nodes`;
- :mod:`bench.report.summary`: :func:`summarize`, :func:`wilson_interval`, :func:`exit_status`,
  the sweep cells' rows;
- :mod:`bench.report.text`: :func:`format_summary_table` and the sweep's cell table (the terminal);
- :mod:`bench.report.format`: the helpers the text and the page share;
- :mod:`bench.report.plots`: the trajectory and timeline PNGs;
- :mod:`bench.report.page`: :func:`render_html` (the page);
- :mod:`bench.report.html`: the parts of the page that say why (verdict lines, signal plots,
  the animation); :mod:`bench.report.cells`: the sweep cells on the page (a page-sized summary of
  a large sweep); :mod:`bench.sweep`: sweeps and ``--traces``;
  :mod:`bench.report.api`: reading a report back (:func:`load`).

Verdicts and exit status
------------------------
An episode is *compliant* when none of its rule charts is ``violated`` (``satisfied`` and
``vacuous`` both comply: a premise-consequence chart whose premise never held makes no demand;
the summary counts vacuous verdicts so a run that never exercised the rule is visible), the
controller did not fault, and, by the *event rule*, the vehicle under test caused no collision,
did not leave the road and did not enter a blocked area (``event_violations``; a car that drives
off the road and ends with its rear axle in a compliant place must not pass). An episode whose
collision, off-road or blocked-area event a traffic role caused is ``invalid``
(:mod:`bench.validity`): it did not test the controller, so it is neither compliant nor
violated, and the compliance rate and its interval are over the valid episodes. Outcomes:
``faulted`` > ``violated`` (by an event rule) > ``invalid`` > ``violated`` (by a rule chart) >
``compliant``. The scenario's script charts (``Scenario.script_charts``) are shown beside the
rule but judge nothing. :func:`exit_status`: 3 when the controller faulted in some episode
(this wins), else 1 when some valid episode is violated, else 5 when some episode is invalid,
else 0.

API
---
(:class:`EpisodeRecord` from :mod:`bench.report.episode`, :func:`summarize` from
:mod:`bench.report.summary`, :func:`format_summary_table` from :mod:`bench.report.text`)

>>> rec = EpisodeRecord(episode=0, seed=1, scenario="zipper_v1", role_under_test="b",
...                     controller="external:./my_ctrl", policies={"a": "...", "c": "..."},
...                     dt=0.1, t=t, states=states, charts={"zipper_rule": result},
...                     rule_charts=["zipper_rule"])                            # doctest: +SKIP
>>> paths = write_report("out/", [rec], {"scenario": "zipper_v1", "seed": 1, ...},
...                      chart_files={"zipper_rule": chart_file})               # doctest: +SKIP
>>> print(format_summary_table(summarize([rec]), [rec]))                       # doctest: +SKIP

:func:`render_html` builds the page from the JSON document alone (using the decimated
trajectory it stores) or, given the records, from the full-rate trajectories; :func:`rebuild_html`
re-renders a written ``report.json``.

Dependencies: numpy, the standard library and :mod:`tsc_core`; matplotlib (Agg, no pyplot) is
imported only when the HTML is drawn; :mod:`tsc_core.drawing.chart` only if it is importable (the
page then shows the charts with the failed nodes highlighted). No torch.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bench.report.episode import EpisodeRecord, ReportPaths, episode_to_json, json_safe
from bench.report.page import MAX_FIGURE_BYTES, render_html
from bench.report.summary import summarize
from tsc_core.io.atomic import atomic_write

__all__ = ["SCHEMA", "build_report", "dumps_report", "rebuild_html", "write_partial_json", "write_report"]

#: Version of the ``report.json`` layout; bumped when a field changes meaning or goes away.
SCHEMA = "tscbench-report/5"


# ---------------------------------------------------------------------------------------------
# The document


def _tool_version() -> str:
    try:
        from importlib.metadata import version

        return version("tscbench")
    except Exception:  # not installed (a checkout on PYTHONPATH)
        return "0.1.0+src"


def build_report(
    records: Sequence[EpisodeRecord],
    meta: Mapping[str, Any],
    chart_files: Mapping[str, Any] | None = None,
    trajectory_every: int = 10,
) -> dict:
    """The ``report.json`` document: ``schema``, ``created``, ``meta``, ``summary``, ``episodes``, ``run``."""
    meta = dict(meta)
    created = meta.pop("created", None) or _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    meta.pop("schema", None)
    run = dict(meta.pop("run", None) or {})
    meta.setdefault("tool_version", _tool_version())
    default_regions: dict[str, Any] = {}
    for cf in (chart_files or {}).values():
        for name, reg in cf.board.regions.items():
            default_regions.setdefault(name, reg.spec)
    episodes = []
    for rec in records:
        if not rec.regions and default_regions:
            rec.regions = dict(default_regions)
        episodes.append(episode_to_json(rec, trajectory_every))
    walls = [r.wall_s for r in records]
    run.setdefault("episode_wall_s", [None if w is None else round(float(w), 3) for w in walls])
    if all(w is not None for w in walls):
        run.setdefault("episodes_wall_s_total", round(float(sum(walls)), 3))
    return {
        "schema": SCHEMA,
        "created": str(created),
        "meta": json_safe(meta),
        "summary": summarize(episodes),
        "episodes": episodes,
        "run": json_safe(run),
    }


def _dump(obj: Any, indent: int, out: list[str]) -> None:
    pad = "  " * indent
    if isinstance(obj, dict):
        if indent > 0 and len(obj) <= 6 and all(not isinstance(v, (dict, list)) for v in obj.values()):
            out.append(json.dumps(obj, allow_nan=False))  # a small flat record on one line
            return
        out.append("{\n")
        for i, (k, v) in enumerate(obj.items()):
            out.append(f"{pad}  {json.dumps(k)}: ")
            _dump(v, indent + 1, out)
            out.append(",\n" if i < len(obj) - 1 else "\n")
        out.append(pad + "}")
    elif isinstance(obj, list):
        if all(not isinstance(v, (dict, list)) for v in obj):
            out.append(json.dumps(obj, allow_nan=False))  # a list of scalars on one line
            return
        out.append("[\n")
        for i, v in enumerate(obj):
            out.append(pad + "  ")
            _dump(v, indent + 1, out)
            out.append(",\n" if i < len(obj) - 1 else "\n")
        out.append(pad + "]")
    else:
        out.append(json.dumps(obj, allow_nan=False))


def dumps_report(doc: Mapping) -> str:
    """The document as JSON text: indented, lists of numbers on one line, strict (no NaN: a
    non-finite number is null with the reason alongside, :mod:`tsc_core.io.strictjson`)."""
    out: list[str] = []
    try:
        _dump(dict(doc), 0, out)
    except ValueError:
        from tsc_core.io.strictjson import sanitize

        out = []
        _dump(sanitize(dict(doc)), 0, out)
    return "".join(out) + "\n"


def write_report(
    out_dir: str | os.PathLike[str],
    records: Sequence[EpisodeRecord],
    meta: Mapping[str, Any],
    *,
    chart_files: Mapping[str, Any] | None = None,
    max_detailed_episodes: int = 50,
    trajectory_every: int = 10,
    plots: str = "failing",
    max_figure_bytes: int | None = MAX_FIGURE_BYTES,
) -> ReportPaths:
    """Write ``report.json`` and ``report.html`` atomically under ``out_dir`` (created if needed).

    ``meta``: scenario, params, controller, seed, episodes, ... (``created`` and ``tool_version``
    are filled in when missing; a ``run`` mapping goes into the non-deterministic ``run`` section).
    ``chart_files``: chart name -> :class:`~tsc_core.syntax.chartfile.ChartFile`, for the drawings and
    the road geometry. Only the first ``max_detailed_episodes`` episodes (those that are not
    compliant first) get details; all of them are in the table and the JSON. ``plots``: which of
    those get the matplotlib plots (``failing``: those that do not comply, ``all``, ``none``;
    :func:`bench.report.page.render_html`). ``max_figure_bytes``: the page's budget for figures
    (:data:`bench.report.page.MAX_FIGURE_BYTES`; None: no limit).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = build_report(records, meta, chart_files, trajectory_every)
    page = render_html(doc, records, chart_files, max_detailed_episodes=max_detailed_episodes, plots=plots,
                       max_figure_bytes=max_figure_bytes)
    pj, ph = out / "report.json", out / "report.html"
    atomic_write(pj, dumps_report(doc).encode("utf-8"))
    atomic_write(ph, page.encode("utf-8"))
    return ReportPaths(pj, ph)


def write_partial_json(
    out_dir: str | os.PathLike[str],
    episodes: Sequence[Mapping[str, Any]],
    meta: Mapping[str, Any],
) -> Path:
    """Write ``report.json`` for the episodes finished so far (``episode_to_json`` dicts), atomically,
    with ``run.partial = true``.

    The bench calls it after every episode, so an interrupted run keeps every finished episode;
    the final :func:`write_report` replaces it.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    meta = dict(meta)
    created = meta.pop("created", None) or _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    run = {**dict(meta.pop("run", None) or {}), "partial": True, "episodes_done": len(episodes)}
    meta.setdefault("tool_version", _tool_version())
    doc = {"schema": SCHEMA, "created": str(created), "meta": json_safe(meta), "summary": summarize(list(episodes)),
           "episodes": list(episodes), "run": json_safe(run)}
    path = out / "report.json"
    atomic_write(path, dumps_report(doc).encode("utf-8"))
    return path


def rebuild_html(report_json: str | os.PathLike[str], out_html: str | os.PathLike[str] | None = None,
                 chart_files: Mapping[str, Any] | None = None, plots: str = "failing") -> Path:
    """Re-render ``report.html`` from a ``report.json`` alone (plots from the decimated trajectory;
    ``plots`` as in :func:`write_report`)."""
    pj = Path(report_json)
    doc = json.loads(pj.read_text(encoding="utf-8"))
    ph = Path(out_html) if out_html is not None else pj.with_name("report.html")
    atomic_write(ph, render_html(doc, None, chart_files, plots=plots).encode("utf-8"))
    return ph
