"""``tscbench train --reward-spec``: the older reward options map to the same RewardSpec (and so
the same per-step rewards), the two together are a usage error naming the options, a bad spec
names the place, and the checkpoint's meta.json says what it was trained on (which the bench
then pays it by default)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import scenarios
from agents.train import TRAIN_PARAMS
from agents.train_options import legacy_reward_config, reward_spec_from_args
from scenarios.drivers import lookup
from scenarios.reward_spec import RewardSpec
from tscbench.cli import build_parser, main

ZIP = ["zipper_v1", "--role", "a", "--role", "c", "--driver", "b=compliant"]


def _spec(argv: list[str]) -> RewardSpec:
    args = build_parser().parse_args(["train", *argv])
    sc = scenarios.get(args.scenario)
    roles = tuple(args.role or sc.agent_roles)
    params = sc.params_cls.from_kwargs(**{**TRAIN_PARAMS, "reward_mode": args.reward})
    drivers = {r: "compliant" for r in sc.roles if r not in roles}
    probe = scenarios.ScenarioCore(sc, 1, params, drivers=drivers, external=roles)
    return reward_spec_from_args(args, roles, probe)


def _rewards(scenario: str, roles: tuple[str, ...], mode: str, spec: RewardSpec, decisions: int = 250) -> np.ndarray:
    """Per-step float64 rewards of 3 worlds under noisy compliant drivers (the same seeded noise)."""
    sc = scenarios.get(scenario)
    params = sc.params_cls.from_kwargs(**{**TRAIN_PARAMS, "reward_mode": mode})
    drivers = {r: "compliant" for r in sc.roles if r not in roles}
    core = scenarios.ScenarioCore(sc, 3, params, drivers=drivers, external=roles, reward=spec)
    guides = {r: lookup(sc, r, "compliant") for r in roles}
    rng = np.random.default_rng(7)
    core.reset(seed=5)
    out = []
    for _ in range(decisions):
        act = np.stack([guides[r].act_batch(core, r) for r in roles], axis=1) + rng.normal(0, 0.4, (3, len(roles), 2))
        res = core.step(act)
        out.append(core.reward_values.copy())
        if (res.terminated | res.truncated).any():
            core.reset(mask=res.terminated | res.truncated)
    return np.array(out)


@pytest.mark.parametrize("old,text", [
    (["--reward", "paper"], ""),
    (["--reward", "progress"], "delta@0.5,30"),  # the old defaults: delta shaping with a robustness bonus
    (["--reward", "progress", "--robustness-shaping", "1.5", "--shaping-scale", "10"], "delta@1.5,10"),
    (["--reward", "progress", "--shaping", "level"], ""),
    (["--reward", "progress", "--shaping", "level", "--chart-reward", "a=zipper_a@2,300~0.5,1",
      "--chart-reward", "a=zipper_script", "--chart-reward", "c=zipper_c*2:delta", "--violated-reward", "0"],
     "a=zipper_a@2,300~0.5,1!0; a=zipper_script!0; c=zipper_c*2:delta!0"),
    (["--chart-reward", "c=zipper_safe_c:paper"], "c=zipper_safe_c:paper"),
])
def test_old_options_and_the_spec_give_the_same_spec_and_rewards(old, text):
    mode = "progress" if "progress" in old else "paper"
    a = _spec([*ZIP, *old])
    b = _spec([*ZIP, "--reward", mode, "--reward-spec", text])
    assert a == b == RewardSpec.parse(text)
    ra, rb = _rewards("zipper_v1", ("a", "c"), mode, a), _rewards("zipper_v1", ("a", "c"), mode, b)
    assert np.count_nonzero(ra) > 100 and np.array_equal(ra, rb)
    # older readers of meta.json (the legacy entries alone) read the same spec back
    assert RewardSpec.from_checkpoint_config(legacy_reward_config(b, mode)) == b


def test_the_cloned_zipper_command_maps_to_its_recorded_spec():
    """The cloned traffic (shipped as the default until stop 39, now examples/cloned_zipper_v1) was
    trained with the old reward options: its command maps to the spec its meta.json records."""
    from pathlib import Path

    meta = json.loads((Path(__file__).resolve().parents[1] / "examples/cloned_zipper_v1/a/meta.json").read_text())
    argv = meta["config"]["command"].split()[2:]  # "tscbench train zipper_v1 ..."
    keep, i = [], 0
    while i < len(argv):  # only the scenario, roles, drivers and reward options matter here
        if argv[i] in ("--role", "--driver", "--reward", "--shaping", "--chart-reward", "--violated-reward",
                       "--robustness-shaping", "--shaping-scale"):
            keep += argv[i:i + 2]
            i += 2
        elif i == 0:
            keep.append(argv[0])
            i += 1
        else:
            i += 2 if i + 1 < len(argv) and not argv[i + 1].startswith("--") else 1
    assert _spec(keep) == RewardSpec.from_checkpoint_config(meta["config"])


@pytest.mark.parametrize("extra,named", [
    (["--shaping", "level"], "--shaping"),
    (["--chart-reward", "a=zipper_a", "--violated-reward", "0"], "--chart-reward, --violated-reward"),
    (["--robustness-shaping", "0.5", "--shaping-scale", "30"], "--robustness-shaping, --shaping-scale"),
])
def test_spec_and_old_options_together_exit_2_naming_them(tmp_path, capsys, extra, named):
    status = main(["train", *ZIP, "--steps", "100", "--out", str(tmp_path / "run"), "--reward-spec", "delta", *extra])
    err = capsys.readouterr().err
    assert status == 2 and f"--reward-spec replaces {named}:" in err, err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("spec,message", [
    ("a=zipper_a@1,0", "--reward-spec 'a=zipper_a@1,0': at character 14 ('0'): scales must be > 0"),
    ("c=zipper_c; a=nope!0", "--reward-spec 'c=zipper_c; a=nope!0': at character 15 ('nope'): zipper_v1 has no chart"),
    ("delta@-inf", "--reward-spec 'delta@-inf': at character 7 ('-inf'): the robustness bonus must be finite"),
    ("a=zipper_script~1,0.5:delta*2", "at character 23 ('delta*2'): pay mode must be level, delta or paper"),
    ("a=zipper_a; b=zipper_b", "--reward-spec 'a=zipper_a; b=zipper_b': at character 13 ('b'): role 'b' is not trained"
                               " here (trained roles: a, c)"),
])
def test_bad_specs_exit_2_naming_the_place(tmp_path, capsys, spec, message):
    status = main(["train", *ZIP, "--steps", "100", "--out", str(tmp_path / "run"), "--reward-spec", spec])
    err = capsys.readouterr().err
    assert status == 2 and message in err and "Traceback" not in err, err
    assert not (tmp_path / "run").exists()


def test_old_chart_reward_errors_name_the_option_and_place(tmp_path, capsys):
    status = main(["train", *ZIP, "--steps", "100", "--out", str(tmp_path / "run"), "--chart-reward", "a=zipper_a*x"])
    err = capsys.readouterr().err
    assert status == 2 and "--chart-reward 'a=zipper_a*x': at character 12 ('x'): the weight must be a number" in err, err


def test_the_checkpoint_records_the_spec_and_the_bench_pays_it_by_default(tmp_path):
    from bench.config import BenchConfig
    from bench.run import run_bench

    spec = "ego=overtaking@0.5,20:delta; ego=overtaking*0.1!0"
    out = tmp_path / "run"
    status = main(["train", "overtaking_v0", "--steps", "640", "--eval-every", "640", "--eval-episodes", "1",
                   "--final-episodes", "1", "--num-envs", "4", "--updates-per-batch", "1", "--out", str(out),
                   "--reward-spec", spec])
    assert status == 0
    config = json.loads((out / "ego" / "meta.json").read_text())["config"]
    assert config["reward"]["text"] == RewardSpec.parse(spec).to_text()
    assert RewardSpec.from_checkpoint_config(config) == RewardSpec.parse(spec)
    assert RewardSpec.from_checkpoint_config({k: v for k, v in config.items() if k != "reward"}) == RewardSpec.parse(spec)
    run_bench(BenchConfig("overtaking_v0", f"checkpoint:{out / 'ego'}", episodes=1, seed=0), tmp_path / "rep", quiet=True)
    doc = json.loads((tmp_path / "rep" / "report.json").read_text())
    meta = doc["meta"]["reward_spec"]
    assert meta["roles"]["ego"]["source"].startswith("checkpoint:") and RewardSpec.parse(meta["text"]) == RewardSpec.parse(spec)
    assert list(doc["episodes"][0]["returns"]["ego"]["terms"]) == ["overtaking", "overtaking#2", "collision", "offroad"]
