"""The bench's returns per reward term (bench.reward, bench.report.returns): the same
numbers as the scenario core's named terms summed over an independent rollout, summing to each
role's return, bit-for-bit reproducible, judging nothing, with each role's default spec taken
from its checkpoint; and ``--reward-spec`` errors that name the option, the place and the fault."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import scenarios
from bench.config import BenchConfig
from bench.report.episode import episode_to_json
from bench.report.summary import summarize
from bench.report.text import format_summary_table
from bench.run import EpisodeRunner, run_bench
from scenarios.reward_spec import RewardSpec
from tscbench.cli import main

CHECKPOINTS = Path(__file__).resolve().parents[1] / "agents" / "checkpoints"

# a spec of my own with every kind of term: delta defaults with a bonus, weights, holds, paper, violated values
SPEC = "delta@0.3,20; a=zipper_a*2@1,100~0.5,2!0; a=zipper_script:delta; c=zipper_safe_c*-0.5:paper"


def _episode(scenario: str, seed: int, spec: str | None, controller: str = "builtin:compliant", agents="builtin"):
    runner = EpisodeRunner(BenchConfig(scenario, controller, agents=agents, episodes=1, seed=seed, reward_spec=spec))
    try:
        return runner.run(0)
    finally:
        runner.close()


def _rollout(scenario: str, seed: int, spec: str | None) -> tuple[dict, int]:
    """Every role driven by its compliant driver inside the core, terms summed from ``StepResult.terms``."""
    sc = scenarios.get(scenario)
    core = scenarios.ScenarioCore(sc, 1, sc.params_cls(), drivers={r: "compliant" for r in sc.roles}, external=(),
                                  reward=spec)
    core.reset(seed=seed)
    acc = {r: dict.fromkeys(core.term_names(r), 0.0) for r in core.roles}
    rewards = dict.fromkeys(core.roles, 0.0)
    n = 1
    while True:
        res = core.step(None)
        n += 1
        for r in core.roles:
            rewards[r] += float(res.reward[r][0])
            for k, v in res.terms[r].items():
                acc[r][k] += float(v[0])
        if res.terminated[0] or res.truncated[0]:
            return {r: {"return": rewards[r], "terms": acc[r]} for r in core.roles}, n


@pytest.mark.parametrize("scenario,seed,spec", [
    ("zipper_v1", 3, SPEC),
    ("zipper_v1", 8, None),
    ("overtaking_v0", 5, "ego=overtaking*3@0.5,10~1,0.5!-2; ego=overtaking*0.5:delta"),
    ("overtaking_oncoming_v0", 2, "ego=overtaking@1,5:delta; ego=overtaking_oncoming_rule*0.5"),
])
def test_returns_are_the_core_terms_summed_and_sum_to_the_return(scenario, seed, spec):
    rec = _episode(scenario, seed, spec)
    ref, n = _rollout(scenario, seed, spec)
    assert len(rec.t) == n
    assert rec.returns == ref  # bit for bit: the same terms, summed in the same order
    for r, d in rec.returns.items():
        total = sum(d["terms"].values())
        assert abs(total - d["return"]) <= 1e-9 * max(1.0, abs(d["return"])), (r, total, d["return"])
    paid = [v for d in rec.returns.values() for v in d["terms"].values() if v != 0.0]
    assert len(paid) >= 2  # something was actually paid
    js = episode_to_json(rec)["returns"]
    for d in js.values():  # the JSON rounds to 6 decimals: sums agree to that
        assert abs(sum(d["terms"].values()) - d["return"]) <= 1e-5 * len(d["terms"])


def test_returns_are_reproducible_and_the_spec_changes_nothing_else():
    a, b = _episode("zipper_v1", 4, SPEC), _episode("zipper_v1", 4, SPEC)
    assert a.returns == b.returns
    ja, jb = episode_to_json(a), episode_to_json(b)
    assert json.dumps(ja) == json.dumps(jb)
    other = episode_to_json(_episode("zipper_v1", 4, "b=zipper_b*5"))
    assert other["returns"] != ja["returns"]
    assert other["returns"]["b"]["terms"].keys() == {"zipper_b", "collision", "offroad", "blocked_area"}
    ja.pop("returns"), other.pop("returns")
    assert ja == other  # the trajectory, the verdicts, the events: the reward spec judges nothing


def test_default_spec_is_each_checkpoints_and_the_report_says_so(tmp_path):
    cfg = BenchConfig("zipper_v1", "builtin:compliant", episodes=1, seed=0)
    status, summary = run_bench(cfg, tmp_path / "rep", quiet=True)
    doc = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert doc["schema"] == "tscbench-report/5"
    meta = doc["meta"]["reward_spec"]
    assert meta["given"] is None
    assert meta["roles"]["a"]["source"] == "checkpoint:agents/checkpoints/zipper_v1/a"
    assert meta["roles"]["c"]["source"] == "checkpoint:agents/checkpoints/zipper_v1/c"
    assert meta["roles"]["b"]["source"] == "scenario default"
    spec = RewardSpec.parse(meta["text"])
    for r in ("a", "c"):
        trained = RewardSpec.from_checkpoint_config(json.loads((CHECKPOINTS / "zipper_v1" / r / "meta.json").read_text())["config"])
        assert spec.role_terms(r) == trained.role_terms(r)
        assert meta["roles"][r]["terms"][: len(trained.role_terms(r))] == [t.chart for t in trained.role_terms(r)]
    assert spec.role_terms("b") is None
    ep = doc["episodes"][0]
    assert list(ep["returns"]) == ["a", "b", "c"]
    assert list(ep["returns"]["b"]["terms"]) == meta["roles"]["b"]["terms"]
    s = doc["summary"]["returns"]["b"]
    assert s["episodes"] == 1 and s["return"]["mean"] == ep["returns"]["b"]["return"]
    from bench.report.api import load

    rep = load(tmp_path / "rep")
    (rb,) = rep.returns("b")
    assert rb.total == ep["returns"]["b"]["return"] and rb.terms == ep["returns"]["b"]["terms"]
    rows = rep.rows("returns")
    assert [r["role"] for r in rows] == ["a", "b", "c"] and rows[1]["term.zipper_b"] == rb.terms["zipper_b"]
    html = (tmp_path / "rep" / "report.html").read_text()
    assert "Returns per reward term" in html and "checkpoint:agents/checkpoints/zipper_v1/a" in html


def test_a_checkpoint_controller_under_test_gets_its_own_spec_and_a_given_spec_wins(tmp_path):
    ck = "checkpoint:agents/checkpoints/overtaking_v0/ego"
    cfg = BenchConfig("overtaking_v0", ck, episodes=1, seed=1)
    run_bench(cfg, tmp_path / "ck", quiet=True)
    meta = json.loads((tmp_path / "ck" / "report.json").read_text())["meta"]["reward_spec"]
    assert meta["roles"]["ego"]["source"] == "checkpoint:agents/checkpoints/overtaking_v0/ego"
    terms = RewardSpec.parse(meta["text"]).role_terms("ego")  # chart-taught (stop 40): the footprint chart's change
    assert [(t.chart, t.delta) for t in terms] == [("overtaking_lanes", True)] * 2
    cfg = BenchConfig("overtaking_v0", ck, episodes=1, seed=1, reward_spec="ego=overtaking:delta")
    run_bench(cfg, tmp_path / "given", quiet=True)
    meta = json.loads((tmp_path / "given" / "report.json").read_text())["meta"]["reward_spec"]
    assert meta["given"] == "ego=overtaking:delta" and meta["roles"]["ego"]["source"] == "--reward-spec"
    assert meta["text"] == "ego=overtaking:delta"


def test_text_table_shows_the_role_under_tests_terms():
    recs = [_episode("zipper_v1", s, SPEC) for s in (1, 2)]
    text = format_summary_table(summarize(recs), recs)
    block = text[text.index("returns of b per reward term over 2 episode(s)"):].splitlines()
    assert block[1].split() == ["term", "mean", "min", "max"]
    assert [ln.split()[0] for ln in block[2:7]] == ["zipper_b", "zipper_rule", "collision", "offroad", "blocked_area"]
    assert block[7].startswith("  = return")
    mean = np.mean([r.returns["b"]["return"] for r in recs])
    assert block[7].split()[2:] == [f"{mean:.3f}", f"{min(r.returns['b']['return'] for r in recs):.3f}",
                                  f"{max(r.returns['b']['return'] for r in recs):.3f}"]


@pytest.mark.parametrize("spec,where,what", [
    ("a=zipper_a*inf", "at character 12 ('inf')", "the weight must be finite"),
    ("a=zipper_a*1e999", "at character 12 ('1e999')", "the weight must be finite"),
    ("a=zipper_a*two", "at character 12 ('two')", "the weight must be a number"),
    ("b=nope", "at character 3 ('nope')", "zipper_v1 has no chart 'nope'"),
    ("delta; zz=zipper_a", "at character 8 ('zz')", "zipper_v1 has no role 'zz'"),
    ("a=zipper_rule~1", "at character 3 ('zipper_rule')", "needs a sequence of nodes"),
    ("a=zipper_a:sometimes", "at character 12 ('sometimes')", "pay mode must be level, delta or paper"),
    ("a=zipper_a@1,-3", "at character 14 ('-3')", "scales must be > 0"),
    ("a=zipper_a!", "at character 12", "the violated value must be a number"),
    ("delta@0.5; delta", "at character 12 ('delta')", "delta given twice"),
    ("a=zipper_a; reward", "at character 13 ('reward')", "expected delta[@W[,SCALE]] or ROLE=CHART"),
    ("a=zipper\u00e4", "at character 3 ('zipper\u00e4')", "zipper_v1 has no chart 'zipper\u00e4'"),
    ("a=zip\u2028per", "at character 6 ('zip\\u2028per')", "has '\\u2028' in it"),
    ("a=zipper_a;\x1bb=zipper_b", "at character 12", "has '\\x1b' in it"),
])
def test_bad_reward_specs_exit_2_naming_the_option_the_place_and_the_fault(tmp_path, capsys, spec, where, what):
    out = tmp_path / "rep"
    status = main(["run", "zipper_v1", "--controller", "builtin:compliant", "--agents", "builtin", "--episodes", "1",
                   "--quiet", "--out", str(out), "--reward-spec", spec])
    err = capsys.readouterr().err
    assert status == 2, err
    assert f"--reward-spec {spec!r}: {where}" in err and what in err, err
    assert not (out / "report.json").exists()


def test_stress_and_demo_take_the_option_and_refuse_a_bad_one(tmp_path, capsys):
    assert main(["stress", "zipper_v1", "--agents", "builtin", "--episodes", "1", "--out", str(tmp_path),
                 "--reward-spec", "b=zipper_b*nan"]) == 2
    assert "--reward-spec 'b=zipper_b*nan': at character 12 ('nan'): the weight must be finite" in capsys.readouterr().err
    assert main(["demo", "--episodes", "1", "--out", str(tmp_path / "demo"), "--reward-spec", "q=zipper_b"]) == 2
    assert "--reward-spec 'q=zipper_b': at character 1 ('q'): zipper_v1 has no role 'q'" in capsys.readouterr().err
    from bench.stress import run_stress

    doc = run_stress("zipper_v1", agents="builtin", episodes=1, out=None, behaviours=["late_merge"],
                     reward_spec="b=zipper_b*2")
    assert doc["meta"]["reward_spec"]["text"] == "b=zipper_b*2.0"
    ep = doc["behaviours"]["late_merge"]["episodes_detail"][0]
    assert set(ep["returns"]["terms"]) == {"zipper_b", "collision", "offroad", "blocked_area"}


def _fake_checkpoint(folder: Path, config: dict) -> Path:
    folder.mkdir(parents=True)
    meta = {"scenario": "overtaking_v0", "role": "ego", "observation_names": [], "action_low": [-6, -0.5],
            "action_high": [3, 0.5], "hidden": [8], "config": config}
    (folder / "meta.json").write_text(json.dumps(meta))
    return folder


def test_checkpoint_terms_resolve_the_training_reward_mode_and_refuse_a_bad_record(tmp_path):
    from bench.config import BenchError
    from bench.reward import checkpoint_terms
    from scenarios.reward_spec import ChartTerm

    sc = scenarios.get("overtaking_v0")
    old = _fake_checkpoint(tmp_path / "old", {"scenario_params": {"reward_mode": "progress"},
                                               "progress_shaping": "delta", "robustness_shaping": 0.7,
                                               "shaping_scale": 12.0})
    assert checkpoint_terms(sc, "ego", old) == (ChartTerm("overtaking", shaping=0.7, scale=12.0, delta=True),)
    paper = _fake_checkpoint(tmp_path / "paper", {"scenario_params": {"reward_mode": "paper"}})
    assert checkpoint_terms(sc, "ego", paper) == (ChartTerm("overtaking", paper=True),)
    bad = _fake_checkpoint(tmp_path / "bad", {"reward": {"terms": {"ego": [{"chart": "nope"}]}}})
    with pytest.raises(BenchError, match=r"bad/meta.json: the reward it was trained on cannot be read: .*no chart 'nope'"):
        checkpoint_terms(sc, "ego", bad)
    worse = _fake_checkpoint(tmp_path / "worse", {"reward": {"terms": {"ego": [{"chart": "overtaking", "weight": "x"}]}}})
    with pytest.raises(BenchError, match="worse/meta.json.*weight must be a finite number"):
        checkpoint_terms(sc, "ego", worse)
