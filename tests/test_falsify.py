"""Declared parameter spaces, ``--at`` replays and ``tscbench falsify`` (issue 22)."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import numpy as np
import pytest

import scenarios
from bench.falsify.objective import atom_robustness, literals, objective_value, scales_from
from scenarios.space import SpaceError, format_point, parse_point, space_of
from tscbench.cli import main

CTRL = "tests/falsify_controllers.py"
SHORT = ["--agents", "builtin", "--param", "episode_time=10", "--param", "action_repeat=2"]


# ---------------------------------------------------------------------------------------------
# The first versions' spawns (copied from the scenarios before issue 22): the declared draws must
# give them bit for bit, and leave the generator where they left it


def _old_zipper(rng, s=0.0):
    u = rng.uniform(size=(3, 4))
    x = np.array([70.0, 45.0, 15.0]) + np.array([20.0, 15.0, 20.0]) * u[:, 0]
    y = np.array([-2.0, 2.0, -2.0]) - 0.3 + 0.6 * u[:, 1]
    heading = -0.02 + 0.04 * u[:, 2]
    v = 10.0 + 5.0 * u[:, 3]
    if s > 0:
        w = rng.uniform(size=(3, 2))
        x = np.array([70.0, 45.0, 15.0]) - 20.0 * s + np.array([20.0, 15.0, 20.0]) * (1 + 2 * s) * w[:, 0]
        x[0] = max(x[0], x[2] + 12.0)
        x[1] = min(max(x[1], x[2] + 6.0), x[0] - 6.0)
        v = np.clip(10.0 - 5.0 * s + 5.0 * (1 + 2 * s) * w[:, 1], 2.0, 25.0)
    return np.stack([x, y, heading, v], axis=1)


def _old_overtaking(rng, p):
    u = rng.uniform(size=4)
    return np.array([[20.0 * u[0], -2.5 + u[1], -0.05 + 0.1 * u[2], 5.0 + 10.0 * u[3]],
                     [p.x_other, -2.0, 0.0, p.other_speed]])


def _old_oncoming(rng, p):
    u = rng.uniform(size=7)
    ego = [20.0 * u[0], -2.5 + u[1], -0.05 + 0.1 * u[2], 5.0 + 10.0 * u[3]]
    other = [p.x_other, -2.0, 0.0, p.other_speed]
    if u[4] < p.no_oncoming:
        onc = [-150.0, 2.0, np.pi, 0.0]
    else:
        span = p.oncoming_x_max - p.oncoming_x_min
        onc = [p.oncoming_x_min + span * u[5], 2.0 - 0.3 + 0.6 * u[6], np.pi, p.oncoming_speed]
    return np.array([ego, other, onc])


@pytest.mark.parametrize("sid, kw, old", [
    ("zipper_v1", {}, lambda r, p: _old_zipper(r)),
    ("zipper_v1", {"spawn_spread": 0.7}, lambda r, p: _old_zipper(r, 0.7)),
    ("overtaking_v0", {"other_speed": 10.0, "x_other": 150.0}, _old_overtaking),
    ("overtaking_oncoming_v0", {"no_oncoming": 0.4}, _old_oncoming),
])
def test_declared_draws_equal_the_first_versions_bit_for_bit(sid, kw, old):
    sc = scenarios.get(sid)
    p = sc.params_cls(**kw)
    for seed in range(60):
        r1, r2 = np.random.default_rng(seed), np.random.default_rng(seed)
        a, b = np.asarray(sc.spawn(r1, p)), old(r2, p)
        assert a.tobytes() == b.tobytes(), (sid, seed)
        assert r1.random() == r2.random()  # the generator is left where it was


def test_draws_lie_in_the_declared_ranges_and_params_lists_them(capsys):
    for sid in ("zipper_v1", "overtaking_v0", "overtaking_oncoming_v0"):
        sc = scenarios.get(sid)
        space = space_of(sc, sc.params_cls())
        for seed in range(30):
            pt = sc.draw_point(np.random.default_rng(seed), sc.params_cls())
            for k, v in pt.items():
                p = space[k]
                assert p.low <= v <= p.hi, (sid, k, v)
        names = space.names
        for r in sc.roles:
            assert {f"{r}.x", f"{r}.y", f"{r}.heading", f"{r}.v"} <= set(names)
        assert "episode_time" in names
        assert main(["params", sid]) == 0
        assert "distribution" in capsys.readouterr().out
    assert main(["params", "zipper_v1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    by = {p["name"]: p for p in doc["parameters"]}
    assert by["b.x"]["distribution"] == "uniform" and (by["b.x"]["low"], by["b.x"]["high"]) == (45.0, 60.0)
    assert by["a.v0"]["kind"] == "behaviour" and by["works_x"]["kind"] == "param" and by["works_x"]["value"] == 300.0
    assert main(["params", "nope_v0"]) == 2


def test_at_overrides_only_what_it_names_and_a_full_point_replays():
    sc = scenarios.get("zipper_v1")
    core = scenarios.ScenarioCore(sc, 1, drivers={"a": "compliant", "c": "compliant"}, external=("b",))
    core.reset(seed=7)
    base, state = dict(core.points[0]), core._buf[0, :4].copy()
    core.reset(seed=7, at={"b.x": 50.0})
    assert core.points[0] == {**base, "b.x": 50.0}
    core.reset(seed=123, at=base)  # another seed, the full point: the same spawn
    assert core._buf[0, :4].tobytes() == state.tobytes()
    with pytest.raises(SpaceError, match="no parameter"):
        core.reset(seed=1, at={"b.z": 1.0})
    assert parse_point([format_point(base)]) == base  # printed points read back exactly


def test_behaviour_parameters_reach_the_scripted_traffic_and_default_changes_nothing():
    sc = scenarios.get("zipper_v1")

    def a_accel(at):
        core = scenarios.ScenarioCore(sc, 1, drivers={"a": "compliant", "c": "compliant"}, external=("b",))
        core.reset(seed=3, at=at)
        return core.drivers["a"].act_batch(core, "a")[0, 0]

    assert a_accel(None) == a_accel({})
    assert a_accel({"a.v0": 25.0}) > a_accel(None)


def test_per_atom_robustness_bounds_and_literals():
    from bench.config import BenchConfig
    from bench.run import EpisodeRunner

    cfg = BenchConfig(scenario="zipper_v1", controller=f"{CTRL}:CornerB", agents="builtin",
                      params={"episode_time": 10.0, "action_repeat": 2})
    r = EpisodeRunner(cfg)
    try:
        for at in ({"b.x": 52.0, "b.v": 12.0}, {"b.x": 59.5, "b.v": 14.9}):
            rec = r.run(0, at=at)
            rho = rec.charts["zipper_rule"].robustness
            atoms = atom_robustness(r.core.compiled["zipper_rule"], r._rec.atom_cache())
            assert all(v >= rho - 1e-12 for v in atoms.values())
            assert (rho < 0) == (min(atoms.values()) < 0)
            gap = atoms["Q: b.x < a.x - 5"]
            if rho >= 0:  # B complied: the chart's robustness (a lane or works margin) hides its 0.3 + 12 d m gap
                assert gap > 3.0 > rho
    finally:
        r.close()
    nw = r.core.compiled["zipper_rule"].views[r.core.compiled["zipper_rule"].node_names.index("NW")]
    assert [s for _, s in literals(nw.expr)] == [-1, -1, -1]
    scales = scales_from([{"t": 1.0}, {"t": 1.0}, {"u": 3.0}, {"u": 5.0}])
    assert scales["t"] == pytest.approx(2e-3) and scales["u"] == pytest.approx(1.0)
    assert objective_value({"t": 1.0, "u": 0.5}, scales, "atoms") == (0.5, "u")


def test_clusters_count_a_corner_once():
    from bench.falsify.search import Dim, cluster

    dims = [Dim("x", "m", 0, 1), Dim("y", "m", 0, 1)]
    ev = []
    for k in range(30):
        ev.append({"index": k, "counterexample": True, "objective": -1.0 - k * 1e-3, "signature": ["r:Q"],
                   "unit": [0.9 + 0.002 * k, 0.95]})
    ev.append({"index": 30, "counterexample": True, "objective": -0.5, "signature": ["r:Q"], "unit": [0.1, 0.1]})
    ev.append({"index": 31, "counterexample": True, "objective": -0.5, "signature": ["r:NW"], "unit": [0.9, 0.95]})
    ev.append({"index": 32, "counterexample": False, "objective": 3.0, "signature": [], "unit": [0.5, 0.5]})
    for radius in (0.01, 0.001, 0.0):  # nothing separates the 30 (no compliant evaluation between them): one cluster
        cl = cluster(ev, dims, radius)
        assert sorted(len(c["members"]) for c in cl) == [1, 1, 30]
        assert cl[0]["best"] == 29  # the lowest objective represents its cluster
    ev[32]["unit"] = [0.0, 1.0]  # no longer between the corner at (0.1, 0.1) and the chain: one failure region
    assert sorted(len(c["members"]) for c in cluster(ev, dims, 0.0)) == [1, 31]
    ev[32]["valid"] = False  # an invalid episode separates nothing either
    ev[32]["unit"] = [0.5, 0.5]
    assert sorted(len(c["members"]) for c in cluster(ev, dims, 0.0)) == [1, 31]


def test_clusters_split_by_failure_mode_then_by_the_compliant_evaluations_between():
    """Failure mode first (the atoms that failed, who caused the event), then the point: counterexamples
    of one mode spread over the space are one cluster unless compliant evaluations lie between them."""
    from bench.falsify.outputs import failure_mode
    from bench.falsify.search import Dim, cluster

    nw = {"zipper_rule": {"nodes": [{"node": "NW", "atoms": [{"atom": "overlaps(b, works)"}]}]}}
    q = {"zipper_rule": {"nodes": [{"node": "Q", "atoms": [{"atom": "b.x < a.x - 5"}]}]}}
    ev_b = [{"kind": "blocked_area", "caused_by": "b"}]
    assert failure_mode(nw, ev_b) == ["event:blocked_area by b", "zipper_rule:NW: overlaps(b, works)"]
    assert failure_mode(q, []) == ["zipper_rule:Q: b.x < a.x - 5"]
    dims = [Dim(f"x{k}", "m", 0, 1) for k in range(3)]
    rng = np.random.default_rng(0)
    ev = [{"index": k, "counterexample": True, "valid": True, "objective": -1.0 - 0.01 * k, "signature": ["zipper_rule:NW"],
           "mode": failure_mode(nw, ev_b), "unit": list(rng.random(3))} for k in range(8)]  # spread, no compliant one
    cl = cluster(ev, dims, 0.2)
    assert len(cl) == 1 and len(cl[0]["members"]) == 8 and cl[0]["mode"] == failure_mode(nw, ev_b)
    # two corners of the Q mode with the rule kept in between: two clusters; the NW failures stay one
    ev += [{"index": 8 + k, "counterexample": True, "valid": True, "objective": -0.1, "signature": ["zipper_rule:Q"],
            "mode": failure_mode(q, []), "unit": u} for k, u in enumerate(([0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [1.0, 1.0, 1.0]))]
    ev.append({"index": 11, "counterexample": False, "valid": True, "objective": 2.0, "signature": [], "mode": [],
               "unit": [0.5, 0.5, 0.5]})
    cl = cluster(ev, dims, 0.0)
    sizes = sorted((c["mode"][0], len(c["members"])) for c in cl)
    assert sizes[0][0] == "event:blocked_area by b"
    assert [n for m, n in sizes[1:]] == [1, 2] and all(m.startswith("zipper_rule:Q") for m, _ in sizes[1:])


def test_a_scripted_b_that_fails_everywhere_is_one_counterexample(tmp_path, capsys):
    """builtin:late drives into the works wherever it starts: every evaluation fails the same way,
    spread over the space, and the search reports one distinct counterexample (found N times)."""
    out = tmp_path / "f"
    status = main(["falsify", "zipper_v1", "--controller", "builtin:late", "--agents", "builtin", "--budget", "5",
                   "--popsize", "5", "--fix", "episode_time=20", "--param", "action_repeat=2", "--range", "b.x=57:60",
                   "--range", "b.v=14:15", "--seed", "3", "--out", str(out), "--quiet"])
    assert status == 1
    doc = json.loads((out / "falsify.json").read_text())
    assert doc["counterexample_evaluations"] == 5 and len(doc["clusters"]) == 1
    c = doc["clusters"][0]
    assert c["size"] == 5 and "event:blocked_area by b" in c["mode"] and "zipper_rule:NW: overlaps(b, works)" in c["mode"]
    assert not (out / ".tscbench.lock").exists()  # released
    capsys.readouterr()


def test_falsify_refuses_an_out_in_use_by_a_live_run(tmp_path, capsys):
    import os

    out = tmp_path / "o"
    out.mkdir()
    (out / ".tscbench.lock").write_text(f"{os.getppid()}\ntscbench run\n")
    assert main(["falsify", "zipper_v1", "--controller", "builtin:late", "--agents", "builtin", "--budget", "2",
                 "--out", str(out), "--quiet"]) == 2
    assert f"PID {os.getppid()}" in capsys.readouterr().err
    assert not (out / "falsify.json").exists() and (out / ".tscbench.lock").read_text().split()[0] == str(os.getppid())


def test_falsify_end_to_end_finds_the_corner_and_the_replay_matches_bit_for_bit(tmp_path, capsys):
    out = tmp_path / "f"
    fix = "a.x=80,a.y=-2,a.heading=0,a.v=13,b.y=2,b.heading=0,c.x=25,c.y=-2,c.heading=0,c.v=12"
    status = main(["falsify", "zipper_v1", "--controller", f"{CTRL}:CornerB", *SHORT, "--budget", "6",
                   "--fix", fix, "--range", "b.x=58.9:60", "--range", "b.v=14.5:15", "--seed", "0", "--cluster-radius", "1",
                   "--out", str(out), "--quiet"])
    assert status == 1
    doc = json.loads((out / "falsify.json").read_text())
    assert doc["evaluations"] == 6 and len(doc["evaluations_list"]) == 6
    for e in doc["evaluations_list"]:
        assert {"point", "robustness", "verdicts", "outcome", "wall_s"} <= set(e)
        assert e["point"]["a.x"] == 80.0
    cx = doc["clusters"]
    assert len(cx) == 1 and cx[0]["size"] == doc["counterexample_evaluations"] >= 1
    assert doc["objective"]["kind"] == "atoms" and doc["objective"]["scales"]
    first = cx[0]
    assert first["signature"] == ["zipper_rule:Q"] and "b.x < a.x - 5" in first["explanation"]["zipper_rule"]
    assert (out / first["trace"]).exists() and (out / "falsify.html").exists()
    replay = shlex.split(first["replay"])
    assert replay[:2] == ["tscbench", "run"] and "--at" in replay
    rout = tmp_path / "r"
    assert main(replay[1:] + ["--traces", "--out", str(rout), "--quiet"]) == 1
    assert (rout / "traces" / "episode-000.csv").read_bytes() == (out / first["trace"]).read_bytes()
    rep = json.loads((rout / "report.json").read_text())
    assert rep["episodes"][0]["point"] == first["point"]
    capsys.readouterr()


def test_an_invalid_episode_is_never_a_counterexample(tmp_path, capsys):
    """c spawns 1 m behind a in the same lane: c rear-ends a (c is blamed), the rule is violated,
    and the episode is invalid: no counterexample, exit status 5 (no valid evaluation)."""
    out = tmp_path / "f"
    fix = "a.x=80,a.y=-2,a.heading=0,a.v=10,b.x=79,b.y=2,b.heading=0,c.x=78,c.y=-2,c.heading=0,c.v=15"
    status = main(["falsify", "zipper_v1", "--controller", f"{CTRL}:CornerB", *SHORT, "--budget", "4",
                   "--fix", fix, "--range", "b.v=10:15", "--out", str(out), "--quiet"])
    doc = json.loads((out / "falsify.json").read_text())
    assert [e["outcome"] for e in doc["evaluations_list"]] == ["invalid"] * 4
    assert any(v == "violated" for e in doc["evaluations_list"] for v in e["verdicts"].values())
    assert all(e["objective"] is None for e in doc["evaluations_list"])
    assert doc["clusters"] == [] and doc["counterexample_evaluations"] == 0
    assert status == 5
    capsys.readouterr()


def test_falsify_usage_errors(tmp_path, capsys):
    base = ["falsify", "zipper_v1", "--controller", f"{CTRL}:CornerB", "--out", str(tmp_path / "o")]
    assert main(base + ["--budget", "0"]) == 2
    assert main(base + ["--budget", "2", "--range", "works_x=100:310"]) == 2  # outside the Params' range
    assert main(base + ["--budget", "2", "--range", "episode_time=0:10"]) == 2
    assert main(base + ["--budget", "2", "--range", "works_x=200:300", "--param", "works_x=250"]) == 2
    assert main(base + ["--budget", "2", "--fix", "b.q=1"]) == 2
    assert main(base + ["--budget", "2", "--chart", "zipper_script"]) == 2
    err = capsys.readouterr().err
    assert "works_x=100" in err and "episode_time=0" in err and "b.q" in err and "zipper_script" in err
    assert "also given with --param" in err
    assert main(base + ["--budget", "2", "--range", "a.v0=10:20"]) == 2  # a is the shipped checkpoint: no desired speed
    assert "a.v0: a is driven by checkpoint:" in capsys.readouterr().err
    assert not (tmp_path / "o" / "falsify.json").exists()
    assert main(["run", "zipper_v1", "--controller", "builtin:compliant", "--at", "b.x=abc",
                 "--out", str(tmp_path / "r")]) == 2
    assert "b.x" in capsys.readouterr().err


def test_run_records_the_point_and_at_replays(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    args = ["run", "zipper_v1", "--controller", "builtin:compliant", "--agents", "builtin", "--param", "episode_time=4",
            "--episodes", "1", "--quiet", "--traces"]
    main(args + ["--seed", "4", "--out", str(a)])
    pt = json.loads((a / "report.json").read_text())["episodes"][0]["point"]
    assert set(pt) >= {"a.x", "b.v", "c.heading", "episode_time"} and pt["episode_time"] == 4.0
    main(args + ["--seed", "99", "--at", format_point(pt), "--out", str(b)])
    assert (a / "traces" / "episode-000.csv").read_bytes() == (b / "traces" / "episode-000.csv").read_bytes()
    assert Path(b / "report.json").exists()
    capsys.readouterr()


def test_the_works_position_moves_the_charts_region_and_the_scripted_traffic_follows():
    sc = scenarios.get("zipper_v1")
    drivers = {"a": "compliant", "b": "compliant", "c": "compliant"}
    base = scenarios.ScenarioCore(sc, 1, drivers=drivers, external=())
    moved = scenarios.ScenarioCore(sc, 1, sc.params_cls(works_x=240.0), drivers=drivers, external=())
    assert base._bundle is scenarios.ScenarioCore(sc, 1, sc.params_cls(works_x=300.0), drivers=drivers)._bundle
    assert float(base.regions["works"].attribute("x_min")) == 300.0
    assert float(moved.regions["works"].attribute("x_min")) == 240.0
    assert float(moved.regions["works"].attribute("x_max")) == 300.0
    for name, cf in moved._bundle.files.items():  # the same charts; only the works region moved
        ref = base._bundle.files[name]
        assert cf.chart == ref.chart and cf.entities == ref.entities
        assert {k: v for k, v in cf.regions.items() if k != "works"} == {k: v for k, v in ref.regions.items() if k != "works"}
    merged_at = {}
    for core in (base, moved):
        core.reset(seed=5)
        while core.state.y[0, 1] > -1.0:  # b on the left lane
            core.step_world(np.zeros((1, 0, 2)))
        merged_at[float(core.regions["works"].attribute("x_min"))] = float(core.state.x[0, 1])
    for works, x in merged_at.items():  # the compliant b merges in the 100 m before its works, wherever they are
        assert works - 100.0 < x < works, (works, x)


def test_falsify_searches_the_works_position_and_the_episode_time_and_replays_them(tmp_path, capsys):
    out = tmp_path / "f"
    status = main(["falsify", "zipper_v1", "--controller", "builtin:late", "--agents", "builtin", "--budget", "2",
                   "--popsize", "4", "--param", "action_repeat=2", "--range", "works_x=180:200",
                   "--range", "episode_time=11:13", "--range", "b.x=58:60", "--range", "b.v=14.5:15",
                   "--seed", "2", "--out", str(out), "--quiet"])
    assert status == 1
    doc = json.loads((out / "falsify.json").read_text())
    kinds = {d["name"]: d["kind"] for d in doc["search"]}
    assert kinds["works_x"] == kinds["episode_time"] == "param"
    pts = [e["point"] for e in doc["evaluations_list"]]
    assert all(180 <= p["works_x"] <= 200 and 11 <= p["episode_time"] <= 13 for p in pts)
    assert pts[0]["works_x"] != pts[1]["works_x"]
    first = doc["clusters"][0]
    assert "zipper_rule:NW: overlaps(b, works)" in first["mode"]
    replay = shlex.split(first["replay"])
    at = replay[replay.index("--at") + 1]
    assert "works_x=" in at and "episode_time=" in at and not any("works_x" in a for a in replay[:replay.index("--at")])
    rout = tmp_path / "r"
    assert main(replay[1:] + ["--traces", "--out", str(rout), "--quiet"]) == 1
    assert (rout / "traces" / "episode-000.csv").read_bytes() == (out / first["trace"]).read_bytes()
    rep = json.loads((rout / "report.json").read_text())
    assert rep["episodes"][0]["point"] == first["point"]
    capsys.readouterr()


def test_infinite_robustness_is_null_with_the_marker_and_the_reason():
    """falsify's JSON: an infinite robustness, per-atom term or objective is null, with the strict
    writer's KEY_nonfinite and falsify's KEY_note (docs/falsify.md); finite values are untouched."""
    import math

    from bench.falsify.outputs import NOTES, json_ready
    from tsc_core.io.strictjson import dumps_strict, loads_strict

    r = {"robustness": {"zipper_rule": math.inf, "other": 1.5}, "atoms": {"zipper_rule": {"Q: b.y < 3": -math.inf}},
         "terms": {"zipper_rule": math.inf, "zipper_rule | Q: b.y < 3": -math.inf}, "objective": math.inf,
         "best_robustness": {"zipper_rule": -math.inf}, "wall_s": 0.25}
    back = loads_strict(dumps_strict(json_ready(r)))
    assert back["robustness"] == {"zipper_rule": None, "zipper_rule_nonfinite": "inf",
                                  "zipper_rule_note": NOTES["robustness"]["inf"], "other": 1.5}
    assert back["atoms"]["zipper_rule"]["Q: b.y < 3_note"] == NOTES["atoms"]["-inf"]
    assert back["terms"]["zipper_rule_note"] == NOTES["robustness"]["inf"]
    assert back["terms"]["zipper_rule | Q: b.y < 3_note"] == NOTES["atoms"]["-inf"]
    assert back["objective"] is None and back["objective_note"] == NOTES["objective"]["inf"]
    assert back["best_robustness"]["zipper_rule_nonfinite"] == "-inf" and back["wall_s"] == 0.25
    assert all(n.startswith(("+inf: ", "-inf: ")) for kind in NOTES.values() for n in kind.values())
