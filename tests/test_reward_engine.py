"""One reward engine (scenarios.reward_terms, selected by scenarios.reward_spec.RewardSpec): the
core's named terms give the recorded per-step rewards of the shipped training commands (recorded
while the TorchRL env's old reward path still ran beside them: tests/golden_outputs.py), the terms
are visible in the PettingZoo infos and the TorchRL env, and the spec's text and records round-trip."""

from __future__ import annotations

import json
from pathlib import Path

import golden_outputs as G
import numpy as np
import pytest

import scenarios
from scenarios.reward_spec import ChartTerm, RewardSpec, RewardSpecError

CHECKPOINTS = Path(__file__).resolve().parents[1] / "agents" / "checkpoints"


def _meta(scenario: str, role: str) -> dict:
    return G.checkpoint_config(scenario, role)  # zipper_v1's a and c: the cloned ones (examples/cloned_zipper_v1)


@pytest.mark.parametrize("case", sorted(G.REWARD_CASES))
def test_core_rewards_are_the_recorded_ones(case):
    """The per-step rewards of the shipped training commands (and of ``--reward progress``, delta
    shaping with a robustness bonus) through the TorchRL env, bit for bit the recorded ones
    (tests/golden/reward_engine/, scripts/record_golden.py). They were recorded when the old reward
    path (the TorchRL env's own chart terms before the reward engine) still ran beside the engine in
    this test: equal bit for bit where it kept the core's reward, to 1e-12 where it replaced chart
    terms ((s + t) - t rounds differently from summing the new terms)."""
    scenario, config, decisions = G.case_config(case)
    got = G.drive_rewards(config, scenario, decisions=decisions)
    want = np.load(G.reward_file(case))["rewards"]
    assert np.count_nonzero(got) > (50 if case == "progress_delta" else 100)  # rewards were actually paid
    assert got.shape == want.shape
    assert np.array_equal(got, want), f"largest difference {np.max(np.abs(got - want)):.3g}"


def test_recorded_checkpoints_load_the_reward_they_were_trained_with():
    specs = {f"{s}/{r}": RewardSpec.from_checkpoint_config(_meta(s, r), f"{s}/{r}") for s, r in
             [("overtaking_v0", "ego"), ("zipper_v1", "a"), ("zipper_v1", "b"), ("zipper_v1", "c"),
              ("overtaking_oncoming_v0", "ego")]}
    assert specs["overtaking_v0/ego"] == RewardSpec() and specs["overtaking_oncoming_v0/ego"] == RewardSpec()
    assert specs["zipper_v1/a"] == specs["zipper_v1/c"] == RewardSpec.parse(
        "a=zipper_a@2,300~0.5,1!0; a=zipper_script!0; a=zipper_safe_a:paper!0;"
        " c=zipper_c@2,300~0.5,1!0; c=zipper_script!0; c=zipper_safe_c:paper!0")
    assert specs["zipper_v1/b"] == RewardSpec.parse("b=zipper_b@2,300~0.5,1!0; b=zipper_script!0")
    # the options of the shipped a/c command map to the same spec
    cmd = _meta("zipper_v1", "a")["command"].split()
    items = [cmd[i + 1] for i, w in enumerate(cmd) if w == "--chart-reward"]
    assert RewardSpec.from_options("progress", "level", 0.5, 30.0, items, violated=0.0) == specs["zipper_v1/a"]
    # a record written now reads back the same
    for spec in specs.values():
        assert RewardSpec.from_checkpoint_config({"reward": spec.to_dict()}) == spec


def test_every_term_is_in_the_pettingzoo_infos():
    spec = "b=zipper_b@2,300~0.5,1!0; b=zipper_script*2:delta; b=zipper_script; b=zipper_safe_a:paper"
    env = scenarios.make("zipper_v1", reward=spec, reward_period=1, action_repeat=5,
                         controllers={"a": "compliant", "c": "compliant"})
    from scenarios.drivers import lookup

    driver = lookup("zipper_v1", "b", "compliant")
    obs, infos = env.reset(seed=4)
    names = env.core.term_names("b")
    assert names == ("zipper_b", "zipper_script", "zipper_script#2", "zipper_safe_a", "collision", "offroad",
                     "blocked_area")
    assert [k for k in infos["b"]["tsc"] if k.startswith("reward/")] == [f"reward/{n}" for n in names]
    rng = np.random.default_rng(0)
    seen = {n: set() for n in names}
    for _ in range(400):
        u = driver.act_batch(env.core, "b")[0] + [rng.normal(0, 0.5), 0.0]
        act = {"b": np.asarray(u, dtype=np.float32)}
        obs, rew, term, trunc, infos = env.step(act)
        terms = [infos["b"]["tsc"][f"reward/{n}"] for n in names]
        total = 0.0
        for v in terms:
            total += v
        assert rew["b"] == total
        for n, v in zip(names, terms):
            seen[n].add(round(v, 9))
        if term["b"] or trunc["b"]:
            break
    assert all(len(seen[n]) > 1 for n in names[:3])  # the shaped and delta terms move


def test_default_spec_keeps_the_core_terms():
    core = scenarios.make_batched("zipper_v1", 2, drivers={"b": "compliant"})
    plain = scenarios.make_batched("zipper_v1", 2, drivers={"b": "compliant"}, reward="")
    assert core.reward_spec == plain.reward_spec == RewardSpec()
    for r in core.roles:
        assert core.term_names(r) == tuple(core.scenario.reward_charts.get(r, ())) + (
            "collision", "offroad", "blocked_area")
        assert all(t.plain for t in core.chart_terms(r))


def test_masked_reset_restarts_the_delta_level():
    """A world reset alone pays its first delta from its own new initial level: the same terms as a
    one-world core that spawns the same world (the reset world's generator state, copied)."""
    import copy

    spec = "a=zipper_a@2,300~0.5,1:delta; c=zipper_c:delta; c=zipper_script!0"
    core = scenarios.make_batched("zipper_v1", 3, drivers={"b": "compliant"}, reward=spec, reward_period=1)
    core.reset(seed=1)
    act = np.zeros((3, 2, 2))
    act[..., 0] = 1.0
    for _ in range(40):
        core.step(act)
    rng = copy.deepcopy(core._rngs[1])
    core.reset(mask=np.array([False, True, False]))
    one = scenarios.make_batched("zipper_v1", 1, drivers={"b": "compliant"}, reward=spec, reward_period=1)
    one._rngs[0] = rng
    one.reset()
    assert np.array_equal(one._buf[0], core._buf[1])
    for _ in range(3):
        core.step(act)
        one.step(act[:1])
        for r in ("a", "c"):
            for n in core.term_names(r):
                assert core.terms[r][n][1] == one.terms[r][n][0], (r, n)
    assert core.terms["a"]["zipper_a"][1] != 0.0  # the shaped delta moved


@pytest.mark.parametrize("text", [
    "", "delta", "delta@0.5,30", "a=zipper_a", "a=zipper_a*2@1,100~0.5,2:delta!0; c=zipper_c:paper",
    "b=zipper_script!-0.5; delta@1,10",
])
def test_spec_text_round_trips(text):
    spec = RewardSpec.parse(text)
    assert RewardSpec.parse(spec.to_text()) == spec
    assert RewardSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec


def test_generated_terms_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(200):
        t = ChartTerm(
            str(rng.choice(["zipper_a", "zipper_script", "overtaking"])),
            shaping=float(rng.choice([0.0, 0.5, 2.0, 1e-3])) if rng.random() < 0.7 else 0.0,
            scale=float(rng.uniform(0.1, 500)), weight=float(rng.choice([1.0, -2.0, 0.25])),
            delta=bool(rng.random() < 0.4), violated=float(rng.choice([-1.0, 0.0, -3.5])),
            hold=float(rng.choice([0.0, 0.5])), hold_scale=float(rng.uniform(0.1, 5)),
        )
        back = ChartTerm.parse(t.to_text())
        assert back.chart == t.chart and back.weight == t.weight and back.delta == t.delta
        assert back.violated == t.violated and back.shaping == t.shaping and back.hold == t.hold
        if t.shaping:
            assert back.scale == t.scale
        if t.hold:
            assert back.hold_scale == t.hold_scale


@pytest.mark.parametrize("text,match", [
    ("a=zipper_a:often", "pay mode must be level, delta or paper"),
    ("a=zipper_a@x", "must be a number"),
    ("a=zipper_a@1,2,3", "expected"),
    ("a=@1", "expected"),
    ("a=zipper_a@1,0", "scales must be > 0"),
    ("a=zipper_a!nan", "must be finite"),
    ("a=zipper_a@1:paper", "paper pay mode takes no bonus"),
    ("zipper_a", "expected delta"),
    ("delta@1,2,3", "expected delta"),
])
def test_bad_spec_texts_are_clear_errors(text, match):
    with pytest.raises(RewardSpecError, match=match):
        RewardSpec.parse(text)


def test_spec_errors_name_the_scenario_chart_or_role():
    with pytest.raises(RewardSpecError, match="zipper_v1 has no chart 'nope'"):
        scenarios.make_batched("zipper_v1", 1, drivers={"b": "compliant"}, reward="a=nope")
    with pytest.raises(RewardSpecError, match="zipper_v1 has no role 'z'"):
        scenarios.make_batched("zipper_v1", 1, drivers={"b": "compliant"}, reward="z=zipper_a")
    with pytest.raises(RewardSpecError, match="hold bonus .* needs a sequence of nodes"):
        scenarios.make_batched("zipper_v1", 1, drivers={"b": "compliant"}, reward="a=zipper_rule~1")
    with pytest.raises(RewardSpecError, match="'zipper_script:paper' of a: zipper_script: the paper's reward"):
        scenarios.make_batched("zipper_v1", 1, drivers={"b": "compliant"}, reward="a=zipper_script:paper")
    with pytest.raises(RewardSpecError, match="meta.json: chart_rewards of a"):
        RewardSpec.from_checkpoint_config({"chart_rewards": {"a": [{"chart": "x", "colour": 1}]}})
