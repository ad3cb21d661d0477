"""``tscbench train --keep traffic+probe``'s probe worlds (issue 21, stop 39): ``zipper_v1``'s
``keep_probe`` draws, ``evaluate(at=...)`` places them, ``probe_metrics`` counts them as the bench's
judge does, and the standstill-gap charts ``zipper_gap_a`` / ``zipper_gap_c`` hold exactly where
their definition says."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import scenarios
from agents.evaluate import PROBE_SEED, evaluate, probe_metrics
from scenarios.blame import judge_episode, scenario_geometry
from scenarios.controller_spec import make_driver
from scenarios.safety import LANE_OVERLAP
from scenarios.zipper.training import standing_probe

ROOT = Path(__file__).resolve().parents[1]
SC = scenarios.get("zipper_v1")


def _brake(obs: np.ndarray) -> np.ndarray:
    return np.tile([-4.0, 0.0], (len(obs), 1))


def _drive(obs: np.ndarray) -> np.ndarray:
    return np.tile([1.0, 0.0], (len(obs), 1))


def test_the_probe_worlds_are_seeded_and_inside_their_ranges():
    specs, pts = standing_probe(200, 5)
    assert specs == {"b": "stand"} and SC.keep_probe(200, 5) == (specs, pts)
    assert standing_probe(200, 6)[1] != pts and len(pts) == 200
    for p in pts:
        assert 100 <= p["b.x"] <= 290 and -2.3 <= p["b.y"] <= -1.0 and abs(p["b.heading"]) <= 0.1 and p["b.v"] == 0
        gap = p["b.x"] - p["c.x"] - 4.5
        assert 0 <= p["c.v"] <= 14 and p["c.v"] ** 2 / 6 + 3 <= gap <= 60  # c can stop at 3 m/s^2, 3 m to spare
        assert 40 <= p["a.x"] - p["b.x"] <= 150 and 8 <= p["a.v"] <= 15
        assert abs(p["a.y"] + 2) <= 0.3 and abs(p["c.y"] + 2) <= 0.3


def test_a_reset_at_a_probe_point_places_every_car_there():
    """What evaluate(at=...) does per world (test_probe_metrics_count_as_the_bench_judges compares
    its figures with a plain loop placed this way)."""
    _, pts = standing_probe(5, 9)
    core = scenarios.ScenarioCore(SC, 5, SC.params_cls.from_kwargs(episode_time=1.0), drivers={}, external=("a", "b", "c"))
    core.reset(seed=3)
    for w, p in enumerate(pts):
        core.reset(seed=[3 + w], mask=np.arange(5) == w, at=p)
    for w, p in enumerate(pts):
        for j, r in enumerate(core.roles):
            assert core.state.x[w, j] == p[f"{r}.x"] and core.state.y[w, j] == p[f"{r}.y"]
            assert core.state.v[w, j] == p[f"{r}.v"] and core.state.heading[w, j] == p[f"{r}.heading"]
        assert core.points[w]["b.x"] == p["b.x"]
    with pytest.raises(ValueError, match="3 points for 5 worlds"):
        evaluate("zipper_v1", {"a": _brake, "b": _brake, "c": _brake}, {}, {}, 5, at=pts[:3])


def _reference(policy, n: int) -> tuple[int, int]:
    """Caused worlds and phantom stops of a plain loop over a core placed at the probe points,
    judged as the bench judges an episode (scenarios.blame.judge_episode, scenarios.safety)."""
    from scenarios.safety import phantom_stops

    specs, pts = standing_probe(n, PROBE_SEED)
    params = SC.params_cls.from_kwargs(episode_time=20.0, action_repeat=5)
    core = scenarios.ScenarioCore(SC, n, params, drivers={"b": make_driver(specs["b"], "zipper_v1", "b")},
                                  external=("a", "c"))
    core.reset(seed=PROBE_SEED)
    for w, p in enumerate(pts):
        core.reset(seed=[PROBE_SEED + w], mask=np.arange(n) == w, at=p)
    fields = ("x", "y", "heading", "v", "length", "width")
    rec, times, events = [{f: np.array(getattr(core.state, f)) for f in fields}], [np.array(core.t)], {}
    alive, end, k = np.ones(n, bool), np.zeros(n, int), 0
    while alive.any():
        res = core.step(np.stack([policy(core.obs[r]) for r in ("a", "c")], axis=1))
        k += 1
        rec.append({f: np.array(getattr(core.state, f)) for f in fields})
        times.append(np.array(core.t))
        ended = alive & (res.terminated | res.truncated)
        for b in np.flatnonzero(ended):
            events[b] = [{"t": float(core.t[b]), "kind": kind, "entities": [r for j, r in enumerate(core.roles) if flags[b, j]]}
                         for kind, flags in (("collision", core.collision), ("offroad", core.offroad),
                                             ("blocked_area", core.blocked)) if flags[b].any()]
        end[ended] = k
        alive &= ~ended
    lanes, blocked = scenario_geometry(core.regions, SC.blocked_regions, SC.lanes)
    caused = stops = 0
    for b in range(n):
        m = end[b] + 1
        states = {r: {f: np.array([rec[i][f][b, j] for i in range(m)]) for f in fields} for j, r in enumerate(core.roles)}
        t = np.array([times[i][b] for i in range(m)])
        stops += len(phantom_stops(states, t, ["a", "c"], lanes, blocked))
        if events.get(b):
            judged = judge_episode(states, t, events[b], "b", lanes, blocked)
            caused += any(e["caused_by"] in ("a", "c") for e in judged["invalid_reasons"] + judged["event_violations"])
    return caused, stops


@pytest.mark.parametrize("policy", [_brake, _drive])
def test_probe_metrics_count_as_the_bench_judges(policy):
    """A c (and a) that drives on hits the standing b in every world; one that brakes at once hits
    nothing, and its a, braking on a free road ahead of b, makes phantom stops: the figures equal a
    plain loop's, judged by the bench's rules."""
    n = 12
    m = probe_metrics("zipper_v1", {"a": policy, "c": policy}, {"episode_time": 20.0, "action_repeat": 5,
                                                               "spawn_blocking": 0.5}, n)
    caused, stops = _reference(policy, n)
    assert (m["traffic/probe_caused"], m["traffic/probe_stops"]) == (caused, stops)
    if policy is _drive:
        assert caused == n
    else:
        assert caused == 0 and stops > 0


def test_keep_traffic_probe_is_refused_where_a_scenario_has_no_probe(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "tscbench", "train", "overtaking_v0", "--steps", "256", "--keep", "traffic+probe",
                           "--reward-check", "off", "--out", str(tmp_path / "o")], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode != 0 and "declares no probe worlds" in proc.stderr, proc.stderr[-800:]
    assert not (tmp_path / "o").exists()


def _gap_ok(s: dict, me: str, others: tuple[str, ...], rss: bool = False) -> np.ndarray:
    """The standstill-gap view from its definition: every car sharing a lane band with ``me`` (both
    footprints overlap the band by more than 0.2 m, as scenarios.safety: the lanes shrunk by 0.2 m)
    whose rear axle is at least 4.5 m ahead keeps a bumper gap of at least 2 m (cars at heading 0);
    with ``rss`` the safe-distance charts' view: the gap is at least the RSS distance
    (scenarios.safety.RSS: rho 0.5 s, a 2, b_min 4, b_max 6 m/s^2)."""
    def inside(r, lane):
        lo, hi = s[r]["y"] - 0.9, s[r]["y"] + 0.9
        return np.minimum(hi, lane[1]) - np.maximum(lo, lane[0]) > LANE_OVERLAP

    ok = np.ones(len(s[me]["x"]), bool)
    for j in others:
        share = np.zeros_like(ok)
        for lane in SC.lanes:
            share |= inside(me, lane) & inside(j, lane)
        dx = s[j]["x"] - s[me]["x"]
        vr, vf = s[me]["v"], s[j]["v"]
        need = vr * 0.5 + 0.25 + (vr + 1) * (vr + 1) / 8 - vf * vf / 12 if rss else 2.0
        ok &= ~share | (dx < 4.5) | (dx - 4.5 >= need)
    return ok


@pytest.mark.parametrize("me,chart", [("a", "gap"), ("c", "gap"), ("b", "gap"), ("b", "safe"), ("a", "safe"),
                                      ("c", "safe")])
def test_the_gap_charts_hold_where_their_definition_says(me, chart):
    """zipper_gap_a / _b / _c's and zipper_safe_a / _b / _c's view at every sample of generated
    states (cars at heading 0, close behind and beside each other) against the definition (b's two:
    stop 40)."""
    n = 4000
    rng = np.random.default_rng({"a": 21, "c": 22, "b": 23}[me] + (10 if chart == "safe" else 0))
    core = scenarios.ScenarioCore(SC, n, SC.params_cls(), external=("a", "b", "c"))
    core.reset(seed=0)
    x0 = rng.uniform(50.0, 250.0, n)
    s = {}
    for r in "abc":
        x = x0 if r == me else x0 + rng.uniform(-10.0, 12.0, n)
        y = rng.choice([-2.0, 2.0, -0.5, 0.5, -1.1, 1.1, 0.0], n) + rng.uniform(-0.3, 0.3, n)
        s[r] = {"x": x, "y": y, "v": rng.uniform(0.0, 5.0, n)}
        core._buf[:, :4, core.role_index[r]] = np.stack([x, y, np.zeros(n), s[r]["v"]], axis=1)
    vals, _ = core.compiled[f"zipper_{chart}_{me}"].view_values(core.signals)
    holds = np.broadcast_to(np.asarray(vals[0]).reshape(-1), (n,))
    want = _gap_ok(s, me, tuple(r for r in "abc" if r != me), rss=chart == "safe")
    assert np.array_equal(holds, want)
    assert 200 < (~want).sum() < n - 200  # both outcomes are well represented


def test_probe_metrics_count_scripted_traffic_the_same_way():
    """``traffic=`` puts drivers where policies would be and counts them as trained roles: the scripted
    reactive A and C stop behind the standing b in every world and make no phantom stop."""
    m = probe_metrics("zipper_v1", {}, {"episode_time": 20.0, "action_repeat": 5}, 12,
                      traffic={"a": "reactive", "c": "reactive"})
    assert m == {"traffic/probe_stops": 0, "traffic/probe_caused": 0}
    hit = probe_metrics("zipper_v1", {"a": _drive}, {"episode_time": 20.0, "action_repeat": 5}, 12,
                        traffic={"c": "reactive"})
    assert hit["traffic/probe_caused"] == 0  # a drives ahead of b on a free road: nobody it could hit


def test_the_lane_chart_of_b_holds_where_its_definition_says():
    """zipper_lane_b (stop 40): b's rear axle within 0.5 m of a lane centre (y = -2 or 2), on generated
    states across the whole road."""
    n = 4000
    rng = np.random.default_rng(24)
    core = scenarios.ScenarioCore(SC, n, SC.params_cls(), external=("a", "b", "c"))
    core.reset(seed=0)
    y = rng.uniform(-3.5, 3.5, n)
    core._buf[:, :4, core.role_index["b"]] = np.stack([rng.uniform(50.0, 250.0, n), y, rng.uniform(-0.1, 0.1, n),
                                                       rng.uniform(0.0, 15.0, n)], axis=1)
    vals, _ = core.compiled["zipper_lane_b"].view_values(core.signals)
    holds = np.broadcast_to(np.asarray(vals[0]).reshape(-1), (n,))
    want = (np.abs(y + 2.0) < 0.5) | (np.abs(y - 2.0) < 0.5)
    assert np.array_equal(holds, want)
    assert 500 < want.sum() < n - 500


def test_the_pace_chart_of_b_holds_where_its_definition_says():
    """zipper_pace_b (stop 40): b at v >= 5 m/s, or a car in its lane band whose rear axle is at most
    34.5 m ahead, or b in the left band with its front (x + 3.65) before the works' end and the works
    start at most 30 m ahead of it (cars at heading 0, 1.8 m wide)."""
    n = 4000
    rng = np.random.default_rng(25)
    core = scenarios.ScenarioCore(SC, n, SC.params_cls(), external=("a", "b", "c"))
    core.reset(seed=0)
    xb = rng.uniform(200.0, 380.0, n)
    s = {}
    for r in "abc":
        x = xb if r == "b" else xb + rng.uniform(-20.0, 50.0, n)
        y = rng.choice([-2.0, 2.0, -0.5, 0.5, 0.0], n) + rng.uniform(-0.3, 0.3, n)
        s[r] = {"x": x, "y": y, "v": rng.uniform(0.0, 8.0, n)}
        core._buf[:, :4, core.role_index[r]] = np.stack([x, y, np.zeros(n), s[r]["v"]], axis=1)
    vals, _ = core.compiled["zipper_pace_b"].view_values(core.signals)
    holds = np.broadcast_to(np.asarray(vals[0]).reshape(-1), (n,))

    def band(r, lane):
        return np.minimum(s[r]["y"] + 0.9, lane[1]) - np.maximum(s[r]["y"] - 0.9, lane[0]) > LANE_OVERLAP

    want = s["b"]["v"] >= 5.0
    for j in "ac":
        share = np.zeros(n, bool)
        for lane in SC.lanes:
            share |= band("b", lane) & band(j, lane)
        dx = s[j]["x"] - xb
        want |= share & (dx > 0) & (dx <= 34.5)
    want |= band("b", SC.lanes[1]) & (xb + 3.65 < 360.0) & (300.0 - xb - 3.65 <= 30.0)
    assert np.array_equal(holds, want)
    assert 300 < (~want).sum() < n - 300
