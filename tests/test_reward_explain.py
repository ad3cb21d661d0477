"""``RewardSpec.explain(core)`` and ``tscbench reward-spec SCENARIO [SPEC]`` (issue 23): one table of
each role's terms, weights and pay rules, read from the terms the core computes."""

from __future__ import annotations

import pytest

import scenarios
from scenarios.reward_explain import explain_rows
from scenarios.reward_spec import RewardSpec
from tscbench.cli import main

SPEC = "a=zipper_a*2@2,300~0.5,1!0; a=zipper_script!0; b=zipper_b:delta^0.99; c=zipper_flow_c:cost"


def test_rows_are_the_terms_the_core_pays():
    spec = RewardSpec.parse(SPEC)
    core = scenarios.make_batched("zipper_v1", 1, reward=spec)
    rows = explain_rows(spec, core)
    assert [(r, n) for r, n, *_ in rows] == [(r, n) for r in core.roles for n in core.term_names(r)]
    by = {(r, n): (w, text, rule) for r, n, w, text, rule in rows}
    assert by[("a", "zipper_a")] == ("2", "zipper_a*2.0@2.0,300.0~0.5,1.0!0.0", by[("a", "zipper_a")][2])
    rule = by[("a", "zipper_a")][2]
    assert "robustness bonus 2/d(s0)*tanh(rho/300 m)" in rule and "hold bonus 0.5*tanh(rho/1 m)" in rule
    assert "0 once violated for good" in rule and "every 5th decision" in rule
    assert by[("b", "zipper_b")][2].startswith("change of") and "0.99 * level - previous level" in by[("b", "zipper_b")][2]
    assert "clipped to <= 0 (cost)" in by[("c", "zipper_flow_c")][2]
    assert by[("b", "blocked_area")][:2] == ("-1", "Params.blocked_penalty")
    assert [n for r, n, *_ in rows if r == "b"] == ["zipper_b", "collision", "offroad", "blocked_area"]


def test_defaults_follow_the_params():
    spec = RewardSpec.parse("")
    core = scenarios.make_batched("overtaking_v0", 1, reward=spec, reward_mode="progress", reward_period=1,
                                  collision_penalty=3.0)
    text = spec.explain(core)
    assert text.splitlines()[0].startswith("overtaking_v0: reward spec 'default', reward_mode progress")
    by = {(r, n): rule for r, n, w, _, rule in explain_rows(spec, core)}
    assert by[("ego", "overtaking")] == "level of [progress; -1 once violated for good], paid every decision"
    assert ("ego", "collision", "-3") in {(r, n, w) for r, n, w, *_ in explain_rows(spec, core)}
    paper = scenarios.make_batched("overtaking_v0", 1, reward=spec)
    assert "Eq. 3 of the current sample (paper)" in spec.explain(paper)


def test_explain_needs_the_core_of_its_spec():
    core = scenarios.make_batched("overtaking_v0", 1)
    with pytest.raises(ValueError, match="build it with this one"):
        RewardSpec.parse("ego=overtaking:delta").explain(core)


def test_cli_prints_the_table(capsys):
    assert main(["reward-spec", "zipper_v1", SPEC, "--param", "reward_period=2"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert "reward_period 2" in lines[0]
    assert lines[2].split() == ["role", "term", "weight", "spec", "pay", "rule"]
    assert any(ln.split()[:3] == ["a", "zipper_a", "2"] for ln in lines)
    assert "every 2th decision" not in out and "every 2nd decision" in out


@pytest.mark.parametrize("args, msg", [
    (["nope_v0"], "unknown scenario 'nope_v0'"),
    (["zipper_v1", "a=zipper_a*inf"], "SPEC 'a=zipper_a*inf': at character 12"),
    (["zipper_v1", "a=nochart"], "zipper_v1 has no chart 'nochart'"),
    (["zipper_v1", "--param", "reward_period=0"], "reward_period"),
    (["zipper_v1", "--param", "reward_period=1,2"], "no sweeps"),
])
def test_cli_bad_input_is_a_usage_error(args, msg, capsys):
    assert main(["reward-spec", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tscbench reward-spec: ") and msg in err


def test_cli_training_setup(capsys):
    assert main(["reward-spec", "overtaking_v0", "--training", "--param", "reward_mode=progress"]) == 0
    head = capsys.readouterr().out.splitlines()[0]
    assert "reward_mode progress, one decision = 0.1 s, reward_period 1" in head  # action_repeat 5 of 0.02 s
