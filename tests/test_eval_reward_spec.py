"""``tscbench eval --reward-spec`` (bench/eval.py, agents/evaluate.py): the returns per reward
term per role on the held-out seeds are the scenario core's named terms summed over an
independent rollout (bit for bit), sum to each role's return, are reproducible, change with the
spec while nothing else does; each checkpoint-driven role gets its checkpoint's spec by default
(as the bench does); bad specs exit 2 with the same message as ``tscbench run``; the script
wrapper passes the option through."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import scenarios
from agents.evaluate import TEST_SEED
from agents.train import TRAIN_PARAMS
from bench.report.returns import summarize_returns
from scenarios.reward_spec import RewardSpec
from tscbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
CK = ROOT / "agents" / "checkpoints"
ZIP = CK / "zipper_v1"
NOWHERE = str(ROOT / "nowhere")

# my own spec with every kind of term: delta defaults with a bonus, weights, holds, paper, violated values
SPEC = "delta@0.3,20; a=zipper_a*2@1,100~0.5,2!0; a=zipper_script:delta; c=zipper_safe_c*-0.5:paper"
NEW_KEYS = ("reward_spec", "returns", "episode_returns")


def run(capsys, *args):
    status = main(["eval", *args])
    out, err = capsys.readouterr()
    return status, out, err


def line_of(capsys, *args) -> dict:
    status, out, err = run(capsys, *args)
    assert status == 0, err
    assert out.count("\n") == 1 and out.endswith("\n")  # one JSON line
    return json.loads(out)


def _params(sc, extra=()):
    return sc.params_cls.from_kwargs(**{**TRAIN_PARAMS, **dict(extra)})


def _single_rollout(scenario: str, seed: int, spec: str | None, drivers: dict[str, str]) -> dict:
    """One world (B = 1), every role scripted inside the core; the terms summed from ``StepResult.terms``."""
    sc = scenarios.get(scenario)
    core = scenarios.ScenarioCore(sc, 1, _params(sc), drivers={r: drivers.get(r, "compliant") for r in sc.roles},
                                  external=(), reward=spec)
    core.reset(seed=seed)
    acc = {r: dict.fromkeys(core.term_names(r), 0.0) for r in core.roles}
    rewards = dict.fromkeys(core.roles, 0.0)
    while True:
        res = core.step(None)
        for r in core.roles:
            rewards[r] += float(res.reward[r][0])
            for k, v in res.terms[r].items():
                acc[r][k] += float(v[0])
        if res.terminated[0] or res.truncated[0]:
            return {r: {"return": rewards[r], "terms": acc[r]} for r in core.roles}


def _check_sums(episodes: list[dict]) -> None:
    paid = 0
    for e in episodes:
        for r, d in e.items():
            total = sum(d["terms"].values())
            assert abs(total - d["return"]) <= 1e-9 * max(1.0, abs(d["return"])), (r, total, d["return"])
            paid += sum(v != 0.0 for v in d["terms"].values())
    assert paid >= 2  # something was actually paid


@pytest.mark.parametrize("scenario,spec,drivers", [
    ("zipper_v1", SPEC, {"b": "late"}),
    ("zipper_v1", "b=zipper_b~1,2:delta; b=zipper_b*0.25", {}),
    ("overtaking_v0", None, {"ego": "never_rejoins"}),
    ("overtaking_oncoming_v0", "ego=overtaking@1,5:delta; ego=overtaking_oncoming_rule*0.5", {"ego": "impatient"}),
])
def test_scripted_returns_are_an_independent_single_world_rollouts_terms_bit_for_bit(capsys, scenario, spec, drivers):
    n = 2
    args = [scenario, "--agents", NOWHERE, "--episodes", str(n), "--episode-returns",
            *[a for r, d in drivers.items() for a in ("--driver", f"{r}={d}")]]
    line = line_of(capsys, *args, *(["--reward-spec", spec] if spec is not None else []))
    eps = line["episode_returns"]
    assert [e["seed"] for e in eps] == [TEST_SEED + k for k in range(n)]
    for k, e in enumerate(eps):
        assert e["returns"] == _single_rollout(scenario, TEST_SEED + k, spec, drivers)  # the same bits
    _check_sums([e["returns"] for e in eps])
    assert line["returns"] == summarize_returns(eps)  # the means, mins and maxes of exactly these
    core = scenarios.ScenarioCore(scenarios.get(scenario), 1, _params(scenarios.get(scenario)), reward=spec)
    assert line["reward_spec"]["text"] == core.reward_spec.to_text()
    assert line["reward_spec"]["given"] == spec
    for r, d in line["reward_spec"]["roles"].items():
        assert d["terms"] == list(core.term_names(r)) == list(line["returns"][r]["terms"])
        assert d["source"] == ("scenario default" if spec is None else
                               "--reward-spec" if core.reward_spec.role_terms(r) else "--reward-spec (scenario default terms)")
        assert RewardSpec.parse(d["spec"]).role_terms(r) == (core.chart_terms(r) or None)


def _batched_rollout(scenario: str, agents: Path, drivers: dict, n: int, spec: str | None) -> list[dict]:
    """``n`` worlds at once with the checkpoints' deterministic policies, written here from the
    core's public outputs: each world's terms summed from ``StepResult.terms`` until it ends."""
    from agents.policy import NumpyPolicy
    from agents.train import parse_driver

    sc = scenarios.get(scenario)
    from scenarios.lateral import LANE_OFFSET, ROAD_POSITION, action_centres, steer_offsets

    loaded = {r: NumpyPolicy.load(agents / r) for r in sc.roles if (agents / r / "policy.pt").exists() and r not in drivers}
    pols = {r: p.act for r, p in loaded.items()}
    # policies with a lateral action map ([accel, offset]) are steered by the tracking law, as the bench does
    lateral = [(rows, action_centres(sc, m, scenario)) for m in (LANE_OFFSET, ROAD_POSITION)
               if (rows := [j for j, r in enumerate(pols) if loaded[r].meta.action_map == m])]
    core = scenarios.ScenarioCore(sc, n, _params(sc), drivers={r: parse_driver(scenario, r, d) for r, d in drivers.items()},
                                  external=tuple(pols), reward=spec)
    core.reset(seed=TEST_SEED)
    acc = [{r: dict.fromkeys(core.term_names(r), 0.0) for r in core.roles} for _ in range(n)]
    rewards = [dict.fromkeys(core.roles, 0.0) for _ in range(n)]
    alive = np.ones(n, dtype=bool)
    while alive.any():
        acts = np.stack([pols[r](core.obs[r]) for r in pols], axis=1)
        for rows, centres in lateral:
            steer_offsets(core, acts, tuple(pols), rows, centres)
        res = core.step(acts)
        for b in np.flatnonzero(alive):
            for r in core.roles:
                rewards[b][r] += float(res.reward[r][b])
                for k, v in res.terms[r].items():
                    acc[b][r][k] += float(v[b])
        alive &= ~(res.terminated | res.truncated)
    return [{r: {"return": rewards[b][r], "terms": acc[b][r]} for r in core.roles} for b in range(n)]


def test_checkpoint_roles_get_their_own_spec_and_returns_match_an_independent_rollout(capsys):
    n = 3
    line = line_of(capsys, "zipper_v1", "--agents", str(ZIP), "--driver", "b=late", "--episodes", str(n),
                   "--episode-returns")
    meta = line["reward_spec"]
    assert meta["given"] is None
    assert meta["roles"]["a"]["source"] == "checkpoint:agents/checkpoints/zipper_v1/a"
    assert meta["roles"]["c"]["source"] == "checkpoint:agents/checkpoints/zipper_v1/c"
    assert meta["roles"]["b"]["source"] == "scenario default"
    spec = RewardSpec.parse(meta["text"])
    for r in ("a", "c"):
        trained = RewardSpec.from_checkpoint_config(json.loads((ZIP / r / "meta.json").read_text())["config"])
        assert trained.role_terms(r)  # these checkpoints were trained on explicit terms
        assert spec.role_terms(r) == trained.role_terms(r)
        assert RewardSpec.parse(meta["roles"][r]["spec"]).role_terms(r) == trained.role_terms(r)
    assert spec.role_terms("b") is None
    probe = scenarios.ScenarioCore(scenarios.get("zipper_v1"), 1, _params(scenarios.get("zipper_v1")))
    assert RewardSpec.parse(meta["roles"]["b"]["spec"]).role_terms("b") == probe.chart_terms("b")
    eps = [e["returns"] for e in line["episode_returns"]]
    assert eps == _batched_rollout("zipper_v1", ZIP, {"b": "late"}, n, meta["text"])  # bit for bit
    _check_sums(eps)
    assert line["returns"] == summarize_returns(line["episode_returns"])


def test_same_seed_same_bits_and_a_spec_changes_only_the_returns(capsys):
    args = ["zipper_v1", "--agents", str(ZIP), "--driver", "b=late", "--episodes", "2", "--episode-returns"]
    s1, out1, _ = run(capsys, *args, "--reward-spec", SPEC)
    s2, out2, _ = run(capsys, *args, "--reward-spec", SPEC)
    assert s1 == s2 == 0 and out1 == out2  # the same line, byte for byte
    given = json.loads(out1)
    default = line_of(capsys, *args)
    other = line_of(capsys, *args, "--reward-spec", "b=zipper_b*5:paper; delta")
    assert list(given) == list(default) == list(other)
    old = [k for k in given if k not in NEW_KEYS]
    assert old[:6] == ["scenario", "agents", "drivers", "params", "success_charts", "episodes"]
    for line in (default, other):
        assert {k: given[k] for k in old} == {k: line[k] for k in old}  # the spec judges nothing
    assert given["returns"] != default["returns"] != other["returns"] != given["returns"]
    assert [s["source"] for s in given["reward_spec"]["roles"].values()] == [
        "--reward-spec", "--reward-spec (scenario default terms)", "--reward-spec"]
    b = other["episode_returns"][0]["returns"]["b"]["terms"]
    assert list(b) == ["zipper_b", "collision", "offroad", "blocked_area"]  # explicit terms replace b's chart terms
    b0 = default["episode_returns"][0]["returns"]["b"]["terms"]["zipper_b"]  # Eq. 3 by default (reward_mode paper)
    assert b0 != 0.0 and abs(b["zipper_b"] - 5 * b0) <= 1e-12 * abs(b0)
    for line in (given, other):  # the safety terms are no spec's: the same bits
        for r in ("a", "b", "c"):
            for t in ("collision", "offroad", "blocked_area"):
                assert line["returns"][r]["terms"][t] == default["returns"][r]["terms"][t]
    assert "episode_returns" not in line_of(capsys, "zipper_v1", "--agents", str(ZIP), "--episodes", "1")


def test_a_checkpoint_driver_gets_its_spec_and_a_driver_replacing_a_checkpoint_the_default(capsys):
    ego = CK / "overtaking_v0" / "ego"
    for spec in (f"checkpoint:{ego}", f"checkpoint:{ego / 'policy.pt'}"):
        line = line_of(capsys, "overtaking_v0", "--agents", NOWHERE, "--driver", f"ego={spec}", "--episodes", "1")
        roles = line["reward_spec"]["roles"]
        assert roles["ego"]["source"] == "checkpoint:agents/checkpoints/overtaking_v0/ego"
        terms = RewardSpec.parse(roles["ego"]["spec"]).role_terms("ego")  # chart-taught since stop 40
        assert [(t.chart, t.delta) for t in terms] == [("overtaking_lanes", True)] * 2
        assert roles["other"]["source"] == "scenario default"
    line = line_of(capsys, "overtaking_v0", "--agents", str(CK / "overtaking_v0"), "--driver", "ego=compliant",
                   "--episodes", "1")
    assert line["agents"] == [] and line["reward_spec"]["roles"]["ego"]["source"] == "scenario default"
    line = line_of(capsys, "overtaking_v0", "--agents", str(CK / "overtaking_v0"), "--episodes", "1")
    assert line["agents"] == ["ego"]
    assert line["reward_spec"]["roles"]["ego"]["source"] == "checkpoint:agents/checkpoints/overtaking_v0/ego"


# (spec, where, what): my own hostile texts; the position is 1-based in the spec text
HOSTILE = [
    ("q=zipper_a", "at character 1 ('q')", "zipper_v1 has no role 'q'"),
    ("\uff41=zipper_a", "at character 1 ('\uff41')", "zipper_v1 has no role '\uff41'"),  # fullwidth a
    ("a=zipper_a;  b=nochart", "at character 16 ('nochart')", "zipper_v1 has no chart 'nochart'"),
    ("c=zipper_safe_c*nan", "at character 17 ('nan')", "the weight must be finite"),
    ("a=zipper_a*-1e400", "at character 12 ('-1e400')", "the weight must be finite"),
    ("a=zipper_a*1_0", "at character 12 ('1_0')", "the weight must be a number"),
    ("a=zipper_a*\u0663", "at character 12 ('\u0663')", "the weight must be a number"),  # Arabic-Indic 3
    ("b=zipper_b@\uff12,30", "at character 12 ('\uff12')", "the robustness bonus must be a number"),  # fullwidth 2
    ("b=zipper_b~1,\u0967", "at character 14 ('\u0967')", "must be a number"),  # Devanagari 1
    ("delta@\u0661", "at character 7 ('\u0661')", "the robustness bonus must be a number"),
    ("a=", "at character 3", "the chart name is missing"),
    ("=zipper_a", "at character 1", "the role is missing"),
    ("a=zipper_a*", "at character 12", "the weight must be a number, got ''"),
    ("a=zipper_a@1,", "at character 14", "its margin scale must be a number, got ''"),
    ("delta@", "at character 7", "the robustness bonus must be a number, got ''"),
    ("a=zipper_a; ;b=", "at character 16", "the chart name is missing"),
    ("c=zipper_rule~2", "at character 3 ('zipper_rule')", "needs a sequence of nodes"),
]


@pytest.mark.parametrize("spec,where,what", HOSTILE)
def test_bad_specs_exit_2_naming_the_option_and_the_place_like_run(tmp_path, capsys, spec, where, what):
    status, out, err = run(capsys, "zipper_v1", "--agents", str(ZIP), "--episodes", "1", "--reward-spec", spec)
    assert status == 2 and out == "", err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert err.startswith(f"tscbench eval: --reward-spec {spec!r}: {where}") and what in err, err
    status = main(["run", "zipper_v1", "--controller", "builtin:compliant", "--agents", "builtin", "--episodes", "1",
                   "--quiet", "--out", str(tmp_path / "rep"), "--reward-spec", spec])
    run_err = capsys.readouterr().err
    assert status == 2 and run_err.replace("tscbench run: ", "tscbench eval: ", 1) == err  # one parser, one message


def test_the_script_wrapper_passes_the_option_through(capsys):
    args = ["overtaking_v0", "--agents", NOWHERE, "--episodes", "2", "--reward-spec", "ego=overtaking*2@0.5,10:delta",
            "--episode-returns"]
    status, out, err = run(capsys, *args)
    assert status == 0, err
    script = [sys.executable, str(ROOT / "scripts" / "eval_agents.py")]
    proc = subprocess.run([*script, *args], capture_output=True, text=True, timeout=300, cwd="/")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == out
    assert json.loads(out)["reward_spec"]["roles"]["ego"]["spec"] == "ego=overtaking*2.0@0.5,10.0:delta"
    proc = subprocess.run([*script, "overtaking_v0", "--agents", NOWHERE, "--reward-spec", "ego=overtaking*x"],
                          capture_output=True, text=True, timeout=300, cwd="/")
    assert proc.returncode == 2 and proc.stdout == ""
    assert "--reward-spec 'ego=overtaking*x': at character 16 ('x'): the weight must be a number" in proc.stderr


def test_help_names_the_options_and_their_defaults(capsys):
    assert main(["eval", "--help"]) == 0
    text = "".join(capsys.readouterr().out.split())  # argparse wraps lines (and words at hyphens)
    for needle in ("--reward-spec SPEC", "--episode-returns", "ROLE=CHART[*K][@W[,SCALE]]",
                   "(default: each checkpoint-driven role its checkpoint's spec, from its meta.json",
                   "(default: only their mean, min and max)"):
        assert "".join(needle.split()) in text, needle


def test_a_checkpoint_whose_reward_record_is_unreadable_exits_2_naming_its_meta_json(tmp_path, capsys):
    import shutil

    shutil.copytree(ZIP / "a", tmp_path / "a")
    meta = json.loads((tmp_path / "a" / "meta.json").read_text())
    meta["config"]["reward"] = {"terms": {"a": [{"chart": "zipper_a", "weight": "heavy"}]}}
    (tmp_path / "a" / "meta.json").write_text(json.dumps(meta))
    status, out, err = run(capsys, "zipper_v1", "--agents", str(tmp_path), "--episodes", "1")
    assert status == 2 and out == "" and len(err.strip().splitlines()) == 1, err
    assert f"{tmp_path / 'a'}/meta.json: the reward it was trained on cannot be read" in err, err
    line = line_of(capsys, "zipper_v1", "--agents", str(tmp_path), "--episodes", "1", "--reward-spec", "")
    assert line["agents"] == ["a"] and line["reward_spec"]["roles"]["a"]["source"] == "--reward-spec (scenario default terms)"
