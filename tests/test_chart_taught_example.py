"""The chart-taught zipper traffic: the shipped default since stop 39 (agents/checkpoints/zipper_v1,
run cwQ-s12) and stop 38's set beside it (examples/chart_taught_zipper_v1, cwN-s7). What taught it
is on record and true of its metadata (DESIGN.md sec. 8: no scripted driver, demonstration, cloning
term or training shield), its reward spec is the charts', and the bench drives it. The cloned
traffic that was the default before ships in examples/cloned_zipper_v1 (with the cloned reference B,
shipped until stop 40), and its metadata says that demonstrations taught it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "examples" / "chart_taught_zipper_v1"
SHIPPED = ROOT / "agents" / "checkpoints" / "zipper_v1"
CLONED = ROOT / "examples" / "cloned_zipper_v1"


@pytest.mark.parametrize("folder", [SHIPPED, EX], ids=["shipped", "example"])
@pytest.mark.parametrize("role", ["a", "c"])
def test_taught_by_the_charts_alone(folder, role):
    meta = json.loads((folder / role / "meta.json").read_text())
    cfg = meta["config"]
    assert meta["scenario"] == "zipper_v1" and meta["role"] == role
    assert cfg["guide"] is None and cfg.get("training_shield") is None
    assert meta["training"]["teacher"] == "charts" and meta["training"]["taught_by"].startswith("chart rewards")
    assert "no scripted driver acting for a/c" in meta["training"]["taught_by"]
    terms = [t.strip() for t in cfg["reward"]["text"].split(";")]
    assert all(t.split("=", 1)[1].startswith("zipper_") for t in terms)  # every term pays a chart
    assert f"{role}=zipper_pace_{role}*0.1:cost" in terms
    assert cfg["scenario_params"]["collision_penalty"] == 300
    if folder == SHIPPED:  # stop 39's recipe: the standstill-gap charts and the keep rule with the probe worlds
        assert f"{role}=zipper_gap_{role}:cost" in terms and "--keep traffic+probe" in cfg["command"]


def test_the_shipped_b_is_taught_by_the_charts_alone():
    """Since stop 40 the shipped reference B (agents/checkpoints/zipper_v1/b) is chart-taught too: its
    part of the script and the script as progress, b's safe-distance, gap, lane-centre and keep-pace
    charts as costs; the scripted A and C were its environment, not its teacher."""
    meta = json.loads((SHIPPED / "b" / "meta.json").read_text())
    cfg = meta["config"]
    assert meta["role"] == "b" and cfg["guide"] is None and cfg.get("training_shield") is None
    assert meta["training"]["teacher"] == "charts" and "no scripted driver acting for b" in meta["training"]["taught_by"]
    terms = [t.strip() for t in cfg["reward"]["text"].split(";")]
    assert all(t.startswith("b=zipper_") for t in terms)
    assert {t.split("*")[0].split(":")[0] for t in terms} == {f"b=zipper_{n}" for n in
                                                              ("b", "script", "safe_b", "gap_b", "lane_b", "pace_b")}
    assert meta["action_map"] == "road_position" and cfg["drivers"] == {"a": "compliant", "c": "compliant"}


@pytest.mark.parametrize("role", ["a", "b", "c"])
def test_the_cloned_traffic_says_demonstrations_taught_it(role):
    meta = json.loads((CLONED / role / "meta.json").read_text())
    assert meta["scenario"] == "zipper_v1" and meta["role"] == role
    assert meta["config"]["guide"] is not None  # scripted reactive drivers' relabelled demonstrations
    assert meta["training"]["teacher"] == "charts+demonstrations" and "behaviour cloning" in meta["training"]["taught_by"]


def test_the_bench_drives_it(tmp_path, capsys):
    from tscbench.cli import main

    out = tmp_path / "r"
    status = main(["run", "zipper_v1", "--controller", "compliant", "--agents", str(EX), "--no-shield", "--episodes", "1",
                   "--seed", "4242", "--out", str(out), "--quiet"])
    assert status == 0, capsys.readouterr().err[-2000:]
    rep = json.loads((out / "report.json").read_text())
    assert rep["summary"]["compliant"] == 1 and rep["summary"]["collisions_caused_by"] == {}
    assert "chart_taught_zipper_v1" in json.dumps(rep["meta"])


def test_the_shipped_oncoming_ego_is_taught_by_the_charts_with_a_curriculum():
    """Since stop 41 the shipped oncoming ego is chart-taught: the footprint chart's terms, the oncoming rule and
    its consequence as a cost; the curriculum over the training worlds' spawn (no oncoming car at first) is on
    record as part of the environment. The demonstration-taught ego it replaced says demonstrations taught it."""
    meta = json.loads((ROOT / "agents" / "checkpoints" / "overtaking_oncoming_v0" / "ego" / "meta.json").read_text())
    cfg = meta["config"]
    assert cfg["guide"] is None and cfg.get("training_shield") is None and meta["training"]["teacher"] == "charts"
    assert cfg["curriculum"] == [{"name": "no_oncoming", "start": 1.0, "target": 0.2, "begin": 100000, "end": 250000}]
    assert "a curriculum over the training worlds' spawn: no_oncoming from 1 to 0.2" in meta["training"]["taught_by"]
    charts = {t.split("*")[0].split(":")[0] for t in (x.strip() for x in cfg["reward"]["text"].split(";"))}
    assert charts == {"ego=overtaking_lanes", "ego=overtaking_oncoming_rule", "ego=overtaking_oncoming_clear"}
    old = json.loads((ROOT / "examples" / "cloned_overtaking_oncoming_v0" / "ego" / "meta.json").read_text())
    assert old["training"]["teacher"] == "charts+demonstrations" and old["config"]["guide"]["relabel"] is True
