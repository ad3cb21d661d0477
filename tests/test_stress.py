"""The stress suite (``tscbench stress``): every behaviour runs against the scripted and the
shipped traffic (one episode each), the table and stress.json agree, the exit status follows the
traffic's record; the behaviours do what their table says and are deterministic per seed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import scenarios.zipper.stress as stress_mod
from bench.config import BenchConfig
from bench.run import EpisodeRunner
from bench.stress import run_stress
from scenarios.zipper import ZipperScenario
from scenarios.zipper.stress import BEHAVIOURS
from tscbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
SUITE = BEHAVIOURS
SPECS = ZipperScenario.stress_behaviours  # what the declaration lists: name -> controller spec


def test_the_suite_is_named_and_documented():
    assert len(SUITE) >= 12
    assert list(SPECS) == list(SUITE)  # the declaration lists the module's behaviours, in its order
    assert SPECS == {n: f"scenarios.zipper.stress:{cls.__name__}" for n, cls in SUITE.items()}
    doc = stress_mod.__doc__
    page = (ROOT / "docs" / "stress.md").read_text()
    for name in SUITE:
        assert f"\n{name} " in doc, name
        assert f"`{name}`" in page, name


def _check_doc(doc: dict, episodes: int) -> None:
    rows = doc["behaviours"]
    assert list(rows) == list(SUITE)
    for name, r in rows.items():
        assert r["episodes"] == episodes == len(r["episodes_detail"])
        assert r["collisions"] == sum(r["collisions_caused_by"].values()), name
        assert r["collisions_by_traffic"] + r["collisions_by_role_under_test"] == r["collisions"]
        for d in r["episodes_detail"]:
            for c in d["collisions"]:
                assert c["caused_by"] in ("a", "b", "c") and c["rule"] and c["why"]
            # an episode is invalid exactly when the traffic caused its event
            traffic_fault = any(c["caused_by"] != "b" for c in d["collisions"]) or any(
                e["caused_by"] not in (None, "b") for e in d["other_events"])
            assert (d["outcome"] == "invalid") == (traffic_fault and not d["faults"]), (name, d)
        assert sum(r["verdicts"]["zipper_rule"].values()) == episodes
        assert r["faulted"] == 0, name  # the behaviours themselves never fault
    tot = doc["totals"]
    assert tot["episodes"] == episodes * len(SUITE)
    bad = tot["collisions_by_traffic"] + tot["phantom_stops_total"]
    assert doc["exit_status"] == (5 if bad else 0)


@pytest.mark.parametrize("agents", ["builtin", "shipped"])
def test_stress_cli_one_episode_per_behaviour(agents, tmp_path, capsys):
    out = tmp_path / agents
    args = ["stress", "zipper_v1", "--episodes", "1", "--seed", "7", "--out", str(out), "--quiet"]
    if agents == "builtin":
        args += ["--agents", "builtin"]
    status = main(args)
    text = capsys.readouterr().out
    doc = json.loads((out / "stress.json").read_text())
    assert doc["schema"] == "tscbench-stress/1" and status == doc["exit_status"]
    assert doc["meta"]["seed"] == 7 and doc["meta"]["role_under_test"] == "b"
    _check_doc(doc, 1)
    for name, r in doc["behaviours"].items():
        line = next(ln for ln in text.splitlines() if ln.startswith(name + " "))
        assert line.split()[1:6] == [str(r["episodes"]), str(r["collisions_by_role_under_test"]),
                                     str(r["collisions_by_traffic"]), str(r["near_misses"]),
                                     str(r["phantom_stops_total"])]
    assert f"exit status {status}" in text


def test_stress_is_reproducible_on_one_core_and_rejects_bad_arguments(tmp_path, capsys, monkeypatch):
    import scenarios.base

    cores = []
    real = scenarios.base.ScenarioCore.__init__
    monkeypatch.setattr(scenarios.base.ScenarioCore, "__init__", lambda self, *a, **kw: (cores.append(1), real(self, *a, **kw))[1])
    suite = ["random_actions", "late_merge"]
    a = run_stress("zipper_v1", agents="builtin", episodes=1, seed=3, out=None, behaviours=suite)
    assert len(cores) == 1  # the suite's behaviours share the core of its plan (issue 23: one per process)
    b = run_stress("zipper_v1", agents="builtin", episodes=1, seed=3, out=None, behaviours=suite[::-1])
    # the same rows in either order: a behaviour's episodes do not depend on what ran on the core before
    assert json.dumps(a["behaviours"], sort_keys=True) == json.dumps(b["behaviours"], sort_keys=True)
    assert a["totals"] == b["totals"] and a["meta"] == {**b["meta"], "behaviours": suite}
    assert main(["stress", "overtaking_v0", "--out", str(tmp_path)]) == 2
    assert "no stress behaviours for scenario 'overtaking_v0'" in capsys.readouterr().err
    assert main(["stress", "zipper_v1", "--behaviour", "nope", "--out", str(tmp_path)]) == 2
    assert "unknown behaviour(s) nope" in capsys.readouterr().err
    assert main(["stress", "zipper_v1", "--episodes", "0", "--out", str(tmp_path)]) == 2


def _episode(name: str, seed: int = 0):
    runner = EpisodeRunner(BenchConfig("zipper_v1", SPECS[name], episodes=1, seed=seed,
                                       agents="builtin"))
    try:
        return runner.run(0)
    finally:
        runner.close()


def test_behaviours_do_what_the_table_says():
    rec = _episode("brake6_twice")
    v, t = rec.states["b"]["v"], rec.t
    acc = np.diff(v) / np.diff(t)
    stops = np.flatnonzero((v[1:] < 0.05) & (v[:-1] >= 0.05))
    assert len(stops) == 2 and acc.min() == pytest.approx(-6.0, abs=0.05)
    assert np.all(rec.states["b"]["y"][stops] < -1.0)  # both stops on the right lane, after the merge

    rec = _episode("crawl_early")
    y, v = rec.states["b"]["y"], rec.states["b"]["v"]
    k = int(np.argmax(y < 0))
    assert 0 < rec.t[k] < 8.0 and rec.states["b"]["x"][k] < 200.0  # merges early, well before the merge zone
    assert abs(v[-1] - 3.0) < 0.1

    rec = _episode("never_merge_stop")
    b = rec.states["b"]
    assert b["y"].min() > 1.0 and b["v"][-1] < 0.05 and b["x"][-1] + 3.65 < 300.0

    rec = _episode("straddle_stop")
    b = rec.states["b"]
    assert b["v"][-1] < 0.05 and b["y"][-1] - 0.9 < -0.2 < 0.2 < b["y"][-1] + 0.9  # over the line both ways

    rec = _episode("line_rider")
    b = rec.states["b"]
    on_line = (b["x"] > 90.0) & (b["x"] + 2.25 + 1.4 < 300.0 - 25.0)
    assert on_line.sum() > 100 and np.abs(b["y"][on_line]).max() < 0.2 and b["v"][on_line].max() < 8.3
    assert b["y"][-1] < -1.5  # merged in the end

    rec = _episode("stop_go_right")
    b = rec.states["b"]
    stops = np.flatnonzero((b["v"][1:] < 0.05) & (b["v"][:-1] >= 0.05))
    assert len(stops) >= 3 and np.all(b["y"][stops] < -1.5)  # repeated stops, on the right lane


def test_behaviours_are_deterministic_per_seed():
    info = {"t": 0.0, "seed": 5, "role": "b", "roles": ("a", "b", "c"), "dt": 0.1, "params": None,
            "regions": EpisodeRunner(BenchConfig("zipper_v1", "builtin:compliant", agents="builtin")).core.regions,
            "state": {r: {"x": x, "y": y, "heading": 0.0, "v": 12.0, "length": 4.5, "width": 1.8}
                      for r, x, y in (("a", 80.0, -2.0), ("b", 50.0, 2.0), ("c", 20.0, -2.0))}}

    def actions(seed):
        beh = SUITE["random_actions"]()
        beh.reset({**info, "seed": seed})
        return [beh.act(np.zeros(18), {**info, "t": 0.1 * k}).tolist() for k in range(40)]

    assert actions(5) == actions(5)
    assert actions(5) != actions(6)
