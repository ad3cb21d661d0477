"""Reports that explain why, end to end on the bench: B controllers written for these tests (they
stop, cut in, drive into the works) get the failing condition, margin, time and place in
report.json, the table and the HTML; bench traces re-check with a new chart; sweeps give one row
per cell; the typed reader and --quiet."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from agents.run_options import ParamError, parse_params
from bench.config import BenchConfig
from bench.report.api import ReportError, load
from bench.run import run_bench
from tsc_core import read_csv
from tscbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
CTRL = "tests/report_b_controllers.py:"


def bench(tmp_path, controller, episodes=1, params=None, **kw):
    cfg = BenchConfig(scenario="zipper_v1", controller=controller, role="b", episodes=episodes, seed=5,
                      params=params or {"episode_time": 24.0}, agents="builtin")
    out = tmp_path / "report"
    status, summary = run_bench(cfg, out, quiet=True, **kw)
    return status, json.loads((out / "report.json").read_text()), out


@pytest.fixture(scope="module")
def into_works(tmp_path_factory):
    return bench(tmp_path_factory.mktemp("works"), CTRL + "IntoWorks", params={"episode_time": 40.0}, traces=True)


def test_drive_into_the_works_names_nw_the_overlap_and_where(into_works):
    status, doc, out = into_works
    assert status == 1 and doc["schema"] == "tscbench-report/5"
    e = doc["episodes"][0]
    rule = e["charts"]["zipper_rule"]
    ex = rule["explanation"]
    assert rule["verdict"] == "violated" and ex["kind"] == "violated"
    assert rule["failed_nodes"] == ["NW"]  # Q fails there too, harmlessly
    (nw,) = ex["nodes"]
    bad = [f for f in nw["atoms"] if f["holds"] != f["wanted"]]
    assert [f["atom"] for f in bad] == ["overlaps(b, works)"] and bad[0]["unit"] == "m"
    ev = [v for v in e["events"] if v["kind"] == "blocked_area"]
    assert ev and abs(ev[0]["t"] - rule["first_violation"]) <= 0.021  # the monitor agrees with the event
    va = rule["violation_at"]
    assert va["entity"] == "b" and 290 < va["x"] < 300 and va["t"] == rule["first_violation"]
    assert ex["summary"].startswith(f"NW broken at t = {rule['first_violation']:.2f} s: overlaps(b, works) holds")


def test_stopping_b_names_q_and_the_lane_atom(tmp_path, capsys):
    status, doc, out = bench(tmp_path, CTRL + "Stopper")
    rule = doc["episodes"][0]["charts"]["zipper_rule"]
    assert status == 1 and rule["first_violation"] is None and rule["verdict"] == "violated"
    ex = rule["explanation"]
    assert ex["kind"] == "pending" and rule["failed_nodes"] == ["Q"]
    facts = [f for f in ex["nodes"][0]["atoms"] if f["holds"] != f["wanted"]]
    assert facts[0]["atom"] == "b.y < right_lane.y_max"
    assert facts[0]["margin"] == pytest.approx(-doc["episodes"][0]["trajectory"]["entities"]["b"]["y"][-1], abs=1e-6)
    assert rule["violation_at"]["t"] == pytest.approx(doc["episodes"][0]["duration"] - 0.02)
    speeds = doc["episodes"][0]["trajectory"]["entities"]["b"]["v"]
    assert speeds[-1] < 0.1  # it did stop
    page = (out / "report.html").read_text()
    assert "Q not reached" in page and "b.y &lt; right_lane.y_max fails by 2" in page
    assert "data:image/gif;base64," in page and "class='plot-signals'" in page


def test_cut_in_names_who_is_ahead_in_the_table(tmp_path, capsys):
    cfg = BenchConfig(scenario="zipper_v1", controller=CTRL + "CutIn", role="b", episodes=1, seed=5,
                      params={"episode_time": 24.0}, agents="builtin")
    status, summary = run_bench(cfg, tmp_path / "r")
    text = capsys.readouterr().out
    assert status == 1
    why = [ln for ln in text.splitlines() if ln.startswith("  ep 0 zipper_rule:")]
    assert why and "Q not reached" in why[0] and "b.x < a.x - 5 fails by" in why[0]
    assert "m ahead of a)" in why[0]  # b cut in ahead of a
    assert "(at the end)" in text


def test_bench_traces_recheck_with_the_rule_and_a_new_chart(into_works, tmp_path, capsys):
    _, doc, out = into_works
    trace = out / "traces" / "episode-000.csv"
    tr = read_csv(trace)
    e = doc["episodes"][0]
    assert len(tr.t) == e["samples"] and {"a.x", "b.v", "c.heading", "b.width"} <= set(tr.signals)
    assert main(["check", "zipper_rule", str(trace), "--json"]) == 1
    got = json.loads(capsys.readouterr().out.splitlines()[0])
    rule = e["charts"]["zipper_rule"]
    assert got["verdict"] == rule["verdict"] and got["first_violation"] == pytest.approx(rule["first_violation"])
    assert got["robustness"] == pytest.approx(rule["robustness"], abs=1e-6)
    assert got["explanation"]["nodes"][0]["node"] == "NW"
    bv, bx = tr.signals["b.v"], tr.signals["b.x"]
    limit = round(float(bv[bx >= 150].min()) - 0.5, 1)  # b drives faster than this past x = 150
    mine = tmp_path / "slow_zone.yaml"  # a chart of my own: b stays under the limit once past x = 150
    mine.write_text("name: slow_zone\nentities: {b: vehicle}\nchart:\n"
                    f"  node: SLOW\n  view: \"b.x < 150 or b.v < {limit}\"\n")
    assert main(["check", str(mine), str(trace), str(trace)]) == 1
    text = capsys.readouterr().out
    k = int(np.flatnonzero((bx >= 150) & (bv >= limit))[0])
    fails_by = float(bv[k]) - limit
    assert text.count(f"SLOW broken at t = {tr.t[k]:.2f} s") == 2 and f"b.v < {limit} fails by {fails_by:.3g} m/s" in text
    assert "b.x < 150 fails by" in text  # an or: both parts fail, both are named


def test_sweep_one_row_per_cell_and_the_cell_of_each_episode(tmp_path, capsys):
    fixed, swept = parse_params(["episode_time=6:10:4", "reward_period=5"])
    assert fixed == {"reward_period": 5} and swept == {"episode_time": [6, 10]}
    cfg = BenchConfig(scenario="zipper_v1", controller=CTRL + "Stopper", role="b", episodes=2, seed=1,
                      params=fixed, agents="builtin")
    status, summary = run_bench(cfg, tmp_path / "r", sweep=swept)
    text = capsys.readouterr().out
    doc = json.loads((tmp_path / "r" / "report.json").read_text())
    assert [e["episode"] for e in doc["episodes"]] == [0, 1, 2, 3]
    assert [e["cell"] for e in doc["episodes"]] == [0, 0, 1, 1]
    assert [e["seed"] for e in doc["episodes"]] == [1, 2, 1, 2]  # the same seeds in every cell
    assert [round(e["duration"]) for e in doc["episodes"]] == [6, 6, 10, 10]
    cells = doc["summary"]["cells"]
    assert [c["params"]["episode_time"] for c in cells] == [6, 10] and all(c["episodes"] == 2 for c in cells)
    assert all(len(c["ci95"]) == 2 for c in cells) and doc["meta"]["sweep"] == {"episode_time": [6, 10]}
    assert "sweep: one row per cell" in text
    page = (tmp_path / "r" / "report.html").read_text()
    assert "Sweep: one row per cell" in page and page.count("<tr><td class='num'>") >= 2
    rows = [ln for ln in text.splitlines()[text.splitlines().index("sweep: one row per cell") + 3:] if ln.strip()]
    assert len(rows) >= 2 and rows[0].split()[:2] == ["0", "6"] and rows[1].split()[:2] == ["1", "10"]


@pytest.mark.parametrize("bad", ["x=1,,2", "x=1:0:1", "x=0:1:0", "x=a:b:c", "=3", "x=0:1e9:1"])
def test_bad_sweeps_are_usage_errors(bad):
    with pytest.raises(ParamError):
        parse_params([bad])


def test_cli_sweep_with_a_bad_cell_exits_2(tmp_path, capsys):
    assert main(["run", "zipper_v1", "--controller", CTRL + "Stopper", "--agents", "builtin",
                 "--param", "episode_time=5,-1", "--out", str(tmp_path / "r")]) == 2
    assert "cell 1" in capsys.readouterr().err


def test_quiet_prints_the_result_line_and_the_report_path(tmp_path, capsys):
    out = tmp_path / "q"
    assert main(["run", "zipper_v1", "--controller", CTRL + "Stopper", "--agents", "builtin", "--episodes", "1",
                 "--param", "episode_time=5", "--out", str(out), "--quiet"]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2 and lines[0].startswith("result: FAIL") and str(out / "report.json") in lines[1]


def test_typed_reader(into_works, tmp_path):
    _, doc, out = into_works
    rep = load(out)
    assert rep.schema == "tscbench-report/5" and rep.summary.episodes == 1 and rep.summary.exit_status == 1
    (ep,) = rep.violated()
    rule = ep.charts["zipper_rule"]
    assert rule.failed_nodes == ["NW"] and rule.when == pytest.approx(rule.first_violation)
    assert rule.why.startswith("NW broken") and rule.robustness < 0
    assert [v.kind for v in rep.events()] == [v["kind"] for v in doc["episodes"][0]["events"]]
    rows = rep.rows("charts")
    assert len(rows) == len(doc["episodes"][0]["charts"]) and "raw" not in rows[0]
    assert math.isfinite(rows[0]["robustness"])
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="needs pandas"):
            rep.to_pandas()
    else:
        df = rep.to_pandas("charts")
        assert list(df["chart"]) == [r["chart"] for r in rows]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"schema": "something/9"}))
    with pytest.raises(ReportError, match="bad.json: schema 'something/9'"):
        load(bad)
    bad.write_text("{not json")
    with pytest.raises(ReportError, match="not a JSON report"):
        load(bad)


def test_infos_carry_named_statuses():
    import scenarios
    from tsc_core import Status

    env = scenarios.make("zipper_v1", controllers={"a": "compliant", "c": "compliant"})
    _, infos = env.reset(seed=0)
    st = infos["b"]["tsc"]["zipper_rule/status"]
    assert isinstance(st, Status) and st.name in {s.name for s in Status} and st == int(st)
    _, _, _, _, infos = env.step({"b": np.zeros(2, dtype=np.float32)})
    assert all(isinstance(v, Status) for k, v in infos["b"]["tsc"].items() if k.endswith("/status"))
    flat = scenarios.make("zipper_v1", controllers={"a": "compliant", "c": "compliant"}, info_layout="flat")
    _, infos = flat.reset(seed=0)
    assert type(infos["b"]["tsc/zipper_rule/status"]) is int  # TorchRL's wrapper wants plain numbers
