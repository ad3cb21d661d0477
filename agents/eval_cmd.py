"""``tscbench eval``: trained agents on held-out test seeds, judged by the monitors (the rows of
``docs/results.md``).

    tscbench eval overtaking_v0 --agents agents/checkpoints/overtaking_v0 --param other_speed=10
    tscbench eval zipper_v0 --agents agents/checkpoints/zipper_v0 --driver b=late --success-chart zipper_script

Every role with a checkpoint under ``--agents`` (``DIR/<role>/policy.pt``) is driven by it
(deterministic policy); the other roles by ``--driver ROLE=SPEC`` (any batched-driver spec of
:mod:`scenarios.controller_spec`: ``NAME``, ``checkpoint:PATH``, ``mix:...``; default: the role's
scripted ``compliant`` driver). A ``--driver`` for a role that has a checkpoint replaces it. A
folder without checkpoints (or none at all) leaves every role scripted. The scenario runs with
the training setup (:data:`agents.train.TRAIN_PARAMS`: action repeat 5) and ``--param`` on top,
``--episodes`` worlds with seeds ``TEST_SEED + k`` (:mod:`agents.evaluate`).

Prints one JSON line: ``scenario``, ``agents`` (the roles driven by checkpoints), ``drivers`` and
``params`` (as given), ``success_charts``, then the summary: success rate (every rule chart and
every ``--success-chart`` completed, no collision / off-road / blocked area), collision rate,
verdict counts and mean episode time. Exit status 0, or 2 for a usage error (named on stderr).
It measures; it judges no controller under test, so a violated chart does not change the status.

Replaces ``scripts/eval_agents.py`` (now a thin wrapper of this command).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tsc_core.exitstatus import EXIT_OK, EXIT_USAGE

__all__ = ["add_eval_arguments", "cmd_eval", "run_eval"]


def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario id, e.g. zipper_v0 or overtaking_oncoming_v0")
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


def run_eval(args: argparse.Namespace) -> dict:
    """The JSON line's object; raises ValueError (a usage error) naming the bad input."""
    import scenarios
    from scenarios.controller_spec import parse_role_spec

    from .evaluate import TEST_SEED, evaluate, success_charts
    from .policy import CheckpointError, NumpyPolicy
    from .train import TRAIN_PARAMS, _parse_value, parse_driver

    sc = scenarios.get(args.scenario)
    if args.episodes < 1:
        raise ValueError(f"--episodes {args.episodes}: expected at least 1")
    params = dict(TRAIN_PARAMS)
    for item in args.param:
        k, sep, v = item.partition("=")
        if not sep or not k:
            raise ValueError(f"--param {item!r}: expected NAME=VALUE")
        params[k] = _parse_value(v)
    try:
        probe = scenarios.ScenarioCore(sc, 1, sc.params_cls.from_kwargs(**params), external=sc.roles)
    except TypeError as exc:
        raise ValueError(f"--param: {exc}") from None
    for c in args.success_chart:
        if c not in probe.compiled:
            raise ValueError(f"--success-chart {c}: {args.scenario} has no chart {c!r} (charts: {', '.join(probe.compiled)})")
    base = Path(args.agents)
    policies = {}
    for r in sc.roles:
        if (base / r / "policy.pt").exists():
            try:
                pol = NumpyPolicy.load(base / r)
            except CheckpointError as exc:
                raise ValueError(f"--agents {args.agents}: {exc}") from None
            if pol.meta.scenario != args.scenario or pol.meta.role != r:
                raise ValueError(f"--agents {args.agents}: {base / r} is a checkpoint for {pol.meta.scenario}"
                                 f" role {pol.meta.role!r}, not {args.scenario} role {r!r}")
            policies[r] = pol.act
    drivers = {}
    for item in args.driver:
        r, spec = parse_role_spec(item, "--driver", sc.roles)
        drivers[r] = parse_driver(args.scenario, r, spec)
        policies.pop(r, None)
    if not policies:
        print(f"tscbench eval: note: no checkpoint drives a role (no <role>/policy.pt in {args.agents}"
              f" for {', '.join(sc.roles)}); every role is scripted", file=sys.stderr)
    for r in sc.roles:  # the rest: their scripted compliant driver
        if r not in policies and r not in drivers:
            drivers[r] = parse_driver(args.scenario, r, "compliant")
    res = evaluate(args.scenario, policies, drivers, params, args.episodes, seed=TEST_SEED)
    charts = success_charts(sc, args.success_chart)
    return {"scenario": args.scenario, "agents": sorted(policies), "drivers": args.driver, "params": args.param,
            "success_charts": list(charts), **res.summary(charts)}


def cmd_eval(args: argparse.Namespace) -> int:
    import scenarios

    try:
        out = run_eval(args)
    except (ValueError, scenarios.UnknownScenario, scenarios.ScenarioPluginError, scenarios.ParamsError) as exc:
        print(f"tscbench eval: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print(json.dumps(out))
    return EXIT_OK
