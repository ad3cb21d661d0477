"""Every JSON output of every command parses with a strict parser (issue 25, item 3).

Python's ``json.loads`` reads ``NaN``, ``Infinity`` and ``-Infinity``; no other JSON reader does.
Each test here runs one command small, then reads every ``*.json`` file and every line of every
``*.jsonl`` file it wrote (and its JSON on stdout) with :func:`tsc_core.io.strictjson.loads_strict`,
which refuses those tokens. Where a command can meet a non-finite number (a falsify evaluation, a
training summary), the number is forced in and must come out as ``null`` with the reason beside
it (``KEY_nonfinite``), never as a string such as ``"inf"``.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import pytest

from tsc_core.io.strictjson import loads_strict
from tscbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
ZIP = ROOT / "agents" / "checkpoints" / "zipper_v1"
FAST = ["--agents", "builtin", "--param", "episode_time=0.2", "--episodes", "1", "--quiet"]


@pytest.fixture(autouse=True)
def _plain_html(monkeypatch):
    import bench.report.document as report_mod

    monkeypatch.setattr(report_mod, "write_report", functools.partial(report_mod.write_report, max_detailed_episodes=0))


def cli(capsys, *args: str) -> tuple[int, str, str]:
    status = main(list(args))
    out, err = capsys.readouterr()
    return status, out, err


def strict_tree(folder: Path) -> list[str]:
    """Parse every JSON file and JSON-lines line under ``folder`` strictly; the files read."""
    seen = []
    for p in sorted(folder.rglob("*")):
        if p.suffix == ".json":
            loads_strict(p.read_text())
        elif p.suffix == ".jsonl":
            for ln in p.read_text().splitlines():
                loads_strict(ln)
        else:
            continue
        seen.append(p.relative_to(folder).as_posix())
    return seen


def no_nonfinite_strings(obj, where: str = "") -> None:
    """No value is a stand-in string for a non-finite number (the old ``"inf"`` encoding)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if not str(k).endswith("_nonfinite"):
                no_nonfinite_strings(v, f"{where}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            no_nonfinite_strings(v, f"{where}[{i}]")
    else:
        assert obj not in ("inf", "-inf", "nan", "Infinity", "-Infinity", "NaN"), where


def test_run_and_sweep_outputs_are_strict(capsys, tmp_path):
    status, _, err = cli(capsys, "run", "zipper_v1", "--controller", "compliant", *FAST, "--traces",
                         "--param", "collision_penalty=1,2", "--out", str(tmp_path / "sw"))
    assert status in (0, 1), err
    assert strict_tree(tmp_path / "sw") == ["report.json"]  # the journal is removed at the end
    doc = loads_strict((tmp_path / "sw" / "report.json").read_text())
    assert len(doc["episodes"]) == 2 and {e["cell"] for e in doc["episodes"]} == {0, 1}


def test_stress_eval_reward_check_params_and_check_outputs_are_strict(capsys, tmp_path):
    status, _, err = cli(capsys, "stress", "zipper_v1", "--agents", "builtin", "--episodes", "1", "--quiet",
                         "--behaviour", "random_actions", "--out", str(tmp_path / "st"))
    assert status in (0, 1, 3), err
    assert "stress.json" in strict_tree(tmp_path / "st")
    status, line, err = cli(capsys, "eval", "zipper_v1", "--agents", str(ZIP), "--episodes", "1", "--quiet",
                            "--param", "episode_time=0.3", "--episode-returns")
    assert status == 0, err
    assert loads_strict(line)["scenario"] == "zipper_v1" and len(line.strip().splitlines()) == 1
    status, text, err = cli(capsys, "reward-check", "zipper_v1", "--role", "b", "--episodes", "1", "--quiet",
                            "--param", "episode_time=0.2", "--json")
    assert status in (0, 1), err
    loads_strict(text)
    status, text, err = cli(capsys, "params", "zipper_v1", "--json")
    assert status == 0, err
    loads_strict(text)
    cli(capsys, "run", "zipper_v1", "--controller", "compliant", *FAST, "--traces", "--out", str(tmp_path / "tr"))
    chart = ROOT / "tsc_core" / "charts" / "zipper_rule.yaml"
    status, lines, err = cli(capsys, "check", str(chart), str(tmp_path / "tr" / "traces" / "episode-000.csv"), "--json")
    assert lines.strip(), err
    for ln in lines.splitlines():
        loads_strict(ln)


def test_falsify_writes_null_with_the_reason_for_non_finite_numbers(capsys, tmp_path, monkeypatch):
    """A falsify evaluation with an infinite robustness (a premise never met) and a NaN wall time:
    falsify.json, the journal a crash keeps and explanation.json hold null + reason, no "inf"."""
    import bench.falsify.search as falsify
    from bench.falsify.outputs import NOTES

    real = falsify.Evaluator.__call__
    calls = []

    def with_non_finite(self, points):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("stop after the first batch")
        results = real(self, points)
        for r in results:
            r["robustness"] = {c: math.inf for c in r["robustness"]}
            r["wall_s"] = math.nan
        return results

    monkeypatch.setattr(falsify.Evaluator, "__call__", with_non_finite)
    args = ["falsify", "zipper_v1", "--controller", "compliant", "--agents", "builtin", "--budget", "4", "--quiet",
            "--method", "random", "--popsize", "2", "--param", "episode_time=0.2"]
    status, _, err = cli(capsys, *args, "--out", str(tmp_path / "crash"))
    assert status == 4, err
    seen = strict_tree(tmp_path / "crash")
    assert "falsify.json" in seen and "falsify.evaluations.jsonl" in seen
    for ln in (tmp_path / "crash" / "falsify.evaluations.jsonl").read_text().splitlines():
        rec = loads_strict(ln)
        assert rec["robustness"] == {"zipper_rule": None, "zipper_rule_nonfinite": "inf",
                                     "zipper_rule_note": NOTES["robustness"]["inf"]}, rec["robustness"]
        assert rec["wall_s"] is None and rec["wall_s_nonfinite"] == "nan"
        no_nonfinite_strings(rec)
    doc = loads_strict((tmp_path / "crash" / "falsify.json").read_text())
    assert doc["partial"] is True
    for e in doc["evaluations_list"]:  # null, the strict writer's marker, and the reason in words
        assert e["robustness"]["zipper_rule"] is None and e["robustness"]["zipper_rule_note"].startswith("+inf: ")
    assert doc["best_robustness"]["zipper_rule_note"] == NOTES["robustness"]["inf"]
    no_nonfinite_strings(doc)
    calls.clear()
    status, _, err = cli(capsys, *[a if a != "4" else "2" for a in args], "--out", str(tmp_path / "ok"))
    assert status in (0, 1), err
    seen = strict_tree(tmp_path / "ok")
    assert "falsify.json" in seen and "falsify.evaluations.jsonl" not in seen
    doc = loads_strict((tmp_path / "ok" / "falsify.json").read_text())
    no_nonfinite_strings(doc)
    for p in (tmp_path / "ok").rglob("explanation.json"):
        no_nonfinite_strings(loads_strict(p.read_text()))


def test_train_outputs_are_strict(capsys, tmp_path, monkeypatch):
    """Every file of a tiny training run (meta.json of the checkpoint and its snapshot, log.jsonl,
    eval.json, the saved state's summary), with a NaN forced into the summary's config."""
    import agents.train_state as train_state

    real = train_state.save_state

    def nan_in_config(folder, state):
        state = dict(state)
        state["config"] = {**state["config"], "forced_nan": math.nan}
        return real(folder, state)

    monkeypatch.setattr(train_state, "save_state", nan_in_config)
    out = tmp_path / "run"
    status, _, err = cli(capsys, "train", "overtaking_v0", "--steps", "640", "--eval-every", "640", "--eval-episodes", "1",
                         "--final-episodes", "1", "--num-envs", "4", "--updates-per-batch", "1", "--state-every", "640",
                         "--reward-check", "off", "--out", str(out))
    assert status == 0, err
    seen = strict_tree(out)
    for f in ("ego/meta.json", "eval.json", "log.jsonl"):
        assert f in seen, seen
    if (out / "state" / "state.json").exists():
        summary = loads_strict((out / "state" / "state.json").read_text())
        assert summary["config"]["forced_nan"] is None and summary["config"]["forced_nan_nonfinite"] == "nan"


# ----------------------------------------------------------------------------- drawings follow the params


def test_report_drawings_follow_the_episodes_works_x(capsys, tmp_path):
    """Issue 22: ZipperParams.works_x moves the works; report.html's chart drawings showed them at
    300 m whatever the episode ran with. The page's drawings now use the episode's own regions."""
    status, _, err = cli(capsys, "run", "zipper_v1", "--controller", "compliant", *FAST, "--param", "works_x=200",
                         "--out", str(tmp_path / "moved"))
    assert status in (0, 1), err
    page = (tmp_path / "moved" / "report.html").read_text()
    assert "works : area, x ∈ [200, 260]" in page and "x ∈ [300, 360]" not in page
    status, _, err = cli(capsys, "run", "zipper_v1", "--controller", "compliant", *FAST, "--param", "works_x=200,250",
                         "--out", str(tmp_path / "sweep"))
    page = (tmp_path / "sweep" / "report.html").read_text()
    assert "the episodes ran with other regions" in page and "x ∈ [300, 360]" in page


def test_each_detailed_episode_draws_its_own_works():
    from bench.report.page import SharedFigures, episode_html, files_for
    from scenarios.zipper import ZipperScenario

    files = ZipperScenario.chart_files()
    moved = {"works": {"x_min": 420.0, "x_max": 480.0, "y_min": 0.0, "y_max": 4.0}}
    cache: dict = {}
    got = files_for(files, moved, cache)
    assert got["zipper_rule"].regions["works"]["x_min"] == 420.0 and files["zipper_rule"].regions["works"]["x_min"] == 300.0
    assert files_for(files, moved, cache) is got  # one rebuild per distinct geometry
    assert files_for(files, {"works": dict(files["zipper_rule"].regions["works"])})["zipper_rule"] is files["zipper_rule"]
    assert files_for(files, {"works": "garbage"})["zipper_rule"] is files["zipper_rule"]
    ep = {"episode": 3, "outcome": "violated", "policies": {}, "seed": 0, "role_under_test": "b", "controller": "x",
          "duration": 1.0, "samples": 10, "dt": 0.1, "terminated_reason": "time", "clipped_steps": 0, "min_gaps": {},
          "charts": {"zipper_rule": {"verdict": "violated", "failed_nodes": ["Q"], "switching_points": [],
                                     "first_violation": 0.5, "cause": None}},
          "faults": [], "events": [], "regions": moved}
    shared = SharedFigures(None)
    html_moved = "\n".join(episode_html(ep, None, got, draw=False, shared=shared))
    html_own = "\n".join(episode_html({**ep, "episode": 4}, None, files, draw=False, shared=shared))
    assert "x ∈ [420, 480]" in html_moved and "x ∈ [300, 360]" in html_own  # not linked to each other's drawing
