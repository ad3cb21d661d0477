"""Episode validity on the bench: blame on every collision, invalid episodes (the traffic's fault,
exit 5, excluded from compliance), the event rule (a B that leaves the road is not compliant),
the script chart beside the rule, and the report's first screen naming the misbehaving traffic."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import scenarios
from bench.config import BenchConfig
from bench.report.episode import episode_to_json
from bench.report.page import render_html
from bench.report.summary import exit_status, summarize
from bench.report.text import format_summary_table
from bench.run import EpisodeRunner
from scenarios.blame import judge_episode, scenario_geometry
from scenarios.drivers import Driver, lane_steer
from scenarios.zipper import ZipperScenario
from scenarios.zipper.stress import Behaviour

LANES = [(-4.0, 0.0), (0.0, 4.0)]


class OffRoad(Behaviour):
    """The compliant merge between a and c, then straight on off the right edge of the road."""

    def step(self, w, i, info):
        base = self.compliant(w, info["role"])
        if w.y[0, i] < -1.5 or self.mem.get("off"):
            self.mem["off"] = True
            return np.array([base[0], self.steer_to(w, i, -5.0)])
        return base


class BlindC(Driver):
    """Traffic that sees nobody: keeps its lane at 20 m/s."""

    def act_batch(self, world, role):
        i = world.role_index[role]
        return np.stack([np.clip(2.0 * (20.0 - world.v[:, i]), -6.0, 3.0), lane_steer(world, i, -2.0)], -1)


def run_one(controller: str, seed: int, traffic: dict | None = None):
    runner = EpisodeRunner(BenchConfig("zipper_v1", controller, episodes=1, seed=seed, agents="builtin"))
    if traffic:
        runner.drivers.update(traffic)
        runner.core = scenarios.ScenarioCore(runner.sc, 1, runner.params, drivers=runner.drivers,
                                             external=(runner.role,))
    try:
        return runner.run(0)
    finally:
        runner.close()


@pytest.fixture(scope="module")
def records():
    return {
        "offroad": run_one(f"{Path(__file__)}:OffRoad", 0),
        "invalid": run_one(ZipperScenario.stress_behaviours["cut_in_safe"], 0, {"c": BlindC()}),
        "compliant": run_one("builtin:compliant", 0),
    }


def test_a_b_that_leaves_the_road_between_a_and_c_is_not_compliant(records):
    rec = records["offroad"]
    assert rec.terminated_reason == "offroad"
    assert rec.charts["zipper_rule"].verdict == "satisfied"  # the rule alone would pass it
    assert rec.outcome == "violated" and not rec.compliant and not rec.invalid
    (v,) = rec.event_violations
    assert (v["kind"], v["rule"], v["caused_by"]) == ("offroad", "left_road", "b")
    ev = next(e for e in rec.events if e["kind"] == "offroad")
    assert ev["caused_by"] == "b"
    s = summarize([rec, records["compliant"]])
    assert (s["violated"], s["compliant"], s["invalid"], s["exit_status"]) == (1, 1, 0, 1)
    assert "left_road (b)" in format_summary_table(s, [rec])


def test_a_collision_the_traffic_caused_makes_the_episode_invalid(records):
    rec = records["invalid"]
    assert rec.terminated_reason == "collision"
    col = next(e for e in rec.events if e["kind"] == "collision")
    assert (col["caused_by"], col["other"], col["rule"]) == ("c", "b", "rear_end_after_safe_cut_in")
    assert "RSS safe distance" in col["why"]
    assert rec.outcome == "invalid" and rec.invalid and not rec.compliant
    assert rec.invalid_reasons[0]["caused_by"] == "c" and not rec.event_violations
    e = episode_to_json(rec, 0)
    assert e["outcome"] == "invalid" and e["invalid"] and e["invalid_reasons"][0]["rule"] == col["rule"]


def test_invalid_episodes_are_excluded_from_compliance_and_exit_5(records):
    inv, ok, bad = records["invalid"], records["compliant"], records["offroad"]
    s = summarize([inv, ok])
    assert (s["invalid"], s["invalid_episodes"], s["valid_episodes"]) == (1, [inv.episode], 1)
    assert s["compliance"]["n"] == 1 and s["compliance"]["k"] == 1 and s["compliance"]["rate"] == 1.0
    assert s["violated"] == 0 and s["exit_status"] == exit_status(s) == 5
    assert s["collisions_caused_by"] == {"c": 1}
    assert s["traffic_misbehaved"][0]["caused_by"] == "c"
    # a violated valid episode wins over an invalid one; a fault wins over both
    assert summarize([inv, bad])["exit_status"] == 1
    assert exit_status({**s, "faulted": 1}) == 3
    # the first screen: header lines of the table and the HTML banner name who and why
    table = format_summary_table(s, [inv, ok])
    first = table.splitlines()[:2]
    assert first[0].startswith("TRAFFIC MISBEHAVED: 1 of 2 episode(s) invalid")
    assert "c caused the collision (rear_end_after_safe_cut_in)" in first[1]
    assert "INVALID" in table.splitlines()[-1] and "exit status 5" in table
    doc = {"meta": {"scenario": "zipper_v1"}, "summary": s, "episodes": [episode_to_json(r, 0) for r in (inv, ok)]}
    page = render_html(doc)
    banner = page[page.index("<h2 id='summary'>"):][:2000]
    assert "TRAFFIC MISBEHAVED" in banner and "c caused the collision" in banner and "exit status 5" in banner
    assert "caused by <b>c</b> (rear_end_after_safe_cut_in)" in page  # the episode's own section


def test_the_script_chart_is_shown_beside_the_rule(records):
    recs = [records["compliant"]]
    assert recs[0].script_charts == ["zipper_script"]
    s = summarize(recs)
    assert s["script_charts"] == ["zipper_script"] and s["rule_charts"] == ["zipper_rule"]
    head = format_summary_table(s, recs).splitlines()[0]
    assert head.index("zipper_rule") < head.index("zipper_script (script)")


def _car(x, y, n):
    x = np.broadcast_to(np.asarray(x, float), (n,)).copy()
    return {"x": x, "y": np.full(n, float(y)), "heading": np.zeros(n), "v": np.gradient(x, 0.1),
            "length": np.full(n, 4.5), "width": np.full(n, 1.8)}


def test_judge_episode_splits_events_by_culprit():
    n = 50
    t = np.arange(n) * 0.1
    # c rear-ends b in the right lane; a is far ahead; the role under test is b
    st = {"a": _car(300.0 + 15 * t, -2.0, n), "b": _car(60.0 + 5 * t, -2.0, n), "c": _car(40.0 + 12 * t, -2.0, n)}
    k = int(np.argmax(st["c"]["x"] + 3.65 >= st["b"]["x"] - 0.85))
    ev = [{"t": float(t[k]), "kind": "collision", "entities": ["b", "c"]}]
    j = judge_episode(st, t, ev, "b", LANES)
    assert j["events"][0]["caused_by"] == "c" and j["invalid_reasons"][0]["caused_by"] == "c"
    assert j["event_violations"] == []
    # the same collision with c under test: its own fault, an event violation, not invalid
    j2 = judge_episode(st, t, ev, "c", LANES)
    assert j2["invalid_reasons"] == [] and j2["event_violations"][0]["caused_by"] == "c"
    # traffic that leaves the road spoils the episode too
    j3 = judge_episode(st, t, [{"t": 1.0, "kind": "offroad", "entities": ["a"]}], "b", LANES)
    assert j3["invalid_reasons"][0]["rule"] == "left_road" and j3["event_violations"] == []


def test_a_car_parked_by_design_is_not_a_phantom_stop():
    """Stop 41: the overtaking scenarios' parked Other (and the oncoming scenario's absent car, parked behind
    Ego) stood still in every episode and the report called it a phantom stop of the traffic. A scenario names
    the roles that stand by design for an episode's point (``Scenario.parked``); only those are left out."""
    n = 50
    t = np.arange(n) * 0.1
    st = {"ego": _car(10.0 + 10 * t, -2.0, n), "other": _car(100.0, -2.0, n), "third": _car(200.0, 2.0, n)}
    both = judge_episode(st, t, [], "ego", LANES)["phantom_stops"]
    assert sorted(p["entity"] for p in both) == ["other", "third"]
    only = judge_episode(st, t, [], "ego", LANES, parked=("other",))["phantom_stops"]
    assert [p["entity"] for p in only] == ["third"]  # a stop of a car not parked by design is still judged
    ot, onc = scenarios.get("overtaking_v0"), scenarios.get("overtaking_oncoming_v0")
    assert ot.parked({"other.v": 0.0}, None) == ("other",) and ot.parked({"other.v": 10.0}, None) == ()
    assert onc.parked({"other.v": 0.0, "oncoming.present": 0, "oncoming.v": 15.0}, None) == ("other", "oncoming")
    assert onc.parked({"other.v": 8.0, "oncoming.present": 1, "oncoming.v": 15.0}, None) == ()
    assert scenarios.get("zipper_v1").parked({}, None) == ()


def test_scenario_geometry_reads_lanes_and_blocked_boxes():
    core = scenarios.make_batched("zipper_v1", 1)
    sc = scenarios.get("zipper_v1")
    lanes, blocked = scenario_geometry(core.regions, sc.blocked_regions, sc.lanes)
    assert lanes == [(-4.0, 0.0), (0.0, 4.0)] and blocked == [(300.0, 360.0, 0.0, 4.0)]
    # a scenario that declares no lanes: the chart regions of kind lane, each band once
    ot = scenarios.make_batched("overtaking_v0", 1)
    lanes, blocked = scenario_geometry(ot.regions, scenarios.get("overtaking_v0").blocked_regions)
    assert lanes == [(-4.0, 0.0), (0.0, 4.0)] and blocked == []
