"""The bench report (bench.report.document): JSON schema and determinism, Wilson interval, exit status, HTML."""

from __future__ import annotations

import json
import re
import sys

import numpy as np
import pytest

from bench.report.document import SCHEMA, build_report, rebuild_html, write_report
from bench.report.episode import EpisodeRecord, episode_to_json, failed_nodes, min_gaps
from bench.report.page import render_html
from bench.report.summary import exit_status, summarize, wilson_interval
from bench.report.text import format_summary_table
from tsc_core import shipped_chart
from tsc_core.semantics.monitor import check_trace
from tsc_core.syntax import chartfile

DT = 0.1
N = 300  # 30 s
CHART = chartfile.load(shipped_chart("zipper_rule"))
COMPILED = CHART.compile(DT)


def zipper_states(merge: bool) -> tuple[np.ndarray, dict]:
    """a and c on the right lane, b on the left lane between them, all at 15 m/s. With ``merge`` b
    moves in behind a before the works (x 300-360 on the left lane); without, b drives into them."""
    t = np.arange(N) * DT
    states = {}
    for name, x0, y0 in (("a", 250.0, -2.0), ("b", 240.0, 2.0), ("c", 225.0, -2.0)):
        x, y = x0 + 15.0 * t, np.full(N, y0)
        if name == "b" and merge:
            s = np.clip((t - 1.0) / 2.5, 0.0, 1.0)
            y = 2.0 - 4.0 * (0.5 - 0.5 * np.cos(np.pi * s))
        vy = np.gradient(y, DT)
        states[name] = {"x": x, "y": y, "heading": np.arctan2(vy, 15.0), "v": np.hypot(15.0, vy),
                        "length": np.full(N, 4.5), "width": np.full(N, 1.8)}
    return t, states


def make_record(episode: int, merge: bool, faults=(), controller: str = "scripted:zipper_b <ok & \"fine\">"):
    t, states = zipper_states(merge)
    signals = {f"{e}.{k}": v for e, d in states.items() for k, v in d.items()}
    result = check_trace(COMPILED, signals, t, DT)
    events = []
    if not merge:
        i = int(np.argmax(states["b"]["x"] + 1.4 + 2.25 > 300.0))
        events.append({"t": float(t[i]), "kind": "blocked_area", "entities": ["b"]})
    return EpisodeRecord(
        episode=episode, seed=100 + episode, scenario="zipper_v1", role_under_test="b", controller=controller,
        policies={"a": "checkpoint:agents/checkpoints/zipper_v1-a@sha256:abcd", "c": "driver:idm"},
        dt=DT, t=t, states=states, charts={"zipper_rule": result}, rule_charts=["zipper_rule"],
        events=events, faults=list(faults), clipped_steps=3 if merge else 0,
        terminated_reason="time_limit", wall_s=1.234 + episode,
    )


META = {"scenario": "zipper_v1", "params": {"horizon_s": 30.0, "dt": DT}, "controller": "scripted:zipper_b",
        "seed": 100, "episodes": 2}
RECORDS = [make_record(0, True), make_record(1, False)]
CHARTS = {"zipper_rule": CHART}


def strip_volatile(text: str) -> dict:
    doc = json.loads(text)
    doc.pop("created")
    doc.pop("run")
    return doc


def test_synthetic_verdicts_and_failed_node():
    ok, bad = RECORDS[0].charts["zipper_rule"], RECORDS[1].charts["zipper_rule"]
    assert ok.verdict == "satisfied" and bad.verdict == "violated"
    assert abs(bad.first_violation - 3.8) < 1e-9
    # Q (the queue) fails there too but had been failing all along; NW is what broke
    assert failed_nodes(bad, RECORDS[1].t) == ["NW"]
    assert failed_nodes(ok, RECORDS[0].t) == []


def test_min_gaps_footprint_distance():
    gaps, when = min_gaps(RECORDS[0].states, RECORDS[0].t)
    assert set(gaps) == {"a-b", "a-c", "b-c"}
    assert gaps["a-c"] == pytest.approx(25.0 - 4.5)  # same lane, 25 m between rear axles
    assert 10.0 < gaps["b-c"] < 15.0 - 4.5  # b turns while it merges: a corner comes closer
    assert 1.0 < when["b-c"] < 3.5
    straight, _ = min_gaps(RECORDS[1].states, RECORDS[1].t)  # b stays on the left lane
    assert straight["b-c"] == pytest.approx(np.hypot(15.0 - 4.5, 4.0 - 1.8))


def test_report_json_schema_and_determinism(tmp_path):
    p1 = write_report(tmp_path / "r1", RECORDS, META, chart_files=CHARTS)
    p2 = write_report(tmp_path / "r2", [make_record(0, True), make_record(1, False)],
                      dict(META, created="2001-01-01T00:00:00+00:00"), chart_files=CHARTS)
    t1, t2 = p1.json.read_text(), p2.json.read_text()
    doc = json.loads(t1)
    assert list(doc) == ["schema", "created", "meta", "summary", "episodes", "run"]
    assert doc["schema"] == SCHEMA == "tscbench-report/5"
    assert re.match(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d", doc["created"])
    # apart from created and run, the two files are the same bytes
    no_vol = re.compile(r'\n  "created": [^\n]*|\n  "run": \{.*?\n  \}', re.S)
    assert no_vol.sub("", t1) == no_vol.sub("", t2)
    assert strip_volatile(t1) == strip_volatile(t2)
    assert doc["run"]["episode_wall_s"] == [1.234, 2.234]

    s = doc["summary"]
    for key in ("episodes", "rule_charts", "verdicts", "compliant", "violated", "faulted", "compliance", "faults",
                "faulted_episodes", "violated_episodes", "events", "clipped_steps", "min_gaps", "exit_status"):
        assert key in s, key
    assert s["episodes"] == 2 and s["compliant"] == 1 and s["violated_episodes"] == [1]
    assert s["verdicts"]["zipper_rule"] == {"satisfied": 1, "violated": 1, "vacuous": 0}
    assert s["compliance"]["rate"] == 0.5 and s["compliance"]["method"] == "wilson"
    assert s["exit_status"] == 1 and s["events"]["blocked_area"] == 1

    e0, e1 = doc["episodes"]
    for key in ("episode", "seed", "scenario", "role_under_test", "controller", "policies", "outcome", "compliant",
                "terminated_reason", "dt", "samples", "t_start", "duration", "rule_charts", "charts", "events",
                "event_counts", "faults", "clipped_steps", "clipped_actions", "min_gaps", "min_gap_times",
                "regions", "trajectory"):
        assert key in e0, key
    assert e0["seed"] == 100 and e0["duration"] == 30.0 and e0["outcome"] == "compliant"
    assert e0["regions"]["works"] == {"x_min": 300.0, "x_max": 360.0, "y_min": 0.0, "y_max": 4.0}
    c0, c1 = e0["charts"]["zipper_rule"], e1["charts"]["zipper_rule"]
    for key in ("rule", "verdict", "robustness", "first_violation", "cause", "failed_nodes", "violation_at",
                "switching_points", "segments", "timeline", "status_runs"):
        assert key in c0, key
    assert c0["verdict"] == "satisfied" and c0["first_violation"] is None and c0["switching_points"][0] == 0.1
    assert c0["timeline"]["NW"] == [[0.0, 30.0]]  # rounded: no 30.000000000000004
    assert c1["verdict"] == "violated" and c1["first_violation"] == 3.8 and c1["failed_nodes"] == ["NW"]
    assert c1["violation_at"]["entity"] == "b" and c1["violation_at"]["x"] == pytest.approx(240 + 15 * 3.8)
    assert "NW (fails" in c1["cause"]
    assert c1["status_runs"][-1][2] == "VIOLATED" and c1["status_runs"][-1][0] == 3.8
    assert e1["events"][0]["kind"] == "blocked_area" and "x" in e1["events"][0]
    tr = e0["trajectory"]
    assert tr["every"] == 10 and tr["index"][-1] == N - 1 and len(tr["t"]) == len(tr["entities"]["a"]["x"])
    assert tr["entities"]["a"]["length"] == 4.5


def _nonfinite_strings(obj, where: str = "") -> list[str]:
    """Where a value is a stand-in string for a non-finite number (schemas 1-4 wrote "inf")."""
    if isinstance(obj, dict):
        return [w for k, v in obj.items() if not str(k).endswith("_nonfinite") for w in _nonfinite_strings(v, f"{where}.{k}")]
    if isinstance(obj, list):
        return [w for i, v in enumerate(obj) for w in _nonfinite_strings(v, f"{where}[{i}]")]
    return [where] if obj in ("inf", "-inf", "nan", "Infinity", "-Infinity", "NaN") else []


def test_non_finite_numbers_are_null_with_the_reason_in_report_json_the_journal_and_the_page(tmp_path):
    """Issue 25: a chart robust at every threshold (+inf) and an atom failing by an unbounded margin
    (-inf, as tsc_core.evaluation.explain writes it: the string "-inf") come out of report.json, its journal
    line and the page's document as null + KEY_nonfinite + KEY_note; the reader and the page turn
    them back into the numbers; a schema-4 file with the old strings still loads."""
    import math

    from bench.report.api import load
    from bench.report.episode import NOTES
    from tsc_core.evaluation.explain import explain
    from tsc_core.io.strictjson import dumps_strict, loads_strict

    rec = make_record(1, False)
    t, states = zipper_states(False)
    signals = {f"{e}.{k}": v for e, d in states.items() for k, v in d.items()}
    ex = explain(COMPILED, signals, t, rec.charts["zipper_rule"], DT).as_dict()
    fact = next(f for nd in ex["nodes"] for f in nd["atoms"] if f["holds"] != f["wanted"])
    fact["margin"], ex["robustness"] = "-inf", "inf"
    rec.explanations = {"zipper_rule": ex}
    rec.charts["zipper_rule"].robustness = math.inf
    paths = write_report(tmp_path / "r", [rec], META, chart_files=CHARTS, plots="none")
    text = paths.json.read_text()
    doc = loads_strict(text)  # strict: no NaN / Infinity tokens
    assert _nonfinite_strings(doc) == [] and '"inf"' not in text.replace('_nonfinite": "inf"', "")
    c = doc["episodes"][0]["charts"]["zipper_rule"]
    assert (c["robustness"], c["robustness_nonfinite"], c["robustness_note"]) == (None, "inf", NOTES["robustness"]["inf"])
    assert c["explanation"]["robustness"] is None and c["explanation"]["robustness_nonfinite"] == "inf"
    f = next(f for nd in c["explanation"]["nodes"] for f in nd["atoms"] if f["node"] == fact["node"] and f["atom"] == fact["atom"])
    assert (f["margin"], f["margin_nonfinite"], f["margin_note"]) == (None, "-inf", NOTES["margin"]["-inf"])
    assert loads_strict(dumps_strict(episode_to_json(rec))) == doc["episodes"][0]  # the journal's line is the same
    assert load(paths.json).episodes[0].charts["zipper_rule"].robustness == math.inf
    page = paths.html.read_text()
    assert f"margin -∞ {fact['unit']}" in page
    rebuilt = rebuild_html(paths.json, tmp_path / "again.html", plots="none").read_text()
    assert f"margin -∞ {fact['unit']}" in rebuilt
    old = json.loads(text)  # the same report as schema 4 wrote it
    old["schema"] = "tscbench-report/4"
    oc = old["episodes"][0]["charts"]["zipper_rule"]
    oc["robustness"] = "inf"
    del oc["robustness_nonfinite"], oc["robustness_note"]
    (tmp_path / "old.json").write_text(json.dumps(old))
    assert load(tmp_path / "old.json").episodes[0].charts["zipper_rule"].robustness == math.inf


@pytest.mark.parametrize(
    "k,n,lo,hi",
    [(0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0), (5, 10, 0.2366, 0.7634), (1, 2, 0.0945, 0.9055),
     (81, 100, 0.7222, 0.8749)],
)
def test_wilson_interval(k, n, lo, hi):
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=5e-5) and b == pytest.approx(hi, abs=5e-5)


def test_wilson_edge_cases():
    assert wilson_interval(0, 0) == (0.0, 1.0)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    with pytest.raises(ValueError):
        wilson_interval(11, 10)


def test_exit_status_precedence():
    fault = [{"t": 1.5, "kind": "timeout", "message": "no answer within 1.0 s"}]
    assert exit_status(summarize([make_record(0, True)])) == 0
    assert exit_status(summarize([make_record(0, True), make_record(1, False)])) == 1
    assert exit_status(summarize([make_record(0, True, faults=fault)])) == 3
    s = summarize([make_record(0, False), make_record(1, True, faults=fault)])
    assert exit_status(s) == 3 and s["exit_status"] == 3  # a fault wins over a violation
    assert s["faulted_episodes"] == [1] and s["violated_episodes"] == [0] and s["compliant"] == 0


def test_rule_chart_without_result_is_an_error():
    rec = make_record(0, True)
    with pytest.raises(ValueError, match="no result for rule chart"):
        EpisodeRecord(**{**rec.__dict__, "rule_charts": ["zipper_rule", "zipper_script"]})


def test_html_self_contained(tmp_path):
    paths = write_report(tmp_path, RECORDS, META, chart_files=CHARTS)
    page = paths.html.read_text()
    assert page.startswith("<!DOCTYPE html>")
    assert 'id="episode-0"' in page.replace("'", '"') and 'id="episode-1"' in page.replace("'", '"')
    assert 'href="#episode-1"' in page
    assert "&lt;ok &amp; &quot;fine&quot;&gt;" in page and '<ok & "fine">' not in page  # escaped controller spec
    assert page.count("data:image/png;base64,") == 3  # trajectory + signals + timeline of the violated episode
    assert page.count("data:image/gif;base64,") == 1  # the animation of the violated episode
    assert "<code>--plots all</code> draws them" in page  # the compliant one: no plots, and why
    assert not re.search(r"https?://", page)  # no external reference (nor SVG namespace URL)
    assert re.search(r"<link|<script|src=['\"](?!data:)", page) is None
    assert "FAIL" in page and "Wilson" in page
    if "<svg" in page:  # tsc_core.drawing.chart available: the violated chart drawn with NW highlighted
        assert 'data-node="NW"' in page and "highlight" in page
    assert len(page) < 1_000_000


def test_html_without_records_and_limited_detail(tmp_path):
    doc = build_report(RECORDS, META)
    page = render_html(doc, None, None, max_detailed_episodes=1)
    assert page.count("data:image/png;base64,") == 3 and "episode-1" in page  # the violating one first
    assert "<section class='episode' id='episode-0'>" not in page
    paths = write_report(tmp_path, RECORDS, META)
    out = rebuild_html(paths.json, tmp_path / "again.html")
    assert out.read_text().count("data:image/png;base64,") == 3  # the violated episode's (plots="failing")
    out = rebuild_html(paths.json, tmp_path / "again.html", plots="all")
    assert out.read_text().count("data:image/png;base64,") == 6  # trajectory + signals + timeline per episode


def test_plots_option_chooses_the_episodes_with_plots(tmp_path):
    from bench.report.page import PLOTS
    from bench.run_cli import PLOTS as CLI_PLOTS

    assert CLI_PLOTS == PLOTS and PLOTS[0] == "failing"
    doc = build_report(RECORDS, META)
    pages = {k: render_html(doc, RECORDS, None, plots=k) for k in PLOTS}
    assert [pages[k].count("data:image/png;base64,") for k in PLOTS] == [3, 6, 0]
    for k in PLOTS:  # the animation of the violated episode and the verdict lines do not depend on it
        assert pages[k].count("data:image/gif;base64,") == 1 and "NW" in pages[k]
    with pytest.raises(ValueError, match="plots must be one of"):
        render_html(doc, None, None, plots="some")


def test_atomic_write_leaves_no_temp_files(tmp_path):
    write_report(tmp_path, RECORDS, META)
    write_report(tmp_path, RECORDS, META)  # overwrite
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html", "report.json"]


def test_summary_table():
    s = summarize(RECORDS)
    text = format_summary_table(s, RECORDS)
    assert "VIOLATED" in text and "3.80 s zipper_rule: NW" in text
    assert "compliant 1/2 = 50.0 %" in text and "Wilson" in text and "exit status 1" in text
    many = [make_record(i, i != 3) for i in range(6)]
    short = format_summary_table(summarize(many), many, max_rows=2)
    assert "5 of 6 episodes not listed, all compliant" in short


def test_no_torch_import():
    """bench.report.document loads neither torch nor matplotlib (checked in a fresh interpreter, since this
    test process may have imported torch elsewhere); the probe itself is shown to detect torch."""
    import subprocess

    probe = "import sys, bench.report.document; bad = [m for m in ('torch', 'matplotlib') if m in sys.modules]; print(bad)"
    clean = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert clean.stdout.strip() == "[]", clean.stdout
    control = subprocess.run([sys.executable, "-c", "import torch; " + probe], capture_output=True, text=True,
                             check=True)
    assert control.stdout.strip() == "['torch']", control.stdout


def test_the_page_has_a_figure_budget_and_draws_each_failed_chart_once(monkeypatch):
    """Issue 25: a sweep of many failing cells made a 14 MB page. Figures stop at the page's budgets
    (3 MiB of figures, 3 MiB for the whole page; the later detailed episodes keep their text), and a chart drawn with the same failed nodes is
    drawn once and linked. Figures here are fakes of a fixed size (no matplotlib)."""
    import bench.report.figures as report_figures
    import bench.report.html as report_html
    import bench.report.page as report_page

    fake = "data:image/png;base64," + "A" * 200_000
    for mod, name in ((report_figures, "trajectory_png"), (report_figures, "timeline_png"), (report_html, "signals_png"),
                      (report_html, "animation_gif")):
        monkeypatch.setattr(mod, name, lambda *a, **k: fake)
    records = [make_record(k, False) for k in range(12)]
    doc = build_report(records, META, CHARTS)
    unlimited = render_html(doc, records, CHARTS, max_figure_bytes=None, max_page_bytes=None)
    page = render_html(doc, records, CHARTS)
    assert unlimited.count("class='plot-trajectory'") == 12 and unlimited.count("class='anim'") == 5
    with_plots, anims = page.count("class='plot-trajectory'"), page.count("class='anim'")
    # the whole page within its budget, figures in page order (episode k's plots, then its animation
    # for the first five) up to the first that does not fit: that one and every later one left out
    assert len(page.encode("utf-8")) <= report_page.MAX_PAGE_BYTES
    assert 0 < with_plots < 12
    if anims == min(with_plots, report_page.MAX_ANIMATIONS):
        next_item = 3 * len(fake)  # the next episode's plots
    else:
        assert anims == with_plots - 1 < report_page.MAX_ANIMATIONS
        next_item = len(fake)  # the animation of the last episode with plots
    assert len(page.encode("utf-8")) + next_item > report_page.MAX_PAGE_BYTES
    assert f"before episode(s) {with_plots}-11" in page and "figure budget is spent" in page
    # the figure budget alone (no page budget): figures up to the first that would pass it
    figs = render_html(doc, records, CHARTS, max_page_bytes=None)
    used = figs.count(fake) * len(fake)
    assert report_page.MAX_FIGURE_BYTES - 3 * len(fake) < used <= report_page.MAX_FIGURE_BYTES
    assert len(page) < len(unlimited) / 2
    assert all(f"id='episode-{k}'" in page for k in range(12))  # every detailed episode keeps its section
    if "<svg" in page:  # tsc_core.drawing.chart available: NW highlighted once, then linked
        assert page.count("<svg") == 2  # the rule chart in the summary, and NW highlighted in episode 0
        assert page.count("highlighted: drawn in <a href='#episode-0'>episode 0</a>") == 11
