"""``tscbench eval`` (bench/eval.py), which replaced scripts/eval_agents.py (issue 15): the
same JSON line as calling agents.evaluate directly, the script as a thin wrapper, usage errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tscbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
ZIP = ROOT / "agents" / "checkpoints" / "zipper_v1"


def run(capsys, *args):
    status = main(["eval", *args])
    out, err = capsys.readouterr()
    return status, out, err


def test_eval_is_evaluate_on_the_test_seeds(capsys):
    import scenarios
    from agents.evaluate import TEST_SEED, evaluate, success_charts
    from agents.policy import NumpyPolicy
    from agents.train import TRAIN_PARAMS

    status, out, err = run(capsys, "zipper_v1", "--agents", str(ZIP), "--driver", "b=late", "--episodes", "4",
                           "--success-chart", "zipper_script", "--param", "terminate_on_blocked=false")
    assert status == 0, err
    line = json.loads(out)
    sc = scenarios.get("zipper_v1")
    loaded = {r: NumpyPolicy.load(ZIP / r) for r in ("a", "c")}
    policies = {r: p.act for r, p in loaded.items()}
    lateral = [r for r, p in loaded.items() if p.meta.action_map == "lane_offset"]  # steered by the tracking law
    res = evaluate("zipper_v1", policies, {"b": sc.drivers["b"]["late"]},
                   {**TRAIN_PARAMS, "terminate_on_blocked": False}, 4, seed=TEST_SEED, lane_offset=lateral)
    charts = success_charts(sc, ["zipper_script"])
    expected = {"scenario": "zipper_v1", "agents": ["a", "c"], "drivers": ["b=late"],
                "params": ["terminate_on_blocked=false"], "success_charts": list(charts), **res.summary(charts)}
    assert {k: line[k] for k in expected} == json.loads(json.dumps(expected))
    assert list(line) == [*expected, "reward_spec", "returns"]  # --reward-spec only adds keys (test_eval_reward_spec)


def test_the_script_is_a_thin_wrapper_with_the_same_line(capsys):
    args = ["overtaking_v0", "--agents", str(ROOT / "nowhere"), "--driver", "ego=never_rejoins", "--episodes", "3"]
    status, out, err = run(capsys, *args)
    assert status == 0 and "every role is scripted" in err
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "eval_agents.py"), *args],
                          capture_output=True, text=True, timeout=300, cwd="/")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == out
    line = json.loads(out)
    assert line["agents"] == [] and line["overtaking/final_violated"] == 3  # never rejoins: Fig. 1 violated


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--driver", "b"], "--driver 'b': expected ROLE=SPEC"),
        (["--driver", "q=late"], "no role 'q'"),
        (["--driver", "b=nope"], "no builtin driver 'nope' for zipper_v1 role 'b'"),
        (["--driver", "b=exec:python x.py"], "only be the controller under test"),
        (["--success-chart", "nope"], "zipper_v1 has no chart 'nope'"),
        (["--param", "nope=1"], "unknown parameter(s) nope"),
        (["--param", "novalue"], "--param 'novalue': expected NAME=VALUE"),
        (["--episodes", "0"], "--episodes must be an integer between 1 and"),
    ],
)
def test_usage_errors_exit_2_with_one_line(capsys, args, needle):
    status, out, err = run(capsys, "zipper_v1", "--agents", str(ZIP), *args)
    assert status == 2 and out == ""
    assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_unknown_scenario_and_missing_agents(capsys):
    status, _, err = run(capsys, "nope_v0", "--agents", str(ZIP))
    assert status == 2 and "nope_v0" in err
    assert main(["eval", "zipper_v1"]) == 2  # --agents is required (argparse)
