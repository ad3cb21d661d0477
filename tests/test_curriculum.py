"""``tscbench train --curriculum NAME=START@FROM-TO`` (stop 41, :mod:`agents.curriculum`): a spawn parameter of
the training worlds starts elsewhere and moves linearly to the run's value; the evaluations and meta.json's
``scenario_params`` keep the run's values; bad items are refused before training, named."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from torchrl.envs.utils import step_mdp

import scenarios
from agents.curriculum import Stage, parse_curriculum, stage_values
from agents.torchrl_env import CoreEnv

ROOT = Path(__file__).resolve().parents[1]
ONC = scenarios.get("overtaking_oncoming_v0")


def test_a_stage_moves_linearly_from_its_start_to_the_runs_value():
    (st,) = parse_curriculum(["no_oncoming=1@1000-3000"], ONC, {"no_oncoming": 0.2}, 10_000)
    assert (st.start, st.target, st.begin, st.end) == (1.0, 0.2, 1000, 3000)
    assert [st.value(s) for s in (0, 1000, 2000, 3000, 9000)] == [1.0, 1.0, pytest.approx(0.6), 0.2, 0.2]
    (st0,) = parse_curriculum(["other_speed_spread=0@500"], ONC, {}, 10_000)  # FROM omitted: 0
    assert (st0.begin, st0.end, st0.target) == (0, 500, 0.0)
    assert stage_values((st, st0), 2000) == {"no_oncoming": pytest.approx(0.6), "other_speed_spread": 0.0}


@pytest.mark.parametrize("item, message", [
    ("no_oncoming", "expected NAME=START@FROM-TO"),
    ("no_oncoming=1", "expected NAME=START@FROM-TO"),
    ("=1@0-10", "expected NAME=START@FROM-TO"),
    ("episode_time=40@0-10", "not a float parameter of overtaking_oncoming_v0"),  # shared: fixes the episode
    ("collision_penalty=5@0-10", "not a float parameter"),
    ("nope=1@0-10", "not a float parameter"),
    ("no_oncoming=x@0-10", "START 'x' is not a number"),
    ("no_oncoming=nan@0-10", "START must be finite"),
    ("no_oncoming=1@10-10", "need 0 <= FROM < TO <= --steps"),
    ("no_oncoming=1@0-20000", "need 0 <= FROM < TO <= --steps"),
    ("no_oncoming=1@a-b", "whole sim-step counts"),
    ("no_oncoming=2@0-10", "starting values are not valid parameters"),
])
def test_a_bad_item_is_named(item, message):
    with pytest.raises(ValueError, match="--curriculum") as err:
        parse_curriculum([item], ONC, {}, 10_000)
    assert message in str(err.value)


def test_a_name_has_one_stage():
    with pytest.raises(ValueError, match="has a stage already"):
        parse_curriculum(["no_oncoming=1@0-10", "no_oncoming=0.5@0-10"], ONC, {}, 10_000)


def test_a_parameter_that_moves_a_chart_region_is_refused():
    zipper = scenarios.get("zipper_v1")
    with pytest.raises(ValueError, match="moves a chart region of zipper_v1"):
        parse_curriculum(["works_x=250@0-10"], zipper, {}, 10_000)


def _roll(curriculum, decisions: int, seed: int = 5):
    env = CoreEnv("overtaking_oncoming_v0", 8, ("ego",), seed=seed, curriculum=curriculum, params={"action_repeat": 5})
    torch.manual_seed(0)
    td = env.reset()
    present, traj = [], []
    for k in range(decisions):
        td = step_mdp(env.rand_step(td))
        traj.append(env.core.state.x.copy())
        if k % 40 == 39:
            td = env.reset()  # every world respawns with the stage's value of now
            present.append((env.core.params.no_oncoming, [int(p["oncoming.present"]) for p in env.core.points]))
    return present, np.array(traj)


def test_the_training_worlds_spawn_with_the_stage_value_of_now():
    # 8 worlds, action repeat 5: 40 sim steps per decision of the batch; the stage ends at 8,000 sim steps
    stage = Stage("no_oncoming", 1.0, 0.0, 2000, 8000).to_dict()
    present, _ = _roll([stage], 240)
    # the value at each respawn: 1 up to 2,000 sim steps, then falling to 0 at 8,000
    values = [v for v, _ in present]
    assert values[0] == 1.0 and values[-1] == 0.0 and all(a >= b for a, b in zip(values, values[1:]))
    assert present[0][1] == [0] * 8  # no oncoming car in any world while the stage starts at 1
    assert present[-1][1] == [1] * 8  # and one in every world once it has reached 0


def test_a_stage_at_the_runs_value_changes_nothing():
    same = Stage("no_oncoming", 0.2, 0.2, 0, 8000).to_dict()
    assert _roll([same], 120)[1].tobytes() == _roll([], 120)[1].tobytes()
    moved = Stage("no_oncoming", 1.0, 0.2, 0, 8000).to_dict()
    assert _roll([moved], 120)[1].tobytes() != _roll([], 120)[1].tobytes()  # the test can fail


def test_train_records_the_curriculum_and_refuses_a_bad_one(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "tscbench", "train", "overtaking_oncoming_v0", "--steps", "1024",
                           "--eval-every", "1024", "--eval-episodes", "2", "--final-episodes", "2",
                           "--reward-check", "off", "--curriculum", "no_oncoming=1@0-512", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    meta = json.loads((out / "ego" / "meta.json").read_text())
    assert meta["config"]["curriculum"] == [{"name": "no_oncoming", "start": 1.0, "target": 0.2, "begin": 0,
                                             "end": 512}]
    assert meta["config"]["scenario_params"].get("no_oncoming", 0.2) == 0.2  # the run's value, not the start
    assert meta["training"]["teacher"] == "charts"  # a curriculum is the environment, not a teacher
    assert "a curriculum over the training worlds' spawn: no_oncoming from 1 to 0.2 over sim steps 0-512" in (
        meta["training"]["taught_by"])
    bad = subprocess.run([sys.executable, "-m", "tscbench", "train", "overtaking_oncoming_v0", "--steps", "512",
                          "--curriculum", "no_oncoming=1@0-9999", "--out", str(tmp_path / "bad")], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--curriculum 'no_oncoming=1@0-9999'" in bad.stderr
    assert not (tmp_path / "bad").exists()
