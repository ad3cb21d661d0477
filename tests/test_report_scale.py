"""Issue 25: report.html of a large sweep stays page-sized and says what it left out.

A 1,000-cell sweep listed every cell and every episode in the page's tables (one row each); the
page now lists at most ``MAX_TABLE_EPISODES`` episodes and summarises a sweep of more than
``MAX_CELL_ROWS`` cells, while report.json keeps everything. The documents here are synthetic:
three simulated-free episode records (tests/test_report.py) copied into thousands of cells, and
rendered without figures (``plots="none"``, no animation) and with two detailed episodes, so that what is
measured is the part of the page that grows with the sweep.
"""

from __future__ import annotations

import copy

import pytest
from test_report import META, make_record

from bench.report.cells import MAX_CELL_ROWS, MAX_WORST_CELLS
from bench.report.episode import episode_to_json
from bench.report.page import MAX_TABLE_EPISODES, render_html
from bench.report.summary import summarize

BOUND = 200_000
"""Bytes of a page with no figures and two detailed episodes, whatever the number of cells (a
page of this kind was 0.48 MB for 1,000 cells and 1.45 MB for 3,000 before the tables were bounded,
at commit 2cacaad; now about 0.11 MB for either)."""


@pytest.fixture(scope="module")
def base() -> list[dict]:
    fault = [{"t": 1.0, "kind": "exception", "message": "boom"}]
    return [episode_to_json(make_record(0, True)), episode_to_json(make_record(1, False)),
            episode_to_json(make_record(2, True, faults=fault))]


def _doc(base: list[dict], n: int, params=lambda k: {"obs_range": 1000 + k}) -> dict:
    eps = []
    for k in range(n):  # every third episode fails: violated or faulted
        e = copy.copy(base[0 if k % 3 else (1 if k % 2 else 2)])
        e.update(episode=k, seed=100 + k, cell=k, cell_params=params(k))
        eps.append(e)
    return {"schema": "tscbench-report/5", "created": "-", "meta": dict(META), "summary": summarize(eps),
            "episodes": eps, "run": {}}


def _page(doc: dict) -> str:
    return render_html(doc, None, None, plots="none", max_detailed_episodes=2, max_figure_bytes=0)  # no animation


def test_a_large_sweep_gives_a_page_of_bounded_size(base):
    small, large = _doc(base, 1000), _doc(base, 3000)
    a, b = _page(small), _page(large)
    assert len(b.encode()) < BOUND, len(b.encode())
    assert abs(len(b) - len(a)) < 2_000  # three times the cells, the same page
    assert b.count("<tr id='row-") == MAX_TABLE_EPISODES
    assert ("The table lists 200 of 3000 episodes (the first 200 of the 1000 that do not comply; at most 200 rows)."
            " The other 2800 (episode(s) 1-2, 4-5,") in b
    assert "58-59, ... (180 more ranges)) are in report.json" in b
    assert "<h3 id='cells'>Sweep: 3000 cells</h3>" in b and "<code>summary.cells</code> in report.json" in b
    assert "<th>cells (30 per row)</th>" in b and "<td class='num'>2970-2999</td><td class='num'>3970 to 3999</td>" in b
    assert f"The {MAX_WORST_CELLS} cell(s) with the lowest compliance rate (of 1000 below 100 %)" in b
    assert "and 450 more (report.json: summary.faulted_episodes)" in b  # 500 faulted (every sixth), 50 linked
    assert len(large["summary"]["cells"]) == 3000  # the document keeps every cell


def test_marginals_per_swept_value_and_small_sweeps_unchanged(base):
    grid = _page(_doc(base, 400, lambda k: {"a": k // 20, "b": k % 20}))
    assert grid.count("<th>a</th><th>cells</th>") == 1 and grid.count("<th>b</th><th>cells</th>") == 1
    # a = 0: cells 0-19, episodes 0-19 comply but 0, 3, ... 18 (7 of 20 fail), over 20 valid episodes
    assert "<tr><td class='num'>0</td><td class='num'>20</td><td class='num'>20</td><td class='num'>13/20</td>" in grid
    few = _page(_doc(base, MAX_CELL_ROWS))
    assert "<h3 id='cells'>Sweep: one row per cell</h3>" in few and few.count("<tr><td class='num'>") == MAX_CELL_ROWS
    assert "The table lists" not in few and "the others are in the table and in report.json" in few
