"""``tscbench reward-spec SCENARIO [SPEC]``: each role's reward terms, weights and pay rules in one table.

The table is :meth:`scenarios.reward_spec.RewardSpec.explain` of a one-world core built with the
spec (default: the scenario's reward charts) and the ``--param`` values (``reward_mode``,
``reward_period`` and the penalties change what is paid): what the bench with ``--reward-spec SPEC``
would pay, or with ``--training`` (the training setup, ``agents.run_options.TRAIN_PARAMS``, under
the ``--param`` values) what ``tscbench train`` would. numpy only, no torch. A bad scenario, spec or parameter is a
usage error (exit 2) before anything is built.
"""

from __future__ import annotations

import sys

from tsc_core.io.exitstatus import EXIT_OK, EXIT_USAGE


def add_reward_spec_arguments(p) -> None:
    p.add_argument("scenario", help="scenario id, e.g. zipper_v1")
    p.add_argument("spec", nargs="?", default="", metavar="SPEC",
                   help="a reward spec text, e.g. 'a=zipper_a@2,300~0.5,1!0; a=zipper_script!0' (default: the"
                        " scenario's reward charts)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="scenario parameter (repeatable), e.g. reward_mode=progress, reward_period=1")
    p.add_argument("--training", action="store_true",
                   help="start from the training setup of tscbench train, eval and reward-check (action_repeat=5,"
                        " reward_period=1), --param on top (default: the scenario's Params, as tscbench run)")


def cmd_reward_spec(args) -> int:
    import scenarios
    from scenarios.reward_spec import RewardSpec, RewardSpecError

    try:
        sc = scenarios.get(args.scenario)
    except KeyError as exc:
        print(f"tscbench reward-spec: {exc.args[0]}", file=sys.stderr)
        return EXIT_USAGE
    from agents.run_options import ParamError, parse_params

    try:
        spec = RewardSpec.parse(args.spec)
    except RewardSpecError as exc:
        print(f"tscbench reward-spec: {exc.for_option('SPEC')}", file=sys.stderr)
        return EXIT_USAGE
    try:
        fixed, swept = parse_params(args.param)
        if swept:
            raise ParamError("--param: one value per parameter here (no sweeps)")
        if args.training:
            from agents.run_options import TRAIN_PARAMS

            fixed = {**TRAIN_PARAMS, **fixed}
        params = sc.params_cls.from_kwargs(**fixed)
        core = scenarios.ScenarioCore(sc, 1, params, reward=spec)
    except (ParamError, scenarios.ParamsError, RewardSpecError, TypeError) as exc:
        print(f"tscbench reward-spec: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print(spec.explain(core))
    return EXIT_OK
