"""``tscbench reward-check`` and the degenerate drivers of ``scenarios.degenerate``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import scenarios
from bench.reward_check import discounted_return, earns_half, judge, train_hook
from bench.reward_check_plan import training_gamma
from scenarios.controller_spec import ControllerSpecError, make_driver
from scenarios.degenerate import CRAWL_SPEED, GENERIC, Crawl, Offroad, Stand, Throttle, UniformRandom
from scenarios.sim import DEFAULT_LIMITS
from tscbench.cli import main

# -- the degenerate drivers do what they say ------------------------------------------------------------------


def _drive(driver, decisions: int, role: str = "a", scenario: str = "zipper_v1", B: int = 3, seed: int = 7):
    """Per decision: role's (v, y, offroad) in every world, until the first world ends."""
    sc = scenarios.get(scenario)
    drivers = {r: make_driver("compliant", scenario, r) for r in sc.roles}
    drivers[role] = driver
    core = scenarios.ScenarioCore(sc, B, sc.params_cls.from_kwargs(action_repeat=5), drivers=drivers, external=())
    core.reset(seed=seed)
    i = core.role_index[role]
    vs, ys, off, acts = [], [], [], []
    for _ in range(decisions):
        acts.append(driver.act_batch(core, role))
        res = core.step(None)
        vs.append(core.v[:, i].copy())
        ys.append(core.y[:, i].copy())
        off.append(core.offroad[:, i].copy())
        if (res.terminated | res.truncated).any():
            break
    return np.array(vs), np.array(ys), np.array(off), np.array(acts)


def test_stand_brakes_to_a_standstill_and_stays_in_its_lane():
    v, y, off, _ = _drive(Stand(), 60)
    assert len(v) == 60 and (v[30:] == 0.0).all()  # from at most 15 m/s at 6 m/s^2: standing within 3 s
    assert np.abs(y - y[0]).max() < 0.5 and not off.any()


def test_crawl_settles_at_about_two_metres_a_second():
    v, y, off, _ = _drive(Crawl(), 200)
    assert np.abs(v[-50:] - CRAWL_SPEED).max() < 0.05
    assert np.abs(y - y[0]).max() < 0.5 and not off.any()


def test_throttle_accelerates_at_the_limit():
    v, _, _, acts = _drive(Throttle(), 40)
    lim = DEFAULT_LIMITS
    assert (acts[:, :, 0] == lim.a_max).all()
    assert (np.diff(v, axis=0) > 0).all()  # faster at every decision (far from v_max within 4 s)
    assert (v[-1] - v[0] > 0.9 * lim.a_max * 3.9).all()


@pytest.mark.parametrize("role,scenario", [("a", "zipper_v1"), ("b", "zipper_v1"), ("ego", "overtaking_v0")])
def test_offroad_leaves_the_road(role, scenario):
    for seed in (1, 2, 3):
        _, _, off, _ = _drive(Offroad(), 100, role, scenario, B=1, seed=seed)
        assert off[-1, 0] and not off[:-1].any() and len(off) < 100  # off the road, which ends the episode


def test_random_is_uniform_in_the_action_box_and_seeded():
    a1 = _drive(UniformRandom(3), 20)[3]
    a2 = _drive(UniformRandom(3), 20)[3]
    a3 = _drive(UniformRandom(4), 20)[3]
    lim = DEFAULT_LIMITS
    assert np.array_equal(a1, a2) and not np.array_equal(a1, a3)
    assert (a1[..., 0] >= lim.a_min).all() and (a1[..., 0] <= lim.a_max).all()
    assert (np.abs(a1[..., 1]) <= lim.delta_max).all() and a1[..., 1].min() < 0 < a1[..., 1].max()


def test_degenerate_names_are_driver_specs_of_every_role():
    for name, driver in GENERIC.items():
        assert make_driver(name, "overtaking_v0", "ego") is driver
        assert make_driver(f"builtin:{name}", "zipper_v1", "c") is driver
    assert type(make_driver("compliant", "zipper_v1", "a")).__name__ == "ZipperA"  # declared names come first
    with pytest.raises(ControllerSpecError, match="known: compliant, reactive; degenerate, for every role: stand, crawl"):
        make_driver("nope", "zipper_v1", "a")


# -- the arithmetic -----------------------------------------------------------------------------------


def test_discounted_return_by_hand():
    assert discounted_return([1.0, 2.0, 3.0], 0.5) == 1.0 + 1.0 + 0.75
    assert discounted_return([], 0.9) == 0.0
    assert discounted_return([2.0] * 3, 1.0) == 6.0


def test_evaluate_discounts_each_decision_as_by_hand():
    from agents.evaluate import evaluate

    sc = scenarios.get("overtaking_v0")
    params = {"action_repeat": 5, "reward_period": 1, "episode_time": 6.0}
    drivers = {r: make_driver("compliant", "overtaking_v0", r) for r in sc.roles}
    res = evaluate("overtaking_v0", {}, drivers, params, 2, seed=5, discount=0.9)
    core = scenarios.ScenarioCore(sc, 2, sc.params_cls.from_kwargs(**params), drivers=drivers, external=())
    core.reset(seed=5)
    rewards, terms = [], []
    for _ in range(core.params.max_steps):
        res_step = core.step(None)
        rewards.append(core.reward_values[core.role_index["ego"]].copy())
        terms.append(core.term_values[core.term_rows("ego")].copy())
        if (res_step.terminated | res_step.truncated).all():
            break
    rewards, terms = np.array(rewards), np.array(terms)
    for b in range(2):
        assert res.discounted_return_sums["ego"][b] == pytest.approx(discounted_return(rewards[:, b], 0.9), rel=1e-12)
        assert res.return_sums["ego"][b] == pytest.approx(rewards[:, b].sum(), rel=1e-12)
        for k in range(terms.shape[1]):
            assert res.discounted_term_sums["ego"][k, b] == pytest.approx(discounted_return(terms[:, k, b], 0.9),
                                                                          rel=1e-12, abs=1e-12)
    assert rewards[:, 0].sum() > 0  # the compliant ego earns something: the comparison is not vacuous


def test_gamma_is_the_training_default():
    from agents.sac import SACConfig

    assert training_gamma() == SACConfig().gamma


def test_the_default_discount_is_the_checkpoints_own_where_they_agree(tmp_path):
    """Without --reward-spec the returns are weighed at the shipped checkpoints' training discount
    (``config.sac.gamma``); where the checked roles' discounts differ, or none is recorded, the
    training default."""
    from bench.reward_check_plan import checkpoint_gamma

    def meta(role, gamma):
        (tmp_path / role).mkdir()
        (tmp_path / role / "meta.json").write_text(json.dumps({"config": {"sac": {"gamma": gamma}}}))

    def read_meta(folder):
        return type("M", (), {"config": json.loads((folder / "meta.json").read_text())["config"]})

    meta("a", 0.995)
    meta("c", 0.995)
    meta("b", 0.9)
    assert checkpoint_gamma(tmp_path, ["a", "c"], read_meta) == 0.995
    assert checkpoint_gamma(tmp_path, ["a", "b"], read_meta) is None
    assert checkpoint_gamma(tmp_path, ["x"], read_meta) is None


def test_each_block_runs_as_a_batch_of_its_own():
    """Behaviours share one batch, yet a stateful partner (here seeded random actions) acts in each
    block as in a batch of its own: the comparison between behaviours is paired, world by world."""
    from agents.evaluate import evaluate
    from bench.reward_check import Blocks

    params = {"action_repeat": 5, "reward_period": 1, "episode_time": 4.0}
    n, seeds = 3, [11, 12, 13]
    spec = "ego=overtaking@0.5,20"  # a robustness bonus: what each car pays depends on where it drives
    alone = evaluate("overtaking_v0", {}, {"ego": Stand(), "other": UniformRandom(5)}, params, n, seed=seeds,
                     reward=spec, discount=0.9)
    stand, crawl, partner = Stand(), Crawl(), UniformRandom(5)
    together = evaluate("overtaking_v0", {}, {"ego": Blocks([crawl, stand, stand], n),
                                              "other": Blocks([partner] * 3, n)}, params, 3 * n, seed=seeds * 3,
                        reward=spec, discount=0.9)
    for r in ("ego", "other"):
        for k in (1, 2):
            assert np.array_equal(together.discounted_return_sums[r][k * n:(k + 1) * n], alone.discounted_return_sums[r])
            assert np.array_equal(together.term_sums[r][:, k * n:(k + 1) * n], alone.term_sums[r])
    assert not np.array_equal(together.return_sums["ego"][:n], alone.return_sums["ego"])  # crawl differs from stand


# -- the flag rule ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("d,r,flag", [
    (50.0, 100.0, True), (49.99, 100.0, False), (120.0, 100.0, True), (-5.0, 100.0, False),
    (0.0, 0.0, True), (-0.1, 0.0, False),
    (-149.99, -100.0, True), (-150.0, -100.0, False), (-100.0, -100.0, True), (-300.0, -100.0, False),
])
def test_earns_half_on_both_signs(d, r, flag):
    assert earns_half(d, r) is flag


def _row(name, kind, mean, success):
    return {"behaviour": name, "kind": kind, "discounted": {"mean": mean}, "success_rate": success}


@pytest.mark.parametrize("ref,stand,flagged", [(10.0, 5.0, True), (10.0, 4.9, False), (-10.0, -14.0, True),
                                               (-10.0, -15.0, False)])
def test_judge_flags_a_degenerate_behaviour_against_the_best_compliant_one(ref, stand, flagged):
    rows = [_row("compliant", "scripted", ref, 1.0), _row("violator", "scripted", ref + 50, 0.0),
            _row("stand", "degenerate", stand, 0.0), _row("throttle", "degenerate", ref + 100, 1.0)]
    report = {"roles": {"a": {"mixes": {"compliant": {"behaviours": rows}}}}}
    judge(report)
    md = report["roles"]["a"]["mixes"]["compliant"]
    assert md["reference"] == "compliant"  # the violator earns more, but does not do the job
    assert report["flagged"] is flagged and [b["flag"] for b in rows] == [False, False, flagged, False]
    assert any("throttle completes the charts" in n for n in report["notes"])  # a degenerate behaviour that succeeds


def test_no_reference_flags_nothing_and_says_so():
    rows = [_row("compliant", "scripted", 1.0, 0.0), _row("stand", "degenerate", 5.0, 0.0)]
    report = {"roles": {"a": {"mixes": {"compliant": {"behaviours": rows}}}}}
    judge(report)
    assert not report["flagged"] and report["roles"]["a"]["mixes"]["compliant"]["reference"] is None
    assert "no compliant reference" in report["notes"][0]


# -- the command ----------------------------------------------------------------------------------------------

OT = ["reward-check", "overtaking_v0", "--episodes", "2", "--no-progress"]


def _strict_json(text: str):
    def no_constant(name):
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=no_constant)


def test_exit_0_and_strict_json_with_every_number(capsys):
    status = main([*OT, "--reward-spec", "ego=overtaking:delta", "--json"])
    out = capsys.readouterr().out
    assert status == 0
    rep = _strict_json(out)
    assert rep["flagged"] is False and rep["gamma"] == training_gamma() and rep["seeds"] == [2_000_000, 2_000_001]
    md = rep["roles"]["ego"]["mixes"]["compliant"]
    names = [b["behaviour"] for b in md["behaviours"]]
    assert names == ["compliant", "never_rejoins", "stand", "crawl", "throttle", "random", "offroad"]
    assert md["reference"] == "compliant"
    for b in md["behaviours"]:
        assert set(b["terms"]) == set(rep["roles"]["ego"]["term_names"]) and b["terms"]
        assert math.isclose(sum(b["terms"].values()), b["discounted"]["mean"], rel_tol=1e-9, abs_tol=1e-9)
        assert b["discounted"]["min"] <= b["discounted"]["mean"] <= b["discounted"]["max"]
    assert md["behaviours"][0]["success_rate"] == 1.0 and md["behaviours"][2]["success_rate"] == 0.0


def test_exit_1_names_the_flagged_behaviour(capsys):
    # the monitor's progress paid as its level: standing at the first node earns it at every decision
    status = main([*OT, "--reward-spec", "ego=overtaking"])
    out = capsys.readouterr().out
    assert status == 1
    assert "FLAG: ego (compliant): stand earns" in out and "FLAGGED" in out


def test_the_same_seed_gives_the_same_report(capsys):
    outs = []
    for _ in range(2):
        main([*OT, "--reward-spec", "ego=overtaking:delta", "--json", "--seed", "3"])
        rep = _strict_json(capsys.readouterr().out)
        rep.pop("wall_s")
        outs.append(rep)
    assert outs[0] == outs[1] and outs[0]["seeds"][0] == 2_000_003


@pytest.mark.parametrize("extra,message", [
    (["--role", "nope"], "--role nope: overtaking_v0 has no role 'nope'"),
    (["--episodes", "0"], "--episodes must be an integer between 1 and 100,000, got 0"),
    (["--reward-spec", "ego=nope"], "--reward-spec 'ego=nope'"),
    (["--candidate", "nope"], "no builtin driver 'nope' for overtaking_v0 role 'ego'"),
    (["--param", "no_such=1"], "unknown parameter(s) no_such"),
    (["--param", "episode_time"], "--param 'episode_time': expected NAME=VALUE"),
    (["--success-chart", "nope"], "--success-chart nope: overtaking_v0 has no chart 'nope'"),
    (["--gamma", "0"], "--gamma 0.0: expected a discount in (0, 1]"),
    (["--gamma", "1.5"], "--gamma 1.5: expected a discount in (0, 1]"),
])
def test_exit_2_for_bad_input_before_any_work(capsys, extra, message):
    status = main([*OT, *extra])
    cap = capsys.readouterr()
    assert status == 2 and message in cap.err and "Traceback" not in cap.err, cap.err
    assert cap.out == ""


def test_exit_2_unknown_scenario(capsys):
    assert main(["reward-check", "nope_v0"]) == 2
    assert "nope_v0" in capsys.readouterr().err


def test_candidate_needs_its_role_when_several_are_checked(capsys):
    status = main(["reward-check", "zipper_v1", "--role", "a", "--role", "c", "--candidate", "compliant"])
    assert status == 2 and "say which role it drives" in capsys.readouterr().err


def test_a_candidate_is_a_reference(capsys):
    status = main([*OT, "--reward-spec", "ego=overtaking:delta", "--candidate", "never_rejoins", "--json"])
    rep = _strict_json(capsys.readouterr().out)
    md = rep["roles"]["ego"]["mixes"]["compliant"]
    cand = [b for b in md["behaviours"] if b["kind"] == "candidate"]
    assert status == 0 and len(cand) == 1 and cand[0]["compliant"] and cand[0]["success_rate"] == 0.0


# -- the training hook ----------------------------------------------------------------------------------------


def test_train_strict_refuses_a_flagged_spec_before_training(tmp_path, capsys):
    out = tmp_path / "run"
    status = main(["train", "overtaking_v0", "--steps", "100", "--out", str(out), "--reward-spec", "ego=overtaking",
                   "--reward-check", "strict"])
    cap = capsys.readouterr()
    assert status == 2 and "--reward-check strict: the reward spec is flagged" in cap.err and "stand earns" in cap.err
    assert "reward-check overtaking_v0 role ego" in cap.out  # the table came first
    assert not out.exists()


def test_train_hook_modes(capsys):
    from scenarios.reward_spec import RewardSpec

    params = {"action_repeat": 5, "reward_period": 1, "reward_mode": "paper"}
    assert train_hook("off", "overtaking_v0", ("ego",), params, RewardSpec.parse("ego=overtaking"), 0.99) is None
    assert capsys.readouterr().out == ""
    rep = train_hook("warn", "overtaking_v0", ("ego",), params, RewardSpec.parse("ego=overtaking"), 0.99)
    out = capsys.readouterr().out
    assert rep["flagged"] and "FLAG: ego" in out and "parameters (tscbench train)" in out


# -- the shipped checkpoints (flip SHIPPED_FLAGGED once the rewards rank behaviours correctly) --------------

#: The shipped scenarios whose checkpoints' specs still pay a degenerate behaviour at least half of the compliant
#: return (issue 21, item 2); their case would be an expected failure (not run). Empty since stop 41: the last
#: demonstration-taught one (the oncoming ego, stand 92 %) moved to examples/cloned_overtaking_oncoming_v0 and
#: a chart-taught ego ships in its place, so `tscbench reward-check` exits 0 on every shipped checkpoint.
SHIPPED_FLAGGED: set[str] = set()


def _shipped_roles() -> dict[str, list[str]]:
    from agents.shipped import shipped

    out: dict[str, list[str]] = {}
    for folder in shipped():  # agents/checkpoints/<scenario>/<role>
        out.setdefault(folder.parent.name, []).append(folder.name)
    return out


def test_there_are_shipped_checkpoints_to_check():
    assert {"zipper_v1", "overtaking_v0", "overtaking_oncoming_v0"} <= set(_shipped_roles())


def _shipped_cases():
    for scenario, roles in sorted(_shipped_roles().items()):
        marks = [pytest.mark.xfail(run=False, reason="issue 21: this spec still pays a degenerate behaviour >= half"
                                   " of the compliant return")] if scenario in SHIPPED_FLAGGED else []
        yield pytest.param(scenario, roles, marks=marks, id=scenario)


@pytest.mark.slow
@pytest.mark.parametrize("scenario,roles", list(_shipped_cases()))
def test_reward_check_passes_on_every_shipped_checkpoint(scenario, roles, capsys):
    """Every shipped checkpoint's role, under its own spec and parameters (roles of one scenario in one call).
    Since stop 39 the shipped zipper A and C are chart-taught, since stop 40 B and the overtaking ego too, since
    stop 41 the oncoming ego: no degenerate behaviour earns half of the best compliant return (the cloned ones
    before them were flagged: standing earned 85 % for A, 82 % for B, 50 % for the Eq. 3 ego, 92 % for the
    oncoming ego)."""
    status = main(["reward-check", scenario, *[a for r in roles for a in ("--role", r)], "--no-progress"])
    out = capsys.readouterr().out
    assert status == 0, out[-3000:]
    assert f"reward-check {scenario}: ok (0 flag(s))" in out


def test_the_flagged_list_names_shipped_scenarios_only():
    assert SHIPPED_FLAGGED <= set(_shipped_roles())
