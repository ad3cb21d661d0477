"""``tscbench eval``: trained agents on held-out test seeds, judged by the monitors (the rows of
``docs/results.md``).

    tscbench eval overtaking_v0 --agents agents/checkpoints/overtaking_v0 --param other_speed=10
    tscbench eval zipper_v1 --agents agents/checkpoints/zipper_v1 --driver b=late --success-chart zipper_script

Every role with a checkpoint under ``--agents`` (``DIR/<role>/policy.pt``) is driven by it
(deterministic policy); the other roles by ``--driver ROLE=SPEC`` (any batched-driver spec of
:mod:`scenarios.controller_spec`: ``NAME``, ``checkpoint:PATH``, ``mix:...``; default: the role's
scripted ``compliant`` driver). A ``--driver`` for a role that has a checkpoint replaces it. A
folder without checkpoints (or none at all) leaves every role scripted. The scenario runs with
the training setup (:data:`agents.run_options.TRAIN_PARAMS`: action repeat 5) and ``--param`` on top,
``--episodes`` worlds with seeds ``TEST_SEED + k`` (:mod:`agents.evaluate`).

Prints one JSON line: ``scenario``, ``agents`` (the roles driven by checkpoints), ``drivers`` and
``params`` (as given), ``success_charts``, then the summary: success rate (every rule chart and
every ``--success-chart`` completed, no collision / off-road / blocked area), collision rate,
verdict counts and mean episode time; then the returns per reward term, so reward designs can be
compared on the held-out seeds:

- ``reward_spec``: ``text`` (the spec the returns are paid under), ``given`` (``--reward-spec``
  as given, or null) and per role ``source`` (where its chart terms come from), ``terms`` (its
  term names) and ``spec`` (its chart terms as a spec text, resolved; ``""``: none);
- ``returns``: per role ``episodes``, and the ``mean``, ``min`` and ``max`` over the episodes of
  its ``return`` and of each of its ``terms`` (the shape of ``report.json``'s
  ``summary.returns``); with ``--episode-returns`` also ``episode_returns``, per episode its
  ``seed`` and role -> ``{"return", "terms"}``.

``--reward-spec SPEC`` is the option of ``tscbench run`` / ``stress`` (same grammar, same errors,
:mod:`agents.reward_option`); by default each role driven by a checkpoint (from ``--agents``, or
a ``--driver ROLE=checkpoint:PATH``) is paid the terms its ``meta.json`` says it was trained on
and every other role the scenario's default terms, as the bench does
(:func:`bench.reward.reward_of`). The returns are the sums of the scenario core's named
reward terms (``term_values``, what training pays) over each episode's decisions; the reward
judges nothing, so every other key of the line is the same under any spec. Safety terms and
the payment period are scenario parameters (``--param``). A ``mix:`` driver's role gets the
scenario's default terms. All episodes run as one batch, and a policy's actions for a batch can
differ in the last bits from its actions one world at a time (the matrix products), so an episode
with a checkpoint-driven role need not equal the bench's (one world) bit for bit; same arguments,
same line, bit for bit.

Exit status 0, or 2 for a usage error (named on stderr). It measures; it judges no controller
under test, so a violated chart does not change the status.

Replaces ``scripts/eval_agents.py`` (now a thin wrapper of this command).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tsc_core.io.exitstatus import EXIT_OK, EXIT_USAGE

__all__ = ["add_eval_arguments", "cmd_eval", "run_eval"]


def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario id, e.g. zipper_v1 or overtaking_oncoming_v0")
    p.add_argument("--agents", required=True, metavar="DIR",
                   help="folder with <role>/policy.pt: each role with a checkpoint there is driven by it (required)")
    p.add_argument("--driver", action="append", default=[], metavar="ROLE=SPEC",
                   help="driver of a role: NAME (scripted), checkpoint:PATH or mix:S1+S2[@SA,SS] (repeatable;"
                        " replaces the role's checkpoint) (default: each role without a checkpoint: compliant)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="scenario parameter on top of the training setup (action_repeat=5) (repeatable)"
                        " (default: none)")
    p.add_argument("--episodes", type=int, default=200, help="held-out test episodes (one world each)")
    p.add_argument("--success-chart", action="append", default=[], metavar="CHART",
                   help="a chart that must also be completed for a success (repeatable; the rule charts always"
                        " count) (default: none)")
    from agents.reward_option import REWARD_SPEC_HELP

    p.add_argument("--reward-spec", metavar="SPEC",
                   help="the reward spec whose returns per term the line gives for every role (nothing else"
                        " changes: it judges nothing): " + REWARD_SPEC_HELP.replace("%", "%%")
                        + " (default: each checkpoint-driven role its checkpoint's spec, from its meta.json, and"
                          " the scenario's default terms for every other role; the line's reward_spec says which)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar on stderr (default: a bar over the batch's decisions when stderr is a"
                        " terminal, none otherwise)")
    p.add_argument("--episode-returns", action="store_true",
                   help="also give every episode's returns per role and term (key episode_returns)"
                        " (default: only their mean, min and max)")


def run_eval(args: argparse.Namespace) -> dict:
    """The JSON line's object; raises ValueError (a usage error) naming the bad input."""
    import scenarios
    from agents.argcheck import MAX_EVAL_EPISODES, check_episode_size, check_int
    from agents.evaluate import TEST_SEED, evaluate, success_charts
    from agents.policy import CheckpointError, NumpyPolicy
    from agents.run_options import TRAIN_PARAMS, param_values, parse_driver
    from bench.report.returns import summarize_returns
    from bench.reward import checkpoint_folder, reward_of
    from scenarios.controller_spec import parse_role_spec
    from scenarios.lateral import LANE_OFFSET, ROAD_POSITION
    from scenarios.reward_spec import RewardSpec

    sc = scenarios.get(args.scenario)
    check_int("--episodes", args.episodes, 1, MAX_EVAL_EPISODES, " (they run as one batch of worlds in memory)")
    params = {**TRAIN_PARAMS, **param_values(args.param)}
    try:
        checked = sc.params_cls.from_kwargs(**params)
        check_episode_size(checked)  # as tscbench run: the trajectories are kept in memory
        probe = scenarios.ScenarioCore(sc, 1, checked, external=sc.roles)
    except TypeError as exc:
        raise ValueError(f"--param: {exc}") from None
    for c in args.success_chart:
        if c not in probe.compiled:
            raise ValueError(f"--success-chart {c}: {args.scenario} has no chart {c!r} (charts: {', '.join(probe.compiled)})")
    base = Path(args.agents)
    try:
        not_folder = base.exists() and not base.is_dir()
    except OSError as exc:  # a name too long, a path the file system refuses
        raise ValueError(f"--agents {args.agents}: cannot use the path: {exc.strerror or exc}") from None
    if not_folder:  # a file, /dev/null: not "a folder without checkpoints"
        raise ValueError(f"--agents {args.agents}: exists and is not a folder (name a folder with <role>/policy.pt)")
    policies, folders = {}, {}
    lateral: dict[str, list[str]] = {LANE_OFFSET: [], ROAD_POSITION: []}  # the roles whose policies output [accel, offset]
    for r in sc.roles:
        if (base / r / "policy.pt").exists():
            try:
                pol = NumpyPolicy.load(base / r)
            except CheckpointError as exc:
                raise ValueError(f"--agents {args.agents}: {exc}") from None
            if pol.meta.scenario != args.scenario or pol.meta.role != r:
                from scenarios.registry import retired_note

                raise ValueError(f"--agents {args.agents}: {base / r} is a checkpoint for {pol.meta.scenario}"
                                 f" role {pol.meta.role!r}, not {args.scenario} role {r!r}{retired_note(pol.meta.scenario)}")
            policies[r] = pol.act
            folders[r] = base / r
            if pol.meta.action_map in (LANE_OFFSET, ROAD_POSITION):  # [accel, offset]: evaluate steers
                lateral[pol.meta.action_map].append(r)
    drivers = {}
    for item in args.driver:
        r, spec = parse_role_spec(item, "--driver", sc.roles)
        drivers[r] = parse_driver(args.scenario, r, spec)
        policies.pop(r, None)
        folders.pop(r, None)
        for group in lateral.values():
            if r in group:
                group.remove(r)
        if (folder := checkpoint_folder(spec)) is not None:
            folders[r] = folder
    for r in sc.roles:  # the rest: their scripted compliant driver
        if r not in policies and r not in drivers:
            drivers[r] = parse_driver(args.scenario, r, "compliant")
    reward = reward_of(sc, args.reward_spec, folders, probe)  # a BenchError (ValueError) names the fault
    try:
        paid = scenarios.ScenarioCore(sc, 1, probe.params, reward=reward.spec)
    except ValueError as exc:  # a checkpoint's terms this scenario version cannot compute
        raise ValueError(f"reward spec {reward.spec.to_text()!r}: {exc}") from None
    if not policies:
        print(f"tscbench eval: note: no checkpoint drives a role (no <role>/policy.pt in {args.agents}"
              f" for {', '.join(sc.roles)}); every role is scripted", file=sys.stderr)
    from agents.run_options import progress as _progress

    bar = _progress(checked.max_steps, f"eval {args.scenario} ({args.episodes} episodes)", unit="decision",
                    quiet=getattr(args, "quiet", False), tty_only=True)
    try:
        res = evaluate(args.scenario, policies, drivers, params, args.episodes, seed=TEST_SEED, reward=reward.spec,
                       lane_offset=lateral[LANE_OFFSET], road_position=lateral[ROAD_POSITION], progress=bar.update)
    finally:
        bar.close()
    charts = success_charts(sc, args.success_chart)
    meta = reward.as_meta(paid)
    for r, d in meta["roles"].items():
        ts = paid.chart_terms(r)
        d["spec"] = RewardSpec(((r, ts),)).to_text() if ts else ""
    eps = res.episode_returns()
    out = {"scenario": args.scenario, "agents": sorted(policies), "drivers": args.driver, "params": args.param,
           "success_charts": list(charts), **res.summary(charts), "reward_spec": meta,
           "returns": summarize_returns([{"returns": e} for e in eps])}
    if args.episode_returns:
        out["episode_returns"] = [{"seed": TEST_SEED + k, "returns": e} for k, e in enumerate(eps)]
    return out


def cmd_eval(args: argparse.Namespace) -> int:
    import scenarios

    try:
        out = run_eval(args)
    except (ValueError, scenarios.UnknownScenario, scenarios.ScenarioPluginError, scenarios.ParamsError) as exc:
        print(f"tscbench eval: {exc}", file=sys.stderr)
        return EXIT_USAGE
    from tsc_core.io.strictjson import dumps_strict

    print(dumps_strict(out))
    return EXIT_OK
